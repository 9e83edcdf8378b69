"""The sampled output-feedback loop, linear: eigenvalues, noise-to-actuator RMS, estimate
covariance (docs/estimation.md §4). Pure: matrices in, results out.

Plant (:class:`~hssv_casadi.analysis.sampled.sampled_plant.SampledPlant`)
``x_{k+1} = Ad x_k + Bd u_k + cd + w_k``, ``y_k = C x_k + y0 + v_k``; controller
(:class:`LinearLaw`) ``xc_{k+1} = Ac xc_k + By y_k + Br r_k + c``,
``u_k = Cu xc_k + Dy y_k + Dr r_k + u0``. With X = [x; xc] the loop is

    X_{k+1} = Acl X_k + Bw w_k + Bv v_k + const,
    Acl = [[Ad + Bd Dy C, Bd Cu], [By C, Ac]],  Bw = [I; 0],  Bv = [Bd Dy; By]

and the stationary covariance of X is the solution of the discrete Lyapunov equation
``S = Acl S Acl^T + Bw Qd Bw^T + Bv R Bv^T``.

Actuator signals (the servo omega/(s + omega), linear: no limit active):
* fin angle delta_f(t_k) = x_k[5];
* fin rate over [t_k, t_k + Ts): delta'(t) = omega e^{-omega s} (u_k - delta_k), so its mean
  square over the interval is ``omega^2 E(u_k - delta_k)^2 (1 - e^{-2 omega Ts}) / (2 omega
  Ts)`` (exact for the held command), reported as the RMS of the rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ...base.errors import ParameterError
from .sampled_plant import SampledPlant


@dataclass(frozen=True)
class LinearLaw:
    """A discrete affine output-feedback law (the form ``hssv_ctrl_linear`` flies).

    ``xc_{k+1} = Ac xc + By y + Br r + c``,  ``u = Cu xc + Dy y + Dr r + u0``
    (r = [depth reference [m], its rate [m/s]]).
    """

    Ac: np.ndarray
    By: np.ndarray
    Br: np.ndarray
    c: np.ndarray
    Cu: np.ndarray
    Dy: np.ndarray
    Dr: np.ndarray
    u0: np.ndarray

    @property
    def nxc(self) -> int:
        """Controller state size."""
        return self.Ac.shape[0]

    def step(self, y, r, xc) -> tuple[np.ndarray, np.ndarray]:
        """(u, xc_next)."""
        y, r, xc = (np.asarray(v, dtype=float) for v in (y, r, xc))
        return (self.Cu @ xc + self.Dy @ y + self.Dr @ r + self.u0,
                self.Ac @ xc + self.By @ y + self.Br @ r + self.c)


@dataclass(frozen=True)
class LoopNoise:
    """Stationary statistics of the linear sampled loop driven by the noises.

    Attributes
    ----------
    eigenvalues : numpy.ndarray
        Eigenvalues of Acl (plant, servos, controller states).
    spectral_radius : float
        max |eigenvalue| (< 1: stable).
    covariance : numpy.ndarray
        Stationary covariance of X = [x6; xc].
    u_cov : numpy.ndarray
        Covariance of the command u_k (2 x 2).
    fin_angle_rms, fin_rate_rms : float
        RMS about the mean of the fin angle [rad] and of the fin rate over the interval
        [rad/s] (module docstring).
    cav_rate_rms : float
        The same for the cavitator's rate [rad/s].
    """

    eigenvalues: np.ndarray
    spectral_radius: float
    covariance: np.ndarray
    u_cov: np.ndarray
    fin_angle_rms: float
    fin_rate_rms: float
    cav_rate_rms: float


def closed_loop(plant: SampledPlant, law: LinearLaw):
    """(Acl, Bw, Bv) of the loop (module docstring)."""
    nx, nc = 6, law.nxc
    if law.By.shape != (nc, plant.ny) or law.Dy.shape != (2, plant.ny):
        raise ParameterError("law", f"By {law.By.shape}, Dy {law.Dy.shape}",
                             f"a law reading the plant's {plant.ny} measurements")
    Acl = np.block([[plant.Ad + plant.Bd @ law.Dy @ plant.C, plant.Bd @ law.Cu],
                    [law.By @ plant.C, law.Ac]])
    Bw = np.vstack([np.eye(nx), np.zeros((nc, nx))])
    Bv = np.vstack([plant.Bd @ law.Dy, law.By])
    return Acl, Bw, Bv


def loop_noise(plant: SampledPlant, law: LinearLaw, omega: float, Qd=None, R=None) \
        -> LoopNoise:
    """The stationary noise statistics of the loop driven by the measurement noise R (the
    plant's unless given) and the true process noise ``Qd`` (default **none**: the plant flown
    has no random disturbance; the plant's Qd is the filter's tuning, not a property of the
    vehicle); ``omega`` the servo bandwidth [rad/s]. An unstable loop gives inf RMS."""
    Qd = np.zeros((6, 6)) if Qd is None else np.asarray(Qd, dtype=float)
    R = plant.R if R is None else np.asarray(R, dtype=float)
    Acl, Bw, Bv = closed_loop(plant, law)
    lam = np.linalg.eigvals(Acl)
    rho = float(np.max(np.abs(lam)))
    n = Acl.shape[0]
    if not rho < 1.0:
        inf = float("inf")
        return LoopNoise(lam, rho, np.full((n, n), np.inf), np.full((2, 2), np.inf), inf, inf,
                         inf)
    Wn = Bw @ Qd @ Bw.T + Bv @ R @ Bv.T
    S = sla.solve_discrete_lyapunov(Acl, Wn)
    S = 0.5 * (S + S.T)
    # u = [Dy C, Cu] X + Dy v ;  u - delta = [Dy C - E, Cu] X + Dy v
    Gu = np.hstack([law.Dy @ plant.C, law.Cu])
    u_cov = Gu @ S @ Gu.T + law.Dy @ R @ law.Dy.T
    E = np.zeros((2, n))
    E[0, 4], E[1, 5] = 1.0, 1.0
    Ge = Gu - E
    e_cov = Ge @ S @ Ge.T + law.Dy @ R @ law.Dy.T
    a = omega * plant.Ts
    factor = omega ** 2 * (-np.expm1(-2.0 * a)) / (2.0 * a)
    return LoopNoise(lam, rho, S, u_cov, float(np.sqrt(S[5, 5])),
                     float(np.sqrt(factor * e_cov[1, 1])), float(np.sqrt(factor * e_cov[0, 0])))
