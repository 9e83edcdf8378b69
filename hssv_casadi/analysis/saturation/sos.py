"""Quartic forms and their sum-of-squares (Gram) certificates (docs/saturation.md §8).

A form (homogeneous polynomial) of degree 4 in N variables is held as its coefficient vector
over :attr:`QuarticForms.m4`, the degree-4 monomials (exponent tuples, in the order of
``itertools.combinations_with_replacement``). It is a sum of squares when
``f = m^T Q m`` for some Gram matrix ``Q >= 0``, m the degree-2 monomials
(:attr:`QuarticForms.m2`); :meth:`QuarticForms.gram_map` is the linear map vec(Q) -> f.

Everything a certificate needs is linear in its unknowns and built here once: products of two
quadratic forms ``(z^T S z)(z^T H z)`` (an S-procedure multiplier times a sector condition),
fourth powers ``(g^T z)^4`` (a slab inclusion), and ``grad p . (F z)`` (the derivative of a
quartic p of the first n variables along a linear field). :func:`certified_min_eig` is the
numpy re-check of a solver's Gram matrix: the least-norm correction that makes ``m^T Q m``
equal the polynomial exactly, then the smallest eigenvalue (> 0 certifies, up to float64
eigenvalue rounding, far below the margins used).
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from ...base.errors import ParameterError


def monomials(N: int, d: int) -> list:
    """Exponent tuples of the degree-d monomials in N variables."""
    out = []
    for c in itertools.combinations_with_replacement(range(N), d):
        e = [0] * N
        for i in c:
            e[i] += 1
        out.append(tuple(e))
    return out


def _add(*es) -> tuple:
    return tuple(int(sum(t)) for t in zip(*es))


class QuarticForms:
    """Degree-4 forms in N variables with their degree-2 Gram basis."""

    def __init__(self, N: int):
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= 16:
            raise ParameterError("N", N, "an integer number of variables in [1, 16]")
        self.N = int(N)
        self.m2 = monomials(self.N, 2)
        self.m4 = monomials(self.N, 4)
        self.index = {m: i for i, m in enumerate(self.m4)}
        self._unit = [tuple(int(i == k) for i in range(self.N)) for k in range(self.N)]
        nb = len(self.m2)
        rows, cols = [], []
        for a in range(nb):
            for b in range(nb):
                rows.append(self.index[_add(self.m2[a], self.m2[b])])
                cols.append(a + b * nb)
        self._gram = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(self.m4), nb * nb))
        self._count = np.asarray(self._gram.sum(axis=1)).ravel()
        self._gram_rows = np.array(rows)

    @property
    def size(self) -> int:
        """The number of degree-4 monomials in N variables (the length of a coefficient vector)."""
        return len(self.m4)

    def gram_map(self) -> sp.csr_matrix:
        """vec(Q) (column-major, len(m2)^2) -> coefficients of m^T Q m."""
        return self._gram

    def product_map(self, H) -> sp.csr_matrix:
        """vec(S) (column-major, N x N) -> coefficients of (z^T S z)(z^T H z), H symmetric."""
        H = np.asarray(H, float)
        N = self.N
        rows, cols, vals = [], [], []
        nz = [(c, d, H[c, d]) for c in range(N) for d in range(N) if H[c, d] != 0.0]
        for a in range(N):
            for b in range(N):
                ab = _add(self._unit[a], self._unit[b])
                for c, d, h in nz:
                    rows.append(self.index[_add(ab, self._unit[c], self._unit[d])])
                    cols.append(a + b * N)
                    vals.append(h)
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.size, N * N))

    def product(self, S, H) -> np.ndarray:
        """Coefficients of (z^T S z)(z^T H z)."""
        return self.product_map(H) @ np.asarray(S, float).flatten(order="F")

    def fourth_power(self, g) -> np.ndarray:
        """Coefficients of (g^T z)^4."""
        G = np.outer(g, g)
        return self.product(G, G)

    def quadratic_square_gram(self, M) -> np.ndarray:
        """A Gram matrix h h^T of (z^T M z)^2, h the quadratic form on the m2 basis."""
        M = np.asarray(M, float)
        h = np.empty(len(self.m2))
        for k, a in enumerate(self.m2):
            idx = [i for i, e in enumerate(a) for _ in range(e)]   # (i, i) or (i, j), i < j
            h[k] = M[idx[0], idx[1]] * (1.0 if idx[0] == idx[1] else 2.0)
        return np.outer(h, h)

    def embed_map(self, small: "QuarticForms") -> sp.csr_matrix:
        """Coefficients of a form of ``small``'s variables -> the same form here, those
        variables being the first ``small.N`` of this space's."""
        pad = (0,) * (self.N - small.N)
        rows = [self.index[m + pad] for m in small.m4]
        return sp.csr_matrix((np.ones(len(rows)), (rows, list(range(len(rows))))),
                             shape=(self.size, small.size))

    def gradient_field_map(self, small: "QuarticForms", F) -> sp.csr_matrix:
        """Coefficients c of a quartic p of the first ``small.N`` variables -> coefficients
        of grad p . (F z), F of shape (small.N, N) (the field of those variables)."""
        F = np.asarray(F, float)
        n, N = small.N, self.N
        if F.shape != (n, N):
            raise ParameterError("F", F.shape, f"shape ({n}, {N})")
        rows, cols, vals = [], [], []
        for j, al in enumerate(small.m4):
            for k in range(n):
                if al[k] == 0:
                    continue
                base = list(al) + [0] * (N - n)
                base[k] -= 1
                for m in range(N):
                    if F[k, m] != 0.0:
                        e = list(base)
                        e[m] += 1
                        rows.append(self.index[tuple(e)])
                        cols.append(j)
                        vals.append(al[k] * F[k, m])
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.size, small.size))

    def evaluate(self, c, Z) -> np.ndarray:
        """Values of the form c at the rows of Z (m, N)."""
        Z = np.atleast_2d(np.asarray(Z, float))
        E = np.array(self.m4)
        return np.prod(Z[:, None, :] ** E[None, :, :], axis=2) @ np.asarray(c, float)

    def corrected_gram(self, c, Q) -> np.ndarray:
        """Q + Delta, Delta the least-norm symmetric correction with m^T (Q + Delta) m equal
        to the form c exactly (each coefficient's residual shared equally over the Gram
        entries that produce its monomial)."""
        Q = np.asarray(Q, float)
        Q = (Q + Q.T) / 2
        r = np.asarray(c, float) - self._gram @ Q.flatten(order="F")
        d = (r / self._count)[self._gram_rows]
        nb = len(self.m2)
        return Q + d.reshape(nb, nb, order="F")


def certified_min_eig(space: QuarticForms, c, Q) -> float:
    """Smallest eigenvalue of the exactly corrected Gram matrix of the form c (Q: a solver's
    Gram). > 0: c is a sum of squares, strictly positive on the sphere."""
    G = space.corrected_gram(c, Q)
    if not np.all(np.isfinite(G)):
        return -np.inf
    return float(np.linalg.eigvalsh((G + G.T) / 2).min())


__all__ = ["QuarticForms", "certified_min_eig", "monomials"]
