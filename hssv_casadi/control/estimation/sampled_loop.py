"""The Python-hosted sampled loop: the reference the compiled sampled loops and the exported
flight code are checked against (docs/estimation.md §5).

At each controller tick k (t_k = k Ts): the sensors read the plant (the sensors' CasADi
measurement of the true state and x', then noise, bias, quantisation, decimation and delay
exactly as the sensors' model defines them, with the counter-based generator
:mod:`hssv_casadi.model.noise` keyed by (seed, run)), the controller Function gives
(u_k, xhat_{k+1}) from (y_k, r_k, xhat_k), and the plant flies u_k held for Ts: ``Ts / dt``
RK4 steps of the model's own step (``hssv_step_pd``, the CasADi VM) with the law replaced by
the held command (K = 0, no LADRC, delta_ff = u_k: the command is the constant u_k, the
servos, their limits, the planing force and the disturbance pulse are the model's).

API: :func:`simulate_sampled` (stable: its keywords are the run's knobs, its result a
:class:`SampledRun`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model import noise
from ...model.functions import build
from ...model.params import Ladrc, Params
from ...model.sensors import CHANNELS, SensorSuite, measurement
from ...runtime.results import SimResult
from ...runtime.sampled import channel_constants
from .output_feedback import OutputFeedback

#: Relative tolerance on Ts / dt being a whole number of plant steps.
PERIOD_RTOL = 1e-9


@lru_cache(maxsize=16)
def held_steps(n: int) -> ca.Function:
    """(x_cl, t0, dt, p) -> (X [x_cl after each of n RK4 steps], signals at each step's start)
    of the model's step ``hssv_step_pd`` (p's law is the held command)."""
    fns = build()
    step = fns["hssv_step_pd"]
    ncl = step.size1_in(0)
    xt = ca.SX.sym("xt", ncl + 1)
    dt = ca.SX.sym("dt")
    pd = ca.SX.sym("pd", step.size1_in(3))
    xn, sg = step(xt[:ncl], xt[ncl], dt, pd)
    acc = ca.Function("held_acc", [xt, dt, pd], [ca.vertcat(xn, xt[ncl] + dt), sg])
    chained = acc.mapaccum("held_chain", n)
    x0, t0, dtm = ca.MX.sym("x0", ncl), ca.MX.sym("t0"), ca.MX.sym("dt")
    pm = ca.MX.sym("p", layout.N_PARAMS)
    pdm = fns["hssv_derive"](pm)
    X, S = chained(ca.vertcat(x0, t0), ca.repmat(dtm, 1, n), ca.repmat(pdm, 1, n))
    return ca.Function(f"hssv_held_{n}", [x0, t0, dtm, pm], [X[:ncl, :], S],
                       ["x_cl", "t0", "dt", "p"], ["X", "signals"])


@lru_cache(maxsize=4)
def truth_function(imu_arm: float) -> ca.Function:
    """(x_cl, t, p) -> every channel's noise-free value (CHANNELS order), from x' of the loop
    (the held law: x' includes the planing force and the disturbance pulse)."""
    fns = build()
    ncl = fns["hssv_cl_rhs"].size1_in(0)
    x, t = ca.SX.sym("x_cl", ncl), ca.SX.sym("t")
    p = ca.SX.sym("p", layout.N_PARAMS)
    xdot, _ = fns["hssv_cl_rhs"](x, ca.DM.zeros(len(layout.CL_INPUTS)), t, p)
    g = fns["hssv_plant_rhs"](ca.DM.zeros(4), ca.DM.zeros(2), p)[1]
    V = p[layout.param_names().index("V")]
    y = measurement(CHANNELS, x[:4], x[4:6], xdot[:4], V=V, g=g, imu_arm=imu_arm)
    return ca.Function("hssv_truth", [x, t, p], [y])


class SensorChain:
    """The sensors' errors sample by sample (the operations and order of the sensors' model,
    docs/sensors.md: white noise, bias random walk, Gauss-Markov bias, quantisation, the hold
    between a channel's samples, its delay), incrementally for a closed loop."""

    def __init__(self, suite: SensorSuite, Ts: float, seed: int, run: int, n_ticks: int):
        self.rows = []
        # the per-sample constants of the compiled sensor model (one conversion from the
        # datasheet units: runtime.sampled.channel_constants)
        for c, row in zip(suite.channels, channel_constants(suite, Ts)):
            _, _, _, sigma, rw, a, b, _, _, noisy_f = (float(v) for v in row)
            noisy = noisy_f > 0.5
            cid = CHANNELS.index(c.name)
            bgm = 0.0
            if noisy and c.bias_instability != 0.0:
                bgm = c.bias_instability * float(noise.normals(seed, run, 0, cid,
                                                               noise.STREAM_INITIAL)[0])
            m_count = (n_ticks - 1) // c.decimation + 1
            nrm = noise.normals(seed, run, np.arange(m_count), cid) if noisy else None
            self.rows.append({"cid": cid, "dec": c.decimation, "delay": c.delay,
                              "sigma": sigma, "rw": rw, "a": a, "b": b, "q": c.quantum,
                              "noisy": noisy, "nrm": nrm, "brw": 0.0, "bgm": bgm,
                              "ring": [], "held": 0.0})

    def read(self, k: int, truth: np.ndarray) -> np.ndarray:
        """The measurement at tick k from every channel's noise-free value ``truth``."""
        out = np.zeros(len(self.rows))
        for i, s in enumerate(self.rows):
            if k % s["dec"] == 0:
                m = k // s["dec"]
                v = float(truth[s["cid"]])
                if s["noisy"]:      # n0 white, n1 Gauss-Markov, n2 random walk
                    n0, n1, n2 = (float(s["nrm"][m, j]) for j in range(3))
                    v = v + s["brw"] + s["bgm"] + s["sigma"] * n0
                    if s["rw"] != 0.0:
                        s["brw"] = s["brw"] + s["rw"] * n2
                    if s["b"] != 0.0:
                        s["bgm"] = s["a"] * s["bgm"] + s["b"] * n1
                if s["q"] > 0.0:
                    v = s["q"] * float(np.rint(v / s["q"]))
                s["ring"].append(v)
                s["held"] = s["ring"][max(m - s["delay"], 0)]
            out[i] = s["held"]
        return out


@dataclass(frozen=True)
class SampledRun:
    """A sampled run.

    Attributes
    ----------
    t : numpy.ndarray
        Plant step times [s] (n_ticks * steps + 1).
    x : numpy.ndarray
        The plant and servo state [z, w, q, theta, delta_c, delta_f] at those times.
    signals : numpy.ndarray
        :data:`~hssv_casadi.base.vectors.SIGNALS` at the start of every plant step.
    t_ticks : numpy.ndarray
        Controller tick times.
    y, u, xhat : numpy.ndarray
        Measurements, commands and controller states (before the update) at the ticks.
    diverged : bool
        A state left the finite numbers or |z| > 1e3 m (the run stops there).
    """

    t: np.ndarray
    x: np.ndarray
    signals: np.ndarray
    t_ticks: np.ndarray
    y: np.ndarray
    u: np.ndarray
    xhat: np.ndarray
    diverged: bool

    def signal(self, name: str) -> np.ndarray:
        """One signal of :data:`~hssv_casadi.base.vectors.SIGNALS` by name."""
        return self.signals[:, layout.index(layout.SIGNALS, name, "signal")]

    def to_result(self, params: Params, dt: float) -> SimResult:
        """The run as a :class:`~hssv_casadi.runtime.results.SimResult` of the loop's states
        (plant, servos; the LESO columns of the continuous loop zero: the controller's state
        is the sampled one), every plant step recorded; the signals of the last row repeat
        the row before (a step's signals are at its start)."""
        n = self.x.shape[0]
        names = layout.cl_states(params.ladrc.order)
        states = np.zeros((n, len(names)))
        states[:, :6] = self.x
        sig = np.vstack([self.signals, self.signals[-1:]])[:n]
        return SimResult(self.t.copy(), states, sig, names, params, float(dt), 1)


def _reference(params: Params, t: float) -> np.ndarray:
    r = params.reference
    om = r.sin_omega
    val = (r.step if t >= r.step_time else 0.0) + r.sin_amp * math.sin(om * t)
    return np.array([val, r.sin_amp * om * math.cos(om * t)])


def simulate_sampled(controller: OutputFeedback, params: Params | None = None, *,
                     x0=(0.05, 0.0, 0.0, 0.0), t_final: float = 2.0, dt: float = 1e-4,
                     seed: int = 0, run: int = 0, suite: SensorSuite | None = None,
                     xhat0=None) -> SampledRun:
    """Fly ``controller`` on the model sampled at its period, with its sensors' noise.

    Parameters
    ----------
    controller : OutputFeedback
        From :func:`~hssv_casadi.control.estimation.output_feedback.output_feedback`.
    params : Params, optional
        The vehicle, servos, reference and disturbance flown (default ``Params()``; its law is
        replaced by the held command).
    x0 : sequence of float
        Initial plant state [z, w, q, theta] (4) or with the servo angles (6); the servos start
        at the law's delta_ff when not given.
    t_final : float
        Horizon [s] (a whole number of controller periods is flown: floor(t_final / Ts)).
    dt : float
        The plant's RK4 step [s]; Ts / dt must be a whole number.
    seed, run : int
        The noise key (the sensors' generator).
    suite : SensorSuite, optional
        The sensors read (default the controller's own).
    xhat0 : array_like, optional
        The controller's initial state (default the controller's, the estimate at rest).

    Returns
    -------
    SampledRun
    """
    params = params or Params()
    suite = suite or controller.suite
    Ts = controller.Ts
    ratio = Ts / dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > PERIOD_RTOL * ratio:
        raise ParameterError("dt", dt, f"a step dividing the controller period {Ts:g} s a "
                                       f"whole number of times (Ts / dt = {ratio:.6g})")
    if suite.measurement_names() != tuple(controller.plant.names):
        raise ParameterError("suite", suite.measurement_names(),
                             f"the controller's channels {controller.plant.names}")
    n_ticks = int(math.floor(t_final / Ts + 1e-9))
    if n_ticks < 1:
        raise ParameterError("t_final", t_final, f"at least one period {Ts:g} s")
    x0 = np.asarray(x0, dtype=float)
    if x0.shape == (4,):
        x0 = np.concatenate([x0, controller.law.delta_ff])
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise ParameterError("x0", x0, "4 or 6 finite numbers")
    held = dataclasses.replace(params, K=((0.0,) * 6, (0.0,) * 6), ladrc=Ladrc(),
                               x_ref=(0.0,) * 6, anti_windup=((0.0,) * 4, (0.0,) * 4))
    p = held.to_vector()
    i_ff = layout.param_names().index(f"delta_ff[{layout.INPUTS[0]}]")
    F = held_steps(n)
    truth = truth_function(float(suite.imu_arm))
    chain = SensorChain(suite, Ts, seed, run, n_ticks)
    xhat = controller.xhat0.copy() if xhat0 is None else np.asarray(xhat0, dtype=float)
    x_cl = np.concatenate([x0, np.zeros(3)])
    ts, xs, sigs = [0.0], [x0.copy()], []
    tt, ys, us, xh = [], [], [], []
    diverged = False
    for k in range(n_ticks):
        t = k * Ts
        y = chain.read(k, np.array(truth(x_cl, t, p)).ravel())
        r = _reference(params, t)
        u, xn = controller.function(y, r, xhat, controller.pc)
        u = np.array(u).ravel()
        tt.append(t), ys.append(y), us.append(u), xh.append(xhat)
        xhat = np.array(xn).ravel()
        p[i_ff:i_ff + 2] = u
        X, S = F(x_cl, t, dt, p)
        X, S = np.array(X), np.array(S)
        xs.extend(X[:6].T), sigs.extend(S.T)
        ts.extend(t + dt * np.arange(1, n + 1))
        x_cl = X[:, -1]
        if not np.all(np.isfinite(X)) or abs(x_cl[0]) > 1e3 or not np.all(np.isfinite(u)):
            diverged = True
            break
    return SampledRun(np.array(ts), np.array(xs), np.array(sigs), np.array(tt), np.array(ys),
                      np.array(us), np.array(xh), diverged)
