"""The planing onset's certified bounds over the +-10 % box (analysis/lpv/onset_bound.py):
below (above) the onset at every vertex and at sampled interior points, the onset computed
independently as the root of the immersion h'(w) = 0; the interval enclosure contains every
sampled value; a box with vehicles whose cavity is not real is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.optimize

from hssv_casadi.analysis.lpv.interval import Program
from hssv_casadi.analysis.lpv.onset_bound import (BOUND_TOL, box_vertices, onset_bound,
                                                  onset_function)
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.model import cavity
from hssv_casadi.model.params import Vehicle


@pytest.fixture(scope="module")
def bound():
    return onset_bound(Vehicle(), 0.10)


def onset_by_root(v: Vehicle) -> float:
    """|w| where the transom first touches the wall: the root of the planing force's
    immersion h'(w) = L w/(R V) - R' (docs/model.md §4), found by brentq on the CasADi
    expression of model/cavity.immersion without its fmax (not the closed-form onset)."""
    c = cavity.planing_coefficients(v.L, v.Rn, v.R, v.V, v.sigma, v.rho)

    def h(w):
        return float(c.immersion_per_w * w - c.gap)

    return scipy.optimize.brentq(h, 0.0, 50.0, xtol=1e-14, rtol=4 * np.finfo(float).eps)


def test_bounds_hold_at_every_vertex_and_inside(bound, rng):
    base = Vehicle()
    points = box_vertices(bound)
    assert len(points) == 64
    for u in rng.uniform(0.0, 1.0, size=(150, 6)):
        points.append(dict(zip(bound.names, bound.lo + u * (bound.hi - bound.lo))))
    onsets = np.array([onset_by_root(dataclasses.replace(base, **p)) for p in points])
    # the certified bounds against an independent root to ~1e-14 relative (brentq's xtol)
    assert np.all(bound.lower <= onsets) and np.all(onsets <= bound.upper)
    # tight: the vertices reach the bounds (monotone proof), to the root's tolerance 1e-12
    assert bound.monotone
    assert np.min(onsets) - bound.lower < 1e-12 and bound.upper - np.max(onsets) < 1e-12
    # the branch and bound reaches them within its tolerance, on its own
    assert bound.bisection_lower <= np.min(onsets) < bound.bisection_lower + BOUND_TOL
    assert bound.bisection_upper >= np.max(onsets) > bound.bisection_upper - BOUND_TOL
    # the range 0.52-2.23 m/s (16 Latin-hypercube vehicles) lies inside
    assert bound.lower < 0.52 and bound.upper > 2.23
    assert bound.signs == {"m": 0, "L": -1, "n": 0, "V": 1, "sigma": -1, "Cx0": 0}
    v_min = bound.vehicle(base, "min")
    assert abs(v_min.planing_onset_w - bound.lower) < 1e-12


def test_the_enclosure_contains_every_sampled_value(bound, rng):
    f = onset_function(Vehicle())
    prog = Program(f)
    # random sub-boxes of the box, and random points in each
    a = rng.uniform(0.0, 1.0, size=(40, 6))
    b = rng.uniform(0.0, 1.0, size=(40, 6))
    span = bound.hi - bound.lo
    lo, hi = bound.lo + np.minimum(a, b) * span, bound.lo + np.maximum(a, b) * span
    (elo, ehi), (glo, ghi) = prog.enclose(lo, hi)
    for k in range(40):
        for u in rng.uniform(0.0, 1.0, size=(10, 6)):
            p = lo[k] + u * (hi[k] - lo[k])
            val, grad = (np.array(o).ravel() for o in f(p))
            assert elo[k, 0] <= val[0] <= ehi[k, 0]
            assert np.all(glo[k] <= grad) and np.all(grad <= ghi[k])


def test_a_box_with_unreal_cavities_is_refused():
    # +-30 % reaches sigma = 0.039 with L = 2.34 m: no real cavity radius at the transom
    # there (the K2 radicand < 0: docs/model.md §2)
    with pytest.raises(ParameterError, match="onset box.*cavity"):
        onset_bound(Vehicle(), 0.30)
    with pytest.raises(ParameterError, match="rel"):
        onset_bound(Vehicle(), 1.5)
