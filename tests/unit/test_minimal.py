"""Minimal realisations without slycot: the fin-to-depth transfer python-control can use."""

import control
import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.linear.linearize import linearize
from hssv_casadi.analysis.linear.minimal import dc_gain, kalman_reduce, plant_transfer


def _freq(sys, w):
    return np.array([sys(1j * wk) for wk in w]).reshape(len(w), -1)


@pytest.mark.parametrize("convention", ["consistent", "published"])
def test_fin_to_depth_is_second_order_with_a_finite_dc_gain(convention):
    params = hc.Params(vehicle=hc.Vehicle(convention=convention))
    full = linearize(params)[0, 1]                       # delta_f -> z, 4 states
    red = plant_transfer(params, "delta_f", "z")
    g = red.system
    assert g.nstates == 2 and g.input_labels == ["delta_f"] and g.output_labels == ["z"]
    # the double pole at 0 (z and theta integrate) is what was removed, with a wide gap
    # between the kept and the dropped directions (the decision is not a close call)
    assert np.all(np.abs(red.removed_eigenvalues) < 1e-6) and red.removed_eigenvalues.size == 2
    assert red.largest_dropped < 1.0 < red.smallest_kept and red.gap > 1e10
    # the remaining poles are the non-zero eigenvalues of A
    ev = np.linalg.eigvals(full.A)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(g.A)),
                       np.sort_complex(ev[np.abs(ev) > 1e-6]), rtol=1e-12)
    # the same input-output map: frequency responses agree to rounding
    w = np.logspace(-1, 3, 40)
    assert np.allclose(_freq(g, w), _freq(full, w), rtol=1e-9, atol=0)
    # python-control's dcgain is finite and is the limit of the full response at s -> 0:
    # Re G(j w) - G(0) = O(w^2), with a constant of the order of 1/omega_n^2 of the
    # remaining pair (the full system cannot be evaluated much closer to 0: it is singular
    # there, which is the whole point)
    k = float(control.dcgain(g))
    assert np.isfinite(k) and k != 0.0
    wn2 = abs(np.linalg.det(g.A))
    for wk in (0.1, 0.03, 0.01):
        assert abs(full(1j * wk).real - k) <= 2.0 * wk ** 2 / wn2 * abs(k)
    assert dc_gain(linearize(params))[0, 1] == pytest.approx(k, rel=1e-12)


def test_cavitator_to_depth_integrates():
    """No cancellation from the cavitator: four states stay and the static gain is inf."""
    red = plant_transfer(hc.Params(), "delta_c", "z")
    assert red.system.nstates == 4 and red.removed_eigenvalues.size == 0
    assert dc_gain(red.system)[0, 0] == np.inf


def test_kalman_reduce_on_a_textbook_system():
    # modes at -1 (controllable, observable), -2 (uncontrollable), -3 (unobservable)
    A = np.diag([-1.0, -2.0, -3.0])
    T = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    B = np.array([[1.0], [0.0], [1.0]])
    C = np.array([[1.0, 1.0, 0.0]])
    (Am, Bm, Cm, _), info = kalman_reduce(T @ A @ T.T, T @ B, C @ T.T)
    assert Am.shape == (1, 1) and Am[0, 0] == pytest.approx(-1.0, rel=1e-12)
    assert np.sort(info["removed_eigenvalues"].real) == pytest.approx([-3.0, -2.0])
    assert (Cm @ Bm)[0, 0] == pytest.approx(1.0, rel=1e-12)
