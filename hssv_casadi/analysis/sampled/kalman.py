"""The steady-state Kalman filter of a sampled plant (DARE), and the refusal of a suite that
leaves a state unobservable (docs/estimation.md §2).

The filter runs in the predict/correct form at each sample k (no computation delay: the
command computed from y_k is applied at t_k and held to t_{k+1}):

    xf_k     = xp_k + M (y_k - C xp_k - y0)          correct (M = P C^T (C P C^T + R)^-1)
    xp_{k+1} = Ad xf_k + Bd u_k + cd                 predict

P is the stabilising solution of the DARE P = Ad P Ad^T - Ad P C^T S^-1 C P Ad^T + Qd (the
prior covariance), P_post = (I - M C) P the posterior's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ...base import vectors as layout
from ...base.errors import NoStabilisingSolution, UnobservableSuite
from .sampled_plant import SampledPlant

#: A state is named unobservable when more than this part (in norm) of its axis lies in the
#: unobservable subspace. The basis is orthonormal to rounding (1e-15), so any value far
#: above rounding and far below 1 separates "some of it cannot be seen" from "all of it is
#: seen"; the decisions measured here are 0 (to 1e-15) or >= 0.6.
UNOBSERVABLE_WEIGHT = 1e-6


@dataclass(frozen=True)
class SteadyKalman:
    """A steady-state Kalman filter.

    Attributes
    ----------
    P : numpy.ndarray
        Prior (predicted) error covariance (6 x 6).
    P_post : numpy.ndarray
        Posterior (corrected) error covariance.
    M : numpy.ndarray
        Correction gain (6 x ny).
    S : numpy.ndarray
        Innovation covariance C P C^T + R.
    residual : float
        Relative residual of the DARE (||lhs - rhs|| / ||P||).
    spectral_radius : float
        Largest |eigenvalue| of the error dynamics Ad (I - M C), < 1.
    """

    P: np.ndarray
    P_post: np.ndarray
    M: np.ndarray
    S: np.ndarray
    residual: float
    spectral_radius: float

    def std(self, name: str, posterior: bool = True) -> float:
        """Standard deviation of the estimate's error of state ``name`` (x6 names)."""
        i = layout.index(layout.FEEDBACK_STATES, name, "state")
        P = self.P_post if posterior else self.P
        return float(np.sqrt(P[i, i]))


def require_observable(plant: SampledPlant, suite_name: str = "") -> None:
    """Raise :class:`~hssv_casadi.base.errors.UnobservableSuite` naming the states the
    suite leaves unobservable (module constant :data:`UNOBSERVABLE_WEIGHT`)."""
    obs = plant.observability()
    if obs.detectable:
        return
    w = obs.weights()
    order = np.argsort(-w)
    names = tuple(layout.FEEDBACK_STATES[i] for i in order if w[i] > UNOBSERVABLE_WEIGHT)
    raise UnobservableSuite(suite_name or "+".join(plant.names), names, plant.Ts)


def steady_state_kalman(plant: SampledPlant, Qd=None, R=None, suite_name: str = "") \
        -> SteadyKalman:
    """The steady-state filter of ``plant`` (its Qd and R unless given).

    Parameters
    ----------
    plant : SampledPlant
        The sampled model.
    Qd, R : array_like, optional
        Process and measurement noise covariances the filter assumes.
    suite_name : str
        The suite's name for the refusal's message.

    Returns
    -------
    SteadyKalman

    Raises
    ------
    UnobservableSuite
        The suite leaves a state unobservable.
    NoStabilisingSolution
        The DARE has no stabilising solution (R not positive definite).
    """
    require_observable(plant, suite_name)
    Qd = plant.Qd if Qd is None else np.asarray(Qd, dtype=float)
    R = plant.R if R is None else np.asarray(R, dtype=float)
    if np.min(np.linalg.eigvalsh(R)) <= 0.0:
        raise NoStabilisingSolution(
            "the measurement noise covariance R is not positive definite (a noise-free "
            "channel): a Kalman filter needs noise on every channel")
    Ad, C = plant.Ad, plant.C
    P = sla.solve_discrete_are(Ad.T, C.T, Qd, R)
    P = 0.5 * (P + P.T)
    S = C @ P @ C.T + R
    M = np.linalg.solve(S, C @ P).T
    rhs = Ad @ P @ Ad.T - Ad @ P @ C.T @ np.linalg.solve(S, C @ P @ Ad.T) + Qd
    residual = float(np.linalg.norm(P - rhs) / max(np.linalg.norm(P), 1e-300))
    I_MC = np.eye(6) - M @ C
    P_post = I_MC @ P @ I_MC.T + M @ R @ M.T            # Joseph form: symmetric, >= 0
    rho = float(np.max(np.abs(np.linalg.eigvals(Ad @ I_MC))))
    if not rho < 1.0:
        raise NoStabilisingSolution(f"the Kalman filter's error dynamics have spectral "
                                    f"radius {rho:.6g} >= 1")
    return SteadyKalman(P, 0.5 * (P_post + P_post.T), M, S, residual, rho)
