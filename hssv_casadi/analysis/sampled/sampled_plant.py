"""The plant with its servos, sampled exactly with the command held: the estimators' model.

State ``x6 = [z, w, q, theta, delta_c, delta_f]`` (:data:`~hssv_casadi.base.vectors.FEEDBACK_STATES`),
input the servo commands ``delta_cmd`` held over a controller period Ts. Away from planing and
the servo limits the model is affine (the plant is affine in x and delta, docs/model.md §2;
the servo is omega/(s + omega)), so the ZOH by the matrix exponential
(:func:`~hssv_casadi.analysis.sampled.discretize.zoh`) of the exact CasADi Jacobians
(:func:`~hssv_casadi.analysis.linear.linearize.plant_jacobians`) is the exact sampled model,
not an approximation (docs/estimation.md §1).

The measurement rows are the exact Jacobians of the sensors' CasADi measurement
(:func:`hssv_casadi.model.sensors.measurement`), with its offset at the operating point, so
``y = C x6 + y0`` is exact for depth, pitch, q and the servo angles and, for the accelerometer,
exact wherever the plant is affine.

Process noise (the filter's tuning, an assumption no HSSV source gives): white accelerations on
w' and q' of densities :data:`PROCESS_NOISE` (the unmodelled planing, the disturbance pulse and
the model's errors), and a small white rate on the servo angles (the rate limit the linear
model does not know).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...model.params import Params
from ...model.sensors import SensorSuite, measurement
from ..linear.linearize import plant_jacobians, plant_rhs_value
from .discretize import Observability, check_period, unobservable_subspace, van_loan_noise, zoh

#: Process-noise densities (std per sqrt(Hz)) on [w' [m/s^2], q' [rad/s^2], delta_c' [rad/s],
#: delta_f' [rad/s]]: the filter's tuning. Assumption (docs/estimation.md §2): 1 m/s^2/sqrt(Hz)
#: on w' is a disturbance of 10 m/s^2 (the report's pulse) over 0.01 s in a second, 1 rad/s^2 on
#: q' about the pitch acceleration of the same pulse; 0.01 rad/s/sqrt(Hz) on the servo angles.
PROCESS_NOISE = (1.0, 1.0, 0.01, 0.01)

X6 = layout.FEEDBACK_STATES


@dataclass(frozen=True)
class SampledPlant:
    """The sampled affine model ``x6_{k+1} = Ad x6_k + Bd u_k + cd + w_k``,
    ``y_k = C x6_k + y0 + v_k`` (E w w^T = Qd, E v v^T = R).

    Attributes
    ----------
    A, B, f : numpy.ndarray
        The continuous model x6' = A x6 + B u + f (6x6, 6x2, 6).
    Ad, Bd, cd : numpy.ndarray
        Its exact ZOH over ``Ts``.
    C, y0 : numpy.ndarray
        Measurement rows (ny x 6) and offset (ny).
    Qd, R : numpy.ndarray
        Sampled process-noise and measurement-noise covariances.
    G, Qc : numpy.ndarray
        The continuous noise input (6 x 4) and density matrix (4 x 4) Qd comes from.
    Ts : float
        Controller period [s].
    names : tuple of str
        The measurement's channel names.
    """

    A: np.ndarray
    B: np.ndarray
    f: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    cd: np.ndarray
    C: np.ndarray
    y0: np.ndarray
    Qd: np.ndarray
    R: np.ndarray
    G: np.ndarray
    Qc: np.ndarray
    Ts: float
    names: tuple

    @property
    def ny(self) -> int:
        """Number of measurements."""
        return self.C.shape[0]

    def observability(self) -> Observability:
        """The observability decision of (Ad, C)."""
        return unobservable_subspace(self.Ad, self.C)


def continuous_model(params: Params, x_op=None, u_op=None):
    """(A, B, f) of x6' = A x6 + B u + f, the plant and the servo lag linearised at
    (x_op [4], u_op [2]) (default level flight, zero deflections): exact away from planing."""
    if params.actuators.mode == "no_lag":
        raise ParameterError("Actuators.mode", "no_lag",
                             "a servo with its lag (\"limited\" or \"ideal\"): the sampled "
                             "model holds a command, which a lag-free servo would apply as a step")
    x_op = np.zeros(4) if x_op is None else np.asarray(x_op, dtype=float)
    u_op = np.zeros(2) if u_op is None else np.asarray(u_op, dtype=float)
    Ap, Bp = plant_jacobians(params, x_op, u_op)
    f_op = plant_rhs_value(params, x_op, u_op)
    om = params.actuators.omega
    A = np.zeros((6, 6))
    A[:4, :4], A[:4, 4:] = Ap, Bp
    A[4:, 4:] = -om * np.eye(2)
    B = np.zeros((6, 2))
    B[4:, :] = om * np.eye(2)
    f = np.zeros(6)
    f[:4] = f_op - Ap @ x_op - Bp @ u_op
    return A, B, f


def measurement_function(params: Params, names, imu_arm: float = 0.0) -> ca.Function:
    """``hssv_measure``: x6 -> the noise-free measurement of channels ``names``, the sensors'
    CasADi expression (:func:`~hssv_casadi.model.sensors.measurement`) on the model's x'."""
    x6 = ca.SX.sym("x6", 6)
    p = params.to_vector()
    xdot = build()["hssv_plant_rhs"](x6[:4], x6[4:], p)
    g = float(plant_rhs_value(params)[1])     # the gravity term on w' (x = 0, u = 0, no planing)
    y = measurement(tuple(names), x6[:4], x6[4:], xdot, V=params.vehicle.V, g=g,
                    imu_arm=imu_arm)
    return ca.Function("hssv_measure", [x6], [y], ["x6"], ["y"])


def measurement_rows(params: Params, names, x6_op=None, imu_arm: float = 0.0):
    """(C, y0): the exact Jacobian of the measurement at ``x6_op`` (default 0) and the offset
    with y = C x6 + y0 there."""
    h = measurement_function(params, names, imu_arm)
    x6_op = np.zeros(6) if x6_op is None else np.asarray(x6_op, dtype=float)
    x = ca.SX.sym("x", 6)
    C = np.array(ca.Function("J", [x], [ca.jacobian(h(x), x)])(x6_op))
    y0 = np.array(h(x6_op)).ravel() - C @ x6_op
    return C, y0


def sampled_plant(params: Params, suite: SensorSuite, Ts: float | None = None, *,
                  process_noise=PROCESS_NOISE, x_op=None, u_op=None) -> SampledPlant:
    """The :class:`SampledPlant` of ``params`` read by ``suite`` at period ``Ts``
    (default the suite's, ``1 / rate_hz``).

    Parameters
    ----------
    params : Params
        The vehicle and servos (the law in it is not used).
    suite : SensorSuite
        The channels; R is its white-noise covariance at Ts (``noise_covariance``).
    Ts : float, optional
        Controller period [s].
    process_noise : sequence of 4 float
        Densities on w', q', delta_c', delta_f' (:data:`PROCESS_NOISE`).
    x_op, u_op : sequence of float, optional
        Operating point (plant state, deflections); default 0.

    Returns
    -------
    SampledPlant
    """
    if not isinstance(suite, SensorSuite):
        raise ParameterError("suite", type(suite).__name__, "a SensorSuite")
    Ts = suite.Ts if Ts is None else check_period(Ts)
    qn = np.asarray(process_noise, dtype=float)
    if qn.shape != (4,) or not np.all(np.isfinite(qn)) or np.any(qn < 0):
        raise ParameterError("process_noise", process_noise, "4 densities >= 0")
    A, B, f = continuous_model(params, x_op, u_op)
    Ad, Bd, cd = zoh(A, B, Ts, f)
    G = np.zeros((6, 4))
    G[1, 0], G[2, 1], G[4, 2], G[5, 3] = 1.0, 1.0, 1.0, 1.0
    Qc = np.diag(qn ** 2)
    Qd = van_loan_noise(A, G, Qc, Ts)
    x6_op = np.concatenate([np.zeros(4) if x_op is None else np.asarray(x_op, float),
                            np.zeros(2) if u_op is None else np.asarray(u_op, float)])
    C, y0 = measurement_rows(params, suite.measurement_names(), x6_op, suite.imu_arm)
    R = suite.noise_covariance(Ts)
    return SampledPlant(A, B, f, Ad, Bd, cd, C, y0, Qd, R, G, Qc, Ts,
                        suite.measurement_names())
