"""``hssv export``'s work: a shipped design or a gain file's state feedback with its estimator,
or (once merged) the RTI MPC, as the self-contained C library of docs/flight-code.md."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.errors import ParameterError
from ..control import controllers as cc
from ..control.gain_files import read_gain_file
from ..control.mpc.mpc_loop import MpcOptions
from ..flight.export import ExportResult, export_controller
from ..flight.mpc_export import export_mpc
from ..flight.output_feedback import DEFAULT_SUITE, KINDS, output_feedback_design
from ..flight.sampled_designs import DEFAULT_PERIOD, SampledDesign, sampled_design
from ..model.params import Params, Vehicle

#: The designs ``--controller`` exports: every shipped design of control/controllers.py.
EXPORTABLE = cc.CONTROLLERS
#: The estimators ``--estimator`` offers: control/estimation's, and this branch's own sampled
#: designs ("builtin": a constant-gain Kalman filter predicting with the nonlinear plant,
#: measuring z, q, theta and the servo angles; flight/sampled_designs.py).
ESTIMATORS = KINDS + ("builtin",)
#: The MPC's names: exported by helper mpcc's ``export_mpc`` (hook below, not merged here).
MPC_NAMES = ("mpc", "mpc-cascade")


@dataclass(frozen=True)
class ExportSummary:
    """What ``hssv export`` wrote: the design, its Function, the folder and the sizes."""

    design: str
    function: str
    description: str
    result: ExportResult

    def lines(self) -> list[str]:
        """The lines the command prints."""
        n = self.result.sizes
        return [f"exported {self.design} ({self.function}) as prefix {self.result.prefix} "
                f"into {self.result.out_dir}",
                f"  y {n['ny']}, xhat {n['nx']}, parameters {n['np']}, period {n['period']:g} s;"
                f" CasADi work: sz_arg {n['sz_arg']}, sz_res {n['sz_res']}, sz_iw {n['sz_iw']},"
                f" sz_w {n['sz_w']}",
                f"  files: {', '.join(sorted(self.result.sha256))}, export.json"]


@dataclass(frozen=True)
class MpcExportSummary:
    """What ``hssv export --controller mpc`` wrote (flight/mpc_export.py's dict)."""

    design: str
    result: dict

    def lines(self) -> list[str]:
        """The lines the command prints."""
        v = self.result["values"]
        return [f"exported {self.design} (the RTI MPC, qrqp inside) into "
                f"{Path(next(iter(self.result['files'].values()))).parent}",
                "  " + ", ".join(f"{k} {v[k]}" for k in sorted(v)
                                 if isinstance(v[k], (int, float)))[:300],
                f"  files: {', '.join(sorted(Path(f).name for f in self.result['files']))}"]


def default_prefix(name: str) -> str:
    """``hssv_<name>_`` with the name's non-alphanumerics as ``_``."""
    return "hssv_" + "".join(ch if ch.isalnum() else "_" for ch in name.lower()) + "_"


def design_for(controller: str | None, gains: str | None, vehicle: Vehicle | None,
               period: float, estimator: str = "kf", sensors: str = DEFAULT_SUITE
               ) -> SampledDesign:
    """The sampled design of ``--controller`` or ``--gains`` (exactly one) with its
    estimator."""
    if (controller is None) == (gains is None):
        raise ParameterError("--controller / --gains", (controller, gains),
                             "exactly one of them")
    if estimator not in ESTIMATORS:
        raise ParameterError("--estimator", estimator, f"one of {ESTIMATORS}")
    params = Params(vehicle=vehicle or Vehicle())

    def sampled(ctrl):
        if estimator == "builtin":
            return sampled_design(ctrl, params, period)
        return output_feedback_design(ctrl, estimator, sensors, params, period)

    if gains is not None:
        gf = read_gain_file(gains, params.vehicle)      # the one reader of gain files
        ctrl = cc.Controller("gains", np.asarray(gf.K, float), description=gf.describe(),
                             delta_ff=gf.delta_ff or (0.0, 0.0), x_ref=gf.x_ref or (0.0,) * 6)
        return sampled(ctrl)
    if controller in MPC_NAMES:   # exported by export_design through flight/mpc_export.py
        raise ParameterError("--controller", controller, "a sampled design (the MPC is "
                             "exported by export_design)")
    if controller not in EXPORTABLE:
        raise ParameterError("--controller", controller, f"one of {EXPORTABLE + MPC_NAMES}")
    return sampled(cc.by_name(controller, params.vehicle))


def export_design(out_dir, *, controller: str | None = None, gains: str | None = None,
                  prefix: str | None = None, period: float | None = None,
                  vehicle: Vehicle | None = None, estimator: str = "kf",
                  sensors: str = DEFAULT_SUITE) -> ExportSummary:
    """Export one design as C into ``out_dir`` (docs/flight-code.md).

    Parameters
    ----------
    out_dir : path
        The folder to write.
    controller, gains : str, optional
        A shipped design's name (:data:`EXPORTABLE`) or a gain file; exactly one.
    prefix : str, optional
        The C prefix (default ``hssv_<design>_``).
    period : float, optional
        The controller period [s] (default: 1 ms for the sampled designs, the OCP's 5 ms for
        the MPC).
    vehicle : Vehicle, optional
        The operating point the design is made and discretised at.
    estimator : str, optional
        One of :data:`ESTIMATORS` (default "kf": control/estimation's steady-state Kalman
        filter; a LADRC design flies its LESO).
    sensors : str, optional
        The sensor suite the estimator reads (not for "builtin").

    Returns
    -------
    ExportSummary
        The design, its Function and what was written.
    """
    if controller in MPC_NAMES and gains is None:
        # the RTI MPC with the same API (flight/mpc_export.py; docs/mpc.md §9): the full
        # state [x; delta] is its measurement, its period the OCP's; the cascade is refused
        # there, by name
        options = MpcOptions(cascade=controller == "mpc-cascade",
                             **({} if period is None else {"period": period}))
        out = export_mpc(out_dir, Params(vehicle=vehicle or Vehicle()), options,
                         prefix=prefix or default_prefix(controller))
        return MpcExportSummary(controller, out)
    d = design_for(controller, gains, vehicle, DEFAULT_PERIOD if period is None else period,
                   estimator, sensors)
    name = controller or "gains"
    res = export_controller(d.fn, d.blocks, Path(out_dir), prefix or default_prefix(name),
                            xhat0=d.xhat0, period=d.period, description=d.description,
                            y_names=d.y_names, xhat_names=d.xhat_names)
    return ExportSummary(name, d.fn.name(), d.description, res)
