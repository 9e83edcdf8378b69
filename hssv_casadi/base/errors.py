"""Every exception of hssv_casadi, under one base class :class:`HssvError`.

``except hssv_casadi.HssvError`` catches anything the project raises on purpose. Each class
also subclasses the built-in that fits (``ValueError`` for bad input, ``RuntimeError`` for a
failed run or library), so callers can catch those without importing this module. Every
message says what was expected and what was found.
"""

from __future__ import annotations

import json


class HssvError(Exception):
    """Base class of every exception hssv_casadi raises on purpose."""


class ParameterError(HssvError, ValueError):
    """A parameter is outside the range the model or the numerics allow."""

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is not allowed: expected {allowed}")


class UnobservableSuite(ParameterError):
    """A sensor suite leaves a state the controller needs unobservable (the sampled pair
    (Ad, C) of docs/estimation.md §1): ``states`` names them, ``suite`` is the suite's name."""

    def __init__(self, suite: str, states: tuple, Ts: float) -> None:
        self.states = tuple(states)
        self.suite = suite
        super().__init__("sensors", suite,
                         f"a suite that observes every state the controller needs: at Ts = "
                         f"{Ts:g} s it leaves {', '.join(self.states)} unobservable")


class FileFormatError(ParameterError):
    """A file the project reads back (a run folder, a gain file, a scenario or sweep TOML, a
    manifest) is unreadable or does not match its schema (hssv_casadi/schema.py): ``file`` and
    ``field`` say where, ``value`` what was found (shortened in the message), ``allowed`` what
    is allowed. A :class:`ParameterError`, so callers that catch bad input catch it too."""

    def __init__(self, file: str, field: str, value: object, allowed: str) -> None:
        self.file = str(file)
        self.field = field
        self.name = f"{self.file}: {field}" if field else self.file
        self.value = value
        self.allowed = allowed
        try:    # as the file spells it (true, null, "text"), else Python's repr
            shown = json.dumps(value, ensure_ascii=False, allow_nan=True)
        except (TypeError, ValueError):
            shown = repr(value)
        if len(shown) > 120:
            shown = shown[:100] + f"... ({len(shown)} characters)"
        message = f"{self.name} = {shown} is not allowed: expected {allowed}"
        Exception.__init__(self, " ".join(message.split("\n")))  # one line on the CLI


class LibraryError(HssvError, RuntimeError):
    """The compiled library is missing, stale or foreign."""


class FmuBuildError(HssvError, RuntimeError):
    """Building an FMU failed: the C compiler or CasADi's FMU exporter (the message carries
    its output; docs/fmu.md)."""


class SimulationDiverged(HssvError, RuntimeError):
    """A simulated state left its sane bound (or became NaN/Inf)."""

    def __init__(self, time_s: float, state: dict[str, float], reason: str,
                 partial: object = None) -> None:
        self.time_s = time_s
        self.state = state
        #: the trajectory up to the last step inside the bounds (a SimResult), if any
        self.partial = partial
        shown = ", ".join(f"{k}={v:.6g}" for k, v in state.items())
        super().__init__(f"simulation diverged at t = {time_s:.6g} s ({reason}): {shown}")


class LureError(HssvError, ValueError):
    """The closed loop has no Lur'e form for the analysis asked (e.g. no equilibrium)."""


class SectorError(HssvError, ValueError):
    """The nonlinearity is not in a sector [0, beta] on the interval asked."""


class PlacementError(ParameterError):
    """The poles cannot be assigned to this (A, B) (or the inputs are malformed)."""


class DesignNotAccepted(HssvError, RuntimeError):
    """The robust design failed its acceptance test; ``result`` holds what was found."""

    def __init__(self, result: object) -> None:
        self.result = result
        super().__init__(f"robust pole placement not accepted: {result.reason}")


class NoStabilisingSolution(HssvError, ValueError):
    """Riccati (36) has no symmetric positive definite stabilising solution; ``reason`` says
    which condition fails."""

    def __init__(self, reason: str, **details) -> None:
        self.reason = reason
        self.details = details
        super().__init__(f"no stabilising solution of the circle-criterion Riccati equation: "
                         f"{reason}")


class NoEnclosure(HssvError, ArithmeticError):
    """Interval arithmetic (analysis/interval.py) gives no finite, smooth enclosure on a box:
    a division by an interval containing 0, a branch not decided there, a non-finite bound,
    or an operation it has no rule for. The message says which."""


class CertificateError(HssvError, RuntimeError):
    """A certified region (LMI, docs/saturation.md) could not be obtained or failed its check.

    Subclasses say which: :class:`LmiInfeasible`, :class:`NotStabilising`,
    :class:`LmiSolverFailure`, :class:`CertificateBug`.
    """


class LmiInfeasible(CertificateError):
    """The LMI has no solution (e.g. no ellipsoid with the asked decay rate exists)."""


class NotStabilising(CertificateError):
    """The gain does not stabilise the linear part of the loop (no certificate can exist)."""


class LmiSolverFailure(CertificateError):
    """The SDP solver failed, or its solution did not pass the independent numpy check."""


class CertificateBug(CertificateError):
    """A start inside a certified region did not converge in simulation: the certificate is
    wrong (a bug, never a statistic)."""
