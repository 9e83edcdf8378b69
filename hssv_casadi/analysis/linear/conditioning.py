"""How sensitive the eigenvalues of a matrix are: condition numbers of the eigenvector matrix,
eigenvalue condition numbers, and pairing achieved poles with requested ones.

Used by the placement (its objective and acceptance), the robustness studies and the design
report.

>>> import numpy as np
>>> round(conditioning(np.diag([-1.0, -2.0])).kappa_F, 12)
2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


# --------------------------------------------------------------------------------------
# Condition numbers
# --------------------------------------------------------------------------------------
def condition_number_fro(X: np.ndarray) -> float:
    """kappa_F(X) = ||X||_F ||X^-1||_F."""
    return float(np.linalg.norm(X, "fro") * np.linalg.norm(np.linalg.inv(X), "fro"))


def condition_number_2(X: np.ndarray) -> float:
    """kappa_2(X) = ||X||_2 ||X^-1||_2 (the one in the Bauer-Fike theorem)."""
    return float(np.linalg.cond(X, 2))


@dataclass(frozen=True)
class Conditioning:
    """How sensitive the eigenvalues of a (closed-loop) matrix are.

    Attributes
    ----------
    eigenvalues : the eigenvalues (numpy order)
    eigenvectors : unit-length right eigenvectors (columns, complex)
    eigenvalue_condition : ||x_j|| ||y_j|| with y_j^H x_j = 1, per eigenvalue
    kappa_F : min over column scalings of kappa_F(X) = sum of eigenvalue_condition
    kappa_F_unit : kappa_F of the unit-column eigenvector matrix
    kappa_2_unit : kappa_2 of the unit-column eigenvector matrix (a valid Bauer-Fike factor;
        within sqrt(n) of the smallest over scalings, van der Sluis 1969)
    kappa_2_scaled : kappa_2 of the eigenvector matrix scaled as for kappa_F (also valid)
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    eigenvalue_condition: np.ndarray
    kappa_F: float
    kappa_F_unit: float
    kappa_2_unit: float
    kappa_2_scaled: float = math.inf

    @property
    def kappa_2(self) -> float:
        """The smaller of the two valid Bauer-Fike factors."""
        return min(self.kappa_2_unit, self.kappa_2_scaled)


def conditioning(A_cl: np.ndarray) -> Conditioning:
    """Eigenvalue conditioning of ``A_cl`` (infinite numbers for a defective matrix)."""
    A_cl = np.asarray(A_cl, dtype=float)
    lam, X = np.linalg.eig(A_cl)
    X = X / np.linalg.norm(X, axis=0)
    try:
        Y = np.linalg.inv(X)
        if not np.all(np.isfinite(Y)):
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        inf = np.full(lam.shape, np.inf)
        return Conditioning(readonly(lam), readonly(X), readonly(inf), math.inf, math.inf, math.inf)
    cond = np.linalg.norm(Y, axis=1)                      # ||x_j|| = 1
    return Conditioning(readonly(lam), readonly(X), readonly(cond), float(np.sum(cond)),
                        float(np.linalg.norm(X, "fro") * np.linalg.norm(Y, "fro")),
                        condition_number_2(X), condition_number_2(X * np.sqrt(cond)))


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a`` (result objects are frozen, their arrays too)."""
    a = np.array(a)
    a.setflags(write=False)
    return a


def match_poles(achieved, requested) -> tuple[np.ndarray, float]:
    """``achieved`` reordered to pair with ``requested`` (least total distance), and the
    largest relative error |achieved - requested| / |requested| (a requested 0 is measured
    against the largest requested modulus)."""
    achieved = np.asarray(achieved, dtype=complex)
    requested = np.asarray(requested, dtype=complex)
    cost = np.abs(achieved[None, :] - requested[:, None])
    import scipy.optimize   # deferred: scipy.optimize is 0.3 s of a start

    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    ordered = achieved[cols[np.argsort(rows)]]
    scale = np.abs(requested)
    scale = np.where(scale > 0, scale, max(float(np.max(scale)), 1.0))
    return ordered, float(np.max(np.abs(ordered - requested) / scale))
