"""Exceptions of hssv_casadi.

Every exception subclasses a built-in, so callers can catch ``ValueError`` or
``RuntimeError`` without importing this module, and says what was expected and
what was found.
"""

from __future__ import annotations


class ParameterError(ValueError):
    """A parameter is outside the range the model or the numerics allow."""

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is not allowed: expected {allowed}")


class LibraryError(RuntimeError):
    """The compiled library is missing, stale or foreign."""


class SimulationDiverged(RuntimeError):
    """A simulated state left its sane bound (or became NaN/Inf)."""

    def __init__(self, time_s: float, state: dict[str, float], reason: str,
                 partial: object = None) -> None:
        self.time_s = time_s
        self.state = state
        #: the trajectory up to the last step inside the bounds (a SimResult), if any
        self.partial = partial
        shown = ", ".join(f"{k}={v:.6g}" for k, v in state.items())
        super().__init__(f"simulation diverged at t = {time_s:.6g} s ({reason}): {shown}")


class CertificateError(RuntimeError):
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
