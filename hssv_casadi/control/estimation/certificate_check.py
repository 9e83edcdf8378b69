"""The sampled loop's certificate checked by simulation, with the sensors' noise
(docs/estimation.md §6): never trusted alone.

Starts on 0.99 x the certified ellipsoid's boundary (all of X: plant, servos and the
controller's state, so the estimation error too) fly the Python-hosted sampled loop with the
full model (planing, both servo limits) and the suite's noise. A start passes when the run
stays finite, never touches the cavity wall (planing force 0 throughout: the slab of the
certificate), and ends within the bound the certificate gives plus the noise's band:

    |dx_i(T)| <= e^{-alpha T} sqrt((P^-1)_ii) + 5 sigma_i

(the noise-free loop's V decays at least like e^{-2 alpha t}, so each coordinate of dX is
within e^{-alpha t} of the ellipsoid's extent; sigma_i the noise's stationary standard deviation
of the linear loop, discrete Lyapunov; 5 sigma: a Gaussian leaves it with probability 6e-7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...analysis.sampled.loop_analysis import loop_noise
from ...analysis.sampled.sampled_certificate import SampledCertificate
from ...base.errors import CertificateBug
from ...model.params import Params
from .output_feedback import OutputFeedback
from .sampled_loop import simulate_sampled


@dataclass(frozen=True)
class SampledCheck:
    """Counts of a certificate's simulation check.

    Attributes
    ----------
    n_starts, n_passed : int
        Starts flown and passed.
    worst_ratio : float
        Max over starts and states z, w, theta of |dx_i(T)| over its bound.
    planing_contacts : int
        Starts that touched the cavity wall.
    """

    n_starts: int
    n_passed: int
    worst_ratio: float
    planing_contacts: int

    def require(self) -> "SampledCheck":
        """Raise CertificateBug unless every start passed."""
        if self.n_passed != self.n_starts:
            raise CertificateBug(f"{self.n_starts - self.n_passed} of {self.n_starts} certified "
                                 f"starts of the sampled loop failed their simulation check "
                                 f"(worst ratio {self.worst_ratio:.3g}, planing contacts "
                                 f"{self.planing_contacts})")
        return self


def check_sampled(cert: SampledCertificate, ctrl: OutputFeedback,
                  params: Params | None = None, *, n_starts: int = 4, t_final: float = 2.0,
                  seed: int = 0) -> SampledCheck:
    """Fly ``n_starts`` starts on 0.99 x the boundary of ``cert`` (module docstring)."""
    params = params or Params()
    rng = np.random.default_rng(seed)
    starts = cert.sample(n_starts, rng, boundary=True, scale=0.99)
    noise_stats = loop_noise(ctrl.plant, ctrl.linear, params.actuators.omega)
    sigma = np.sqrt(np.diag(noise_stats.covariance))[:6]
    extent = np.sqrt(np.diag(np.linalg.inv(cert.P)))[:6]
    passed, worst, contacts = 0, 0.0, 0
    for j, dX in enumerate(starts):
        X0 = cert.X_eq + dX
        run = simulate_sampled(ctrl, params, x0=X0[:6], xhat0=X0[6:], t_final=t_final,
                               seed=seed, run=j)
        touched = bool(np.any(run.signal("planing_force") != 0.0))
        contacts += touched
        if run.diverged:
            worst = math.inf
            continue
        T = run.t[-1]
        bound = math.exp(-cert.alpha * T) * extent + 5.0 * sigma
        dx = np.abs(run.x[-1] - cert.X_eq[:6])
        ratio = float(np.max((dx / bound)[[0, 1, 3]]))
        worst = max(worst, ratio)
        passed += int(ratio <= 1.0 and not touched)
    return SampledCheck(n_starts, passed, worst, contacts)
