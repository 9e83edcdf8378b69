"""The RTI MPC fed by the Kalman estimate, its transom bound tightened by the estimate's
uncertainty (docs/estimation.md §8).

At each MPC period the suite (at the MPC's rate) reads the true state through the sensors'
chain (:class:`~hssv_casadi.control.estimation.sampled_loop.SensorChain`); a steady-state Kalman
filter on the exact ZOH of the plant and servos (the MPC's command is held over its period,
so the filter's model is exact away from planing and the limits) predicts with the command of
the period before and corrects with the measurement; the MPC (``control.mpc``) is fed the
corrected x6 instead of the true state. The soft transom bound on |w| is tightened from
w_max to ``w_max - k sigma_w``, sigma_w the posterior standard deviation of the estimate of w
(the DARE), so that |w| <= w_max holds with the estimate's k-sigma confidence when the MPC
keeps |w_hat| <= w_max - k sigma_w.

Only the pure MPC (``cascade=False``): the cascade's inner loop is a continuous feedback of
the true state inside the compiled plant, which no sensor feeds (refused by name).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...analysis.sampled.kalman import SteadyKalman, require_observable, steady_state_kalman
from ...analysis.sampled.sampled_plant import sampled_plant
from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.params import Params
from ...model.sensors import SensorSuite
from ...runtime import SimResult, load_compiled
from ...runtime.checks import bound_vector, prepare_x0
from ..mpc import mpc_ocp as O
from ..mpc.mpc_loop import MpcOptions, make_controller, period_steps, run_periods
from .sampled_loop import SensorChain, truth_function

#: The default transom bound's share of the planing onset (MpcOptions.transom_w_max's).
TRANSOM_SHARE = 0.9


@dataclass(frozen=True)
class EstimatedMpcRun:
    """An MPC run fed by the estimate.

    Attributes
    ----------
    result : SimResult
        The run (the MPC loop's own result).
    kalman : SteadyKalman
        The filter.
    w_max, w_max_tightened : float
        The transom bound on |w| [m/s] before and after the tightening.
    estimates : numpy.ndarray
        The x6 fed to the MPC at each period.
    """

    result: SimResult
    kalman: SteadyKalman
    w_max: float
    w_max_tightened: float
    estimates: np.ndarray


def tightened_transom(params: Params, kalman: SteadyKalman, k: float,
                      w_max: float | None = None) -> tuple[float, float]:
    """(w_max, w_max - k sigma_w) [m/s]; ParameterError if nothing is left."""
    w_max = TRANSOM_SHARE * params.vehicle.planing_onset_w if w_max is None else float(w_max)
    tight = w_max - float(k) * kalman.std("w")
    if not tight > 0.0:
        raise ParameterError("k_sigma", k, f"a tightening leaving a transom bound > 0 (w_max "
                                           f"{w_max:.4g} m/s, sigma_w {kalman.std('w'):.4g} m/s)")
    return w_max, tight


def simulate_mpc_estimated(params: Params, suite: SensorSuite, options: MpcOptions | None = None,
                           *, k_sigma: float = 2.0, x0=(0.05, 0.0, 0.0, 0.0),
                           t_final: float = 1.0, dt: float = 1e-4, seed: int = 0, run: int = 0,
                           model=None) -> EstimatedMpcRun:
    """Fly the MPC fed by the Kalman estimate from ``suite`` (read at the MPC's rate).

    Parameters
    ----------
    params : Params
        The plant flown.
    suite : SensorSuite
        The sensors (their rate is set to the MPC's, 1 / period).
    options : MpcOptions, optional
        The MPC (``cascade`` must be False); its transom bound is tightened.
    k_sigma : float
        The tightening in standard deviations of the estimate of w.
    x0, t_final, dt : optional
        Start (plant state, 4 or the loop's), horizon [s], plant step [s].
    seed, run : int
        The noise key.
    model : CompiledModel, optional
        The compiled library (default the default one).

    Returns
    -------
    EstimatedMpcRun
    """
    options = options or MpcOptions()
    if options.cascade:
        raise ParameterError("mpc cascade", True, "False with an estimator (the cascade's "
                             "inner loop feeds back the true state inside the plant)")
    Ts = options.period
    suite = suite.with_rate(1.0 / Ts)
    plant_model = sampled_plant(params, suite, Ts)
    require_observable(plant_model, suite.name)
    kf = steady_state_kalman(plant_model, suite_name=suite.name)
    w_max, tight = tightened_transom(params, kf, k_sigma, options.transom_w_max)
    options = dataclasses.replace(options, transom_w_max=tight)
    model = model or load_compiled()
    ctl = make_controller(params, options)
    dt, n_steps, spp = period_steps(Ts, dt, t_final, 1, 8 * (model.nx + model.ns))
    names = model.cl_states
    x = prepare_x0(list(x0), names)
    bound = bound_vector(names, None)
    p = ctl.loop_params.to_vector()
    i_ff = layout.param_names().index(f"delta_ff[{layout.INPUTS[0]}]")
    i_xref = layout.param_names().index(f"x_ref[{layout.FEEDBACK_STATES[0]}]")
    n_periods = n_steps // spp
    chain = SensorChain(suite, Ts, seed, run, n_periods)
    truth = truth_function(float(suite.imu_arm))
    p_truth = p.copy()
    pm = plant_model
    state = {"k": 0, "xf": None, "log": []}

    def plant(x, t, v, z_off):
        p[i_xref:i_xref + O.NX] = ctl.x_t
        p[i_xref] = ctl.x_t[0] + z_off
        p[i_ff:i_ff + 2] = v
        return model.run_raw(x, p, t0=t, dt=dt, n_steps=spp, record_every=1, bound=bound)

    def observe(x_cl, t, v_prev):
        if state["xf"] is None:
            xp = np.concatenate([np.zeros(4), np.asarray(x_cl[4:6], float)])  # servos known
        else:
            xp = pm.Ad @ state["xf"] + pm.Bd @ v_prev + pm.cd
        y = chain.read(state["k"], np.array(truth(x_cl, t, p_truth)).ravel())
        xf = xp + kf.M @ (y - pm.C @ xp - pm.y0)
        state["k"] += 1
        state["xf"] = xf
        state["log"].append(xf)
        return xf

    ctl.reset()
    res = run_periods(ctl, model, x, dt=dt, n_periods=n_periods, spp=spp, record_every=1,
                      plant=plant, plan=None, what="under MPC fed by the estimate",
                      observe=observe)
    return EstimatedMpcRun(res, kf, w_max, tight, np.array(state["log"]))
