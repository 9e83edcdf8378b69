"""The saturated loop over a box of vehicles (analysis/saturation/robust_box.py,
docs/robust.md): the polytope's remainder holds the true Jacobians, and a box with an unstable
vertex is refused before any LMI."""

import numpy as np
import pytest

from hssv_casadi.analysis.linear.trim import trim
from hssv_casadi.analysis.saturation import robust_box as rb
from hssv_casadi.analysis.saturation import robust_lmi as rl
from hssv_casadi.analysis.saturation.saturated_loop import saturated_loop
from hssv_casadi.base.errors import NotStabilising, ParameterError
from hssv_casadi.control import controllers
from hssv_casadi.model.params import Params

pytestmark = pytest.mark.unit


def _loop(name):
    return saturated_loop(controllers.by_name(name).params(Params()), name=name)


def test_true_jacobians_lie_within_the_interpolation_and_its_remainder():
    loop = _loop("lqr-rate")
    box = rb.ParameterBox.relative(loop.params, 0.10)
    data = rb.loop_over_box(loop, box)
    A0, D, _, _, fa = data.maps
    fa_, fl = rb._coef_function(loop.params)
    Ginv = np.linalg.inv(rb.g_of(rb._theta_points(rb.nominal(loop.params))).T)
    tp = trim(loop.params)
    rng = np.random.default_rng(3)
    edges = data.L_edges
    for th in box.lo + (box.hi - box.lo) * rng.random((4, 6)):
        # the exact Jacobian of that vehicle, by Newton on the full graph (saturated_loop)
        true = saturated_loop(box.params_at(loop.params, th), trim_point=tp).A
        assert np.allclose(true, data.linear_part(th), rtol=1e-10, atol=1e-9)
        ci = min(int(np.searchsorted(edges, th[1], side="right") - 1), len(edges) - 2)
        La, Lb = edges[ci], edges[ci + 1]
        Fa, Fb = (rb._F_from_stacked(np.array(fl(L)[0]).reshape(4, rb.N_COEF_ALL), Ginv)
                  for L in (La, Lb))
        t = rb._phi_t(th[1], La, Lb)
        a_lin = (Fa + t * (Fb - Fa)) @ rb.g_of(th)[0]
        a_all = np.concatenate([a_lin, np.array(fa(th)[0]).ravel()[rb.N_COEF:]])
        pred = A0 + np.einsum("k,kij->ij", a_all, D)
        # the remainder bound holds, and is not vacuous (the prediction is off somewhere)
        assert np.all(np.abs(true - pred) <= data.remainder[ci] + 1e-9)
        assert np.abs(true - pred).max() > 0


def test_a_box_with_an_unstable_vertex_is_refused():
    loop = _loop("pp-slow")
    box = rb.ParameterBox.relative(loop.params, 0.30)
    # the vertex (m, L, n low; V, sigma, Cx0 high) flies pp-slow's law unstably: checked by
    # the eigenvalues of that vehicle's own exact Jacobian
    th = np.array([box.lo[0], box.lo[1], box.lo[2], box.hi[3], box.hi[4], box.hi[5]])
    vert = saturated_loop(box.params_at(loop.params, th), trim_point=trim(loop.params))
    assert np.max(vert.poles.real) > 0
    with pytest.raises(NotStabilising, match="vertex"):
        rl.robust_certify(loop, box)


def test_bad_boxes_are_refused_naming_the_parameter():
    with pytest.raises(ParameterError, match="box.L"):
        rb.ParameterBox(np.ones(6), np.array([1, 0.5, 1, 1, 1, 1.0]))
    with pytest.raises(ParameterError, match="rel"):
        rb.ParameterBox.relative(Params(), 0.7)
