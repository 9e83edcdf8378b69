"""Sample sets of named values: a full-factorial grid, seeded uniform samples, a Latin
hypercube (scipy.stats.qmc)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from ..errors import ParameterError
from ..runtime.checks import check_budget
from .names import check_name


#: Bytes an axis value of a Grid takes while it is made (a float64 and a Python float in a
#: tuple).
AXIS_VALUE_BYTES = 40


def check_count(name: str, n) -> int:
    """``n`` if it is an integer >= 1, else a ParameterError naming ``name``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(name, n, "an integer >= 1")
    return int(n)


def _range(name: str, r) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in r)
    except (TypeError, ValueError):
        raise ParameterError(name, r, "a (low, high) pair of numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not hi > lo:
        raise ParameterError(name, r, "a non-empty range: finite low < high")
    return lo, hi


@dataclass(frozen=True)
class Grid:
    """Full-factorial grid: ``axes`` maps a name to its values (first axis varies slowest)."""

    axes: dict

    def __post_init__(self) -> None:
        if not self.axes:
            raise ParameterError("Grid.axes", self.axes, "at least one named axis")
        clean = {}
        for k, v in self.axes.items():
            check_name(k)
            a = np.asarray(v, dtype=float).ravel()
            if a.size < 1 or not np.all(np.isfinite(a)):
                raise ParameterError(f"Grid.axes[{k!r}]", v, "a non-empty list of finite values")
            clean[k] = tuple(float(x) for x in a)
        object.__setattr__(self, "axes", clean)

    @staticmethod
    def linspace(name: str, lo: float, hi: float, n: int) -> tuple[str, tuple[float, ...]]:
        lo, hi = _range(f"grid {name!r}", (lo, hi))
        n = check_count(f"grid {name!r} n", n)
        # before the axis is made: its values as an array and as a tuple of floats
        check_budget(f"grid {name!r} n", n, n, AXIS_VALUE_BYTES, "a grid axis",
                     "fewer points on this axis")
        return name, tuple(float(v) for v in np.linspace(lo, hi, n))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def n(self) -> int:
        return int(np.prod([len(v) for v in self.axes.values()]))

    def values(self) -> np.ndarray:
        """(n, n_names) grid points, the first axis varying slowest."""
        mesh = np.meshgrid(*[np.array(v) for v in self.axes.values()], indexing="ij")
        return np.column_stack([m.ravel() for m in mesh])


@dataclass(frozen=True)
class RandomUniform:
    """``n`` independent uniform samples of each named range; chunk c uses its own seed."""

    ranges: dict
    n: int
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.ranges:
            raise ParameterError("RandomUniform.ranges", self.ranges, "at least one name")
        object.__setattr__(self, "ranges", {check_name(k): _range(f"range {k!r}", v)
                                            for k, v in self.ranges.items()})
        check_count("samples n", self.n)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.ranges)

    def values(self, chunk_size: int) -> np.ndarray:
        """(n, n_names) samples; chunk c of ``chunk_size`` draws from child c of
        ``SeedSequence(seed)``, so the samples do not depend on who runs the chunks."""
        lo = np.array([r[0] for r in self.ranges.values()])
        hi = np.array([r[1] for r in self.ranges.values()])
        seeds = np.random.SeedSequence(self.seed).spawn(-(-self.n // chunk_size))
        parts = []
        for c, s in enumerate(seeds):
            m = min(chunk_size, self.n - c * chunk_size)
            u = np.random.default_rng(s).random((m, lo.size))
            parts.append(lo + (hi - lo) * u)
        return np.vstack(parts)


@dataclass(frozen=True)
class LatinHypercube(RandomUniform):
    """Latin hypercube of ``n`` samples over the named ranges (scipy.stats.qmc, seeded)."""

    def values(self) -> np.ndarray:
        """(n, n_names) samples, drawn whole from ``seed`` (independent of the chunking)."""
        lo = np.array([r[0] for r in self.ranges.values()])
        hi = np.array([r[1] for r in self.ranges.values()])
        u = qmc.LatinHypercube(d=lo.size, seed=np.random.default_rng(self.seed)).random(self.n)
        return lo + (hi - lo) * u
