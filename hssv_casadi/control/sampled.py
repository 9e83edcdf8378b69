"""Minimal sampled designs for the compiled sampled loop (docs/sensors.md §6).

Two laws in the form of ``hssv_ctrl_linear`` (:mod:`hssv_casadi.model.sampled_law`), for the
tests and the benchmark of the engine; the design layer proper (LESO, time-varying KF, EKF,
their analysis) builds on the same packer.

- :func:`static_state_feedback`: ``u = delta_ff + K (y - x_ref)`` of a full-state suite (depth,
  w, q, pitch, both servo angles): the continuous law of a Controller, sampled and held.
- :func:`kalman_state_feedback`: a steady-state Kalman filter (scipy's DARE) on the 6-state
  [x; delta] model linearised at level-flight trim with the exact CasADi Jacobians and
  discretised by zero-order hold at the controller period, in current-estimator form, with a
  state feedback gain K on its estimate.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..analysis.linear.trim import trim
from ..analysis.sampled.discretize import van_loan_noise, zoh
from ..analysis.sampled.sampled_plant import continuous_model
from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model import sampled_law
from ..model.params import Params
from ..model.sensors import CHANNELS, SensorSuite
from ..runtime.sampled import SampledController

#: The feedback state's entry each channel measures (the accelerometer measures none).
_STATE_OF = {"depth": "z", "w": "w", "q": "q", "pitch": "theta", "delta_c": "delta_c",
             "delta_f": "delta_f"}
#: Continuous process noise density of the Kalman design, on [z, w, q, theta, delta_c,
#: delta_f]: an assumed disturbance acceleration of 1 (m/s^2)^2/Hz on w', 0.1 (rad/s^2)^2/Hz on
#: q', 1e-4 rad^2/s on each servo (unmodelled servo error); design assumptions, not data.
PROCESS_NOISE = (0.0, 1.0, 0.1, 0.0, 1e-4, 1e-4)
#: Floor of R's diagonal (a noise-free channel would make the filter singular) [unit^2].
R_FLOOR = 1e-12


def _K6(K) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.shape == (2, 4):
        K = np.hstack([K, np.zeros((2, 2))])
    if K.shape != (2, 6):
        raise ParameterError("K", K.shape, "a 2x4 or 2x6 gain")
    return K


def static_state_feedback(K, suite: SensorSuite, delta_ff=(0.0, 0.0),
                          x_ref=(0.0,) * 6) -> SampledController:
    """``u = delta_ff + K (y - x_ref)`` of a suite that measures every feedback state.

    Parameters
    ----------
    K : array_like
        2x4 or 2x6 gain on [z, w, q, theta(, delta_c, delta_f)].
    suite : SensorSuite
        Must measure every state K weighs (the "w" channel is the full-state reference).
    delta_ff, x_ref : sequence of float
        The law's feed-forward [rad] and set point (as :class:`~hssv_casadi.model.params.Params`).

    Returns
    -------
    SampledController
        The static law (no controller state) at the suite's rate.
    """
    K6 = _K6(K)
    names = suite.measurement_names()
    Dy = np.zeros((2, len(names)))
    y0 = np.zeros(len(names))
    covered = set()
    for j, n in enumerate(names):
        s = _STATE_OF.get(n)
        if s is None:
            continue
        i = layout.FEEDBACK_STATES.index(s)
        Dy[:, j] = K6[:, i]
        y0[j] = x_ref[i]
        covered.add(i)
    missing = [layout.FEEDBACK_STATES[i] for i in range(6) if np.any(K6[:, i]) and i not in covered]
    if missing:
        raise ParameterError("sensors", ",".join(names), f"channels measuring every state K "
                             f"weighs (missing: {', '.join(missing)})")
    pc = sampled_law.pack(ny=len(names), nxh=0, u0=delta_ff, y0=y0, Dy=Dy)
    return SampledController(pc=pc, rate_hz=suite.rate_hz, nxh=0,
                             description="static state feedback on a full-state suite")


def design_model(params: Params, Ts: float, imu_arm: float = 0.0):
    """(Ad, Bd, Qd, C, y0, x_trim, u_trim, A) of the 6-state [x; delta] model at level-flight trim
    (servo lag ω/(s + ω) in the model; ``C`` measures all channels of
    :data:`~hssv_casadi.model.sensors.CHANNELS`), ZOH-discretised at ``Ts``; Qd by Van Loan
    from :data:`PROCESS_NOISE`."""
    tr = trim(params)
    u_trim = np.array([tr.delta_c, tr.delta_f])
    x_trim = np.zeros(4)
    # the plant and servo lag linearised at the trim, sampled exactly (the one construction
    # and the one ZOH / Van Loan of analysis/sampled: docs/estimation.md)
    A, B, _ = continuous_model(params, x_trim, u_trim)
    Ad, Bd, _ = zoh(A, B, Ts)
    Qd = van_loan_noise(A, np.eye(6), np.diag(PROCESS_NOISE), Ts)
    # rows of C: depth, pitch, q, accel, delta_c, delta_f, w (accel: w' - V q - g, linearised)
    V0 = params.vehicle.V
    C = np.zeros((7, 6))
    C[0, 0], C[1, 3], C[2, 2], C[4, 4], C[5, 5], C[6, 1] = 1, 1, 1, 1, 1, 1
    C[3, :] = A[1, :] + imu_arm * A[2, :]
    C[3, 2] -= V0
    g = params.vehicle.g
    y0 = np.array([0.0, 0.0, 0.0, -g, u_trim[0], u_trim[1], 0.0])
    return Ad, Bd, Qd, C, y0, np.concatenate([x_trim, u_trim]), u_trim, A


def unobservable_state(A, C, tol: float = 1e-9) -> str | None:
    """The feedback state most involved in an undetectable mode of (A, C), or None: PBH, the
    rank of [lambda I - A; C] at each eigenvalue with Re(lambda) >= 0 (the modes a filter
    needs to see; a stable unobservable mode, e.g. the second servo's lag seen through the
    depth alone, decays by itself and the Riccati equation has its solution), relative to the
    scale of A. The continuous-time test: the powers of a discretised A at a fast rate are too
    close to I for the rank of the discrete observability matrix to be read in double
    precision."""
    A = np.asarray(A, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(A, 2))
    for lam in np.linalg.eigvals(A):
        if lam.real < -tol * scale:
            continue
        M = np.vstack([lam * np.eye(n) - A, C.astype(complex)])
        _, sv, vh = np.linalg.svd(M)
        if sv[-1] <= tol * scale:
            return layout.FEEDBACK_STATES[int(np.argmax(np.abs(vh[-1])))]
    return None


def kalman_state_feedback(params: Params, K, suite: SensorSuite, *,
                          delta_ff=(0.0, 0.0), x_ref=(0.0,) * 6,
                          x0_estimate=(0.0,) * 6) -> SampledController:
    """A steady-state Kalman filter (current-estimator form) with the state feedback
    ``u = delta_ff + K (xhat_full - x_ref)`` on its estimate, at the suite's rate.

    The filter runs in deviations e = [x; delta] - trim from level-flight trim (so gravity is
    not a bias of the linear model): a priori estimate ``xhat`` (the controller state, 6),
    ``M = P C' (C P C' + R)^-1`` with P of the DARE, R :meth:`SensorSuite.noise_covariance`.

    Parameters
    ----------
    params : Params
        The vehicle and servos to design on (trim, Jacobians, servo bandwidth).
    K : array_like
        2x4 or 2x6 gain (e.g. ``controllers.by_name("lqr-rate").K``).
    suite : SensorSuite
        The measurements; refused if it leaves a state K needs unobservable (naming it).
    delta_ff, x_ref : sequence of float
        The law's feed-forward and set point.
    x0_estimate : sequence of float
        The filter's a priori [x; delta] at the first tick (default: at rest, servos at zero,
        the loops' start; the filter state is its deviation from trim).

    Returns
    -------
    SampledController
        ``hssv_ctrl_linear`` with nxh = 6, state names ``e_z .. e_delta_f`` (deviations
        from trim).
    """
    K6 = _K6(K)
    Ts = suite.Ts
    Ad, Bd, Qd, Call, y0all, xf_trim, u_trim, Acont = design_model(params, Ts, suite.imu_arm)
    rows = [CHANNELS.index(n) for n in suite.measurement_names()]
    C, y0 = Call[rows], y0all[rows]
    weak = unobservable_state(Acont, C)
    if weak is not None:
        raise ParameterError("sensors", suite.name or ",".join(suite.measurement_names()),
                             f"a suite that observes every unstable or marginal mode "
                             f"(unobservable: {weak})")
    R = suite.noise_covariance(Ts) + R_FLOOR * np.eye(len(rows))
    P = sla.solve_discrete_are(Ad.T, C.T, Qd, R)
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    I6 = np.eye(6)
    # u = delta_ff + K (trim + e - x_ref) = u0 + K e
    u0 = np.asarray(delta_ff, dtype=float) + K6 @ (xf_trim - np.asarray(x_ref, dtype=float))
    Cu, Dy = K6 @ (I6 - M @ C), K6 @ M
    Ac, By = Ad @ (I6 - M @ C), Ad @ M
    cx = Bd @ (u0 - u_trim)
    pc = sampled_law.pack(ny=len(rows), nxh=6, u0=u0, y0=y0, Ac=Ac, By=By, Bu=Bd, Cu=Cu,
                          Dy=Dy, cx=cx)
    units = layout.PLANT_STATE_UNITS + layout.INPUT_UNITS
    e0 = np.asarray(x0_estimate, dtype=float) - xf_trim
    if e0.shape != (6,) or not np.all(np.isfinite(e0)):
        raise ParameterError("x0_estimate", x0_estimate, "6 finite numbers [x; delta]")
    return SampledController(pc=pc, rate_hz=suite.rate_hz, nxh=6, xhat0=tuple(e0),
                             state_names=tuple(f"e_{s}" for s in layout.FEEDBACK_STATES),
                             state_units=units,
                             description="steady-state Kalman filter + state feedback")
