"""docs/model.md §10: the reference numbers of sections 2-4, to 1e-6 relative."""

import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.linear.linearize import linearize, plant_jacobians
from hssv_casadi.analysis.linear.trim import level_trim
from hssv_casadi.model.functions import build

REL = 1e-6


def printed(text: str, units: float = 1.0):
    """pytest.approx for a number as docs/model.md prints it: within ``units`` of its last digit
    (one unit covers rounding or truncation, the printing's own precision), or docs/model.md's
    1e-6 relative where that is looser."""
    digits = text.split("e")[0]
    decimals = len(digits.split(".")[1]) if "." in digits else 0
    exp = int(text.split("e")[1]) if "e" in text else 0
    step = 10.0 ** (exp - decimals)
    value = float(text)
    return pytest.approx(value, abs=max(units * step * (1 + 1e-9), REL * abs(value)))


def test_derived_quantities():
    v = hc.Vehicle()
    assert v.mass == printed("22.7005")
    assert v.x_cg == printed("1.092857")
    assert v.inertia_nose == printed("31.0681")
    assert v.inertia_cg == printed("3.9561")
    assert v.C == printed("0.0596980")
    assert v.C_cav == printed("2722.45")


def test_cavity():
    from hssv_casadi.model import cavity

    v = hc.Vehicle()
    assert float(cavity.cavity_k1(v.L, v.Rn, v.sigma)) == printed("0.544932")
    assert float(cavity.cavity_k2_radicand(v.L, v.Rn, v.sigma)) ** 0.5 == printed("0.889795")
    assert v.cavity_radius == printed("0.0901755")
    assert v.cavity_radius_rate == printed("-3.29655")
    # docs/model.md prints R' = 0.775109; (Rc - R)/R with its own Rc = 0.0901755 is 0.7751083 and
    # its own onset 1.64064 m/s implies 0.775108: the printed last digit is off (docs/model.md).
    gap = (v.cavity_radius - v.R) / v.R
    assert gap == pytest.approx((0.0901755 - 0.0508) / 0.0508, rel=REL)
    assert gap == printed("0.775109", units=1.5)
    assert v.planing_onset_w == printed("1.64064")


@pytest.mark.parametrize("w, fp", [(2.0, "-919.85"), (3.0, "-1929.13"), (3.5, "-2197.10"),
                                   (5.0, "-2789.99")])
def test_planing_force(w, fp):
    f = build()["hssv_planing"]
    p = hc.Params().to_vector()
    assert float(f(w, p)[0]) == printed(fp)
    assert -float(f(-w, p)[0]) == printed(fp)


def test_planing_force_zero_before_contact_and_largest_slope():
    f = build()["hssv_planing"]
    p = hc.Params().to_vector()
    assert float(f(1.0, p)[0]) == 0.0
    assert float(f(1.64, p)[0]) == 0.0
    ws = np.linspace(1.7, 6.0, 43001)
    ratio = np.array([abs(float(f(w, p)[0])) / w for w in ws])
    i = int(np.argmax(ratio))
    assert ratio[i] == printed("643.4")
    assert ws[i] == printed("2.92")


REFS = {
    "consistent": dict(A=[["2.74597", "79.94275"], ["-3.24425", "-5.83965"]],
                       B=[["-941.84088", "205.94801"], ["752.07606", "-243.31873"]],
                       eig=("-1.5468", "15.5218"), trim=("1.8412", "5.6910")),
    "published": dict(A=[["-15.30385", "47.45307"], ["-13.27193", "-23.88947"]],
                      B=[["-941.84088", "-1147.7889"], ["-752.07606", "-995.39479"]],
                      eig=("-19.597", "24.726"), trim=("7.5322", "-5.6910")),
}


@pytest.mark.parametrize("convention", ["consistent", "published"])
def test_linearisation_matches_model_md(convention):
    ref = REFS[convention]
    params = hc.Params(vehicle=hc.Vehicle(convention=convention))
    A, B = plant_jacobians(params)
    for i in range(2):
        for j in range(2):
            assert A[1 + i, 1 + j] == printed(ref["A"][i][j])
            assert B[1 + i, j] == printed(ref["B"][i][j])
    np.testing.assert_array_equal(A[0], [0.0, 1.0, 0.0, -75.0])
    np.testing.assert_array_equal(A[3], [0.0, 0.0, 1.0, 0.0])
    eig = np.linalg.eigvals(A)
    eig = eig[np.argsort(-np.abs(eig))]
    assert np.sort(np.abs(eig[2:])) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert eig[0].real == printed(ref["eig"][0])
    assert abs(eig[0].imag) == printed(ref["eig"][1])
    trim = level_trim(params)
    assert math.degrees(trim["delta_c"]) == printed(ref["trim"][0])
    assert math.degrees(trim["delta_f"]) == printed(ref["trim"][1])


def test_gravity_only_accelerates_w():
    f = hc.plant_rhs(hc.Params())
    xdot = np.array(f([0.0, 0.0, 0.0, 0.0], [0.0, 0.0])).ravel()
    np.testing.assert_allclose(xdot, [0.0, 9.81, 0.0, 0.0], atol=1e-12)


def test_statespace_has_names():
    sys = linearize(hc.Params())
    assert sys.state_labels == ["z", "w", "q", "theta"]
    assert sys.input_labels == ["delta_c", "delta_f"]


def test_benchmark_order_roundtrip():
    from hssv_casadi.base import vectors as layout

    A, B = plant_jacobians(hc.Params())
    Ab, Bb = layout.to_benchmark_order(A, B)
    assert Ab[0, 1] == -75.0          # z' = ... - V theta, theta second in benchmark order
    assert Bb[2, 1] == B[1, 0]         # w row, delta_c column
    A2, B2 = layout.from_benchmark_order(Ab, Bb)
    np.testing.assert_array_equal(A2, A)
    np.testing.assert_array_equal(B2, B)
