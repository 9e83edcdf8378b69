"""State-feedback gains by pole placement, in the paper's sign convention delta = +K x.

This module holds the scipy/python-control baselines; the robust minimum-condition-number
design of the paper is built on top of them.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

PAPER_POLES = (-5.0, -15.0, -58.0, -178.0)


def condition_number_fro(X: np.ndarray) -> float:
    """kappa_F(X) = ||X||_F ||X^-1||_F."""
    return float(np.linalg.norm(X, "fro") * np.linalg.norm(np.linalg.inv(X), "fro"))


def place_scipy(A, B, poles, method: str = "YT") -> tuple[np.ndarray, np.ndarray]:
    """(K, X) from ``scipy.signal.place_poles`` with A + B K having the requested poles and
    eigenvector matrix X (columns normalised to unit length)."""
    res = scipy.signal.place_poles(np.asarray(A, float), np.asarray(B, float), poles,
                                   method=method)
    K = -np.asarray(res.gain_matrix)
    _, X = np.linalg.eig(np.asarray(A, float) + np.asarray(B, float) @ K)
    return K, X
