"""The output-feedback controllers of control/estimation (``hssv_ctrl_kf``, ``_tvkf``, ``_ekf``,
``_leso``: a design read through a sensor suite) as exportable designs (docs/flight-code.md §2).

Their Functions already have the exporter's interface; this names their parameter blocks (the
estimation's own layout, each block column-major as CasADi stores it) and their measurement
(the sensors' noise-free CasADi expression), so that the exporter, the harness and the
Python-hosted loop take them as they take :mod:`~hssv_casadi.flight.sampled_designs`.
"""

from __future__ import annotations

import numpy as np

from ..analysis.sampled.sampled_plant import measurement_function
from ..base import vectors as layout
from ..base.errors import ParameterError
from ..control.estimation.output_feedback import KINDS, output_feedback, unpack
from ..model.params import Params
from ..model.sensors import SUITES
from .export import Block
from .sampled_designs import SampledDesign

#: The sensor suite exported by default (observable for every design; docs/estimation.md).
DEFAULT_SUITE = "depth+pitch+q"


def output_feedback_design(design, kind: str = "kf", suite: str = DEFAULT_SUITE,
                           params: Params | None = None, period: float = 1.0e-3) -> SampledDesign:
    """The estimation's controller of ``design`` with estimator ``kind`` reading ``suite``.

    Parameters
    ----------
    design : str or Controller
        A shipped design or a Controller.
    kind : {"kf", "tvkf", "ekf", "leso"}
        The estimator (a LADRC design flies "leso").
    suite : str
        One of :data:`hssv_casadi.model.sensors.SUITES`.
    params : Params, optional
        The vehicle and servos.
    period : float, optional
        The controller period [s].

    Returns
    -------
    SampledDesign
        The Function, its blocks, its initial state, its measurement.
    """
    params = params or Params()
    if suite not in SUITES:
        raise ParameterError("sensor suite", suite, f"one of {tuple(SUITES)}")
    sc = output_feedback(design, SUITES[suite], kind, params, Ts=period)
    blocks = tuple(Block(name, np.asarray(v).ravel(order="F"),
                         f"{v.shape[0]} x {v.shape[1]}, column-major")
                   for name, v in unpack(sc.kind, sc.plant.ny, sc.pc).items())
    if not np.array_equal(np.concatenate([b.values for b in blocks]), sc.pc):
        raise RuntimeError("internal: the blocks do not rebuild the controller's pc")
    names = tuple(sc.plant.names)
    xnames = tuple(f"{s}_hat" for s in layout.FEEDBACK_STATES)
    extra = sc.xhat0.size - len(xnames)
    xnames += (tuple(f"zhat_{i + 1}" for i in range(extra)) if sc.kind == "leso"
               else tuple(f"P_tri[{i}]" for i in range(extra)))
    return SampledDesign(sc.design, sc.function, blocks, np.asarray(sc.xhat0, float), sc.Ts,
                         np.zeros((len(names), 6)),
                         f"{sc.design} with the {sc.kind} estimator reading {sc.suite.name} "
                         f"at Ts = {sc.Ts:g} s (control/estimation)",
                         y_names=names, xhat_names=xnames,
                         measure_fn=measurement_function(params, names, sc.suite.imu_arm))

