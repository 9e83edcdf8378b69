"""Circle criterion, Riccati ROA estimate and its check by simulation (issue 4)."""

import json
import math

import control
import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.lure import riccati_roa as roa
from hssv_casadi.studies import roa_checks
from hssv_casadi.analysis.lure.circle import (SectorError, circle_criterion, largest_interval,
                                              nyquist, sector)
from hssv_casadi.analysis.linear.linearize import plant_jacobians
from hssv_casadi.analysis.lure.lure import LureSystem, lure_system, planing_column, transfer
from hssv_casadi.model.functions import build
from hssv_casadi.model.reference_python import PythonClosedLoop
from hssv_casadi.control.controllers import pole_placement_gain

# Rounding of an evaluation of O(1e3 .. 1e5)-sized terms in double precision: the
# "exact" identities below hold to this relative level (a few hundred ulps).
EXACT = 1e-11


def _yt_gain():
    return pole_placement_gain(method="YT")


GAINS = {"yt": _yt_gain, "default": pole_placement_gain}


@pytest.fixture(scope="module", params=sorted(GAINS))
def gain(request):
    return GAINS[request.param]()


@pytest.fixture(scope="module")
def lure4():
    return lure_system(injection="transom", servos=False)


def _wide(sys):
    """y_max = 0.95 y_crit: an interval where the sector includes planing and the criterion
    holds (for any stabilising K whose criterion fails globally)."""
    cc = circle_criterion(sys, sector(sys).beta)
    return 0.95 * min(largest_interval(sys, cc.beta_max), 3.5)


def _low(sys):
    """Just past the planing contact nearer to w_eq (a small beta > 0)."""
    onset = hc.Vehicle().planing_onset_w - abs(sys.w_eq)
    return onset + 0.02


# --- Lur'e decomposition ---------------------------------------------------------------------

@pytest.mark.parametrize("servos", [False, True])
def test_transom_lure_form_is_the_closed_loop_exactly(gain, servos, rng):
    """f_cl(x) = A (x - x_eq) - B psi(w - w_eq) for every x, planing or not, checked against
    the independent plain-Python closed loop."""
    sys = lure_system(hc.Params(K=gain), injection="transom", servos=servos)
    mode = "ideal" if servos else "no_lag"
    ref = PythonClosedLoop(hc.Params(K=gain, actuators=hc.Actuators(mode=mode)))
    n = sys.n
    worst = 0.0
    for _ in range(40):
        x = sys.x_eq + rng.normal(scale=[0.5, 2.5, 2.0, 0.2, 0.1, 0.1][:n])
        full = np.zeros(9)
        full[:n] = x
        if not servos:
            full[4:6] = 0.0
        f_ref = np.asarray(ref.rhs(full, 0.0))[:n]
        y = sys.output(x)
        f_lure = sys.linear_rhs(x, -sys.psi(y)[0])
        scale = np.abs(sys.A) @ np.abs(x - sys.x_eq) + np.abs(sys.B * sys.psi(y)[0]) + 1.0
        worst = max(worst, float(np.max(np.abs(f_lure - f_ref) / scale)))
    assert worst < EXACT


def test_equilibrium_is_the_gravity_offset(gain):
    sys = lure_system(hc.Params(K=gain))
    ref = PythonClosedLoop(hc.Params(K=gain, actuators=hc.Actuators(mode="no_lag")))
    full = np.zeros(9)
    full[:4] = sys.x_eq
    assert np.max(np.abs(np.asarray(ref.rhs(full, 0.0))[:4])) < 1e-12
    assert abs(sys.x_eq[0]) > 1e-3                      # not the origin: no trim feed-forward
    assert abs(sys.w_eq) < hc.Vehicle().planing_onset_w  # and no planing there


def test_planing_column_against_jacobian_difference():
    """dx'/dFp from the coefficients equals [A(w=3) - A(w=0)][:, w] / (dFp/dw at 3): the
    Jacobian in planing minus the one without, over the planing force's slope (one-sided
    exact Jacobians, away from the kink)."""
    import casadi as ca

    params = hc.Params()
    p = params.to_vector()
    x3 = np.array([0.0, 3.0, 0.0, 0.0])
    A3, _ = plant_jacobians(params, x3)
    A0, _ = plant_jacobians(params)
    w = ca.SX.sym("w")
    dfp = float(ca.Function("d", [w], [ca.jacobian(build()["hssv_planing"](w, p)[0], w)])(3.0))
    col = planing_column(params)
    np.testing.assert_allclose((A3 - A0)[:, 1] / dfp, col, rtol=1e-12, atol=1e-15)
    ref = PythonClosedLoop(params)
    np.testing.assert_allclose(col[1:3], ref.P, rtol=1e-12)


def test_paper_injection_is_the_delta_c_column_matching_w(gain):
    sys = lure_system(hc.Params(K=gain), injection="delta_c")
    A, B = plant_jacobians(hc.Params())
    col = planing_column(hc.Params())
    # same w' as the force, sign absorbed so that psi stays in [0, beta]
    assert sys.B[1] * sys.psi_gain == pytest.approx(col[1], rel=1e-14)
    assert np.allclose(np.abs(sys.B), np.abs(B[:, 0]), rtol=1e-14)
    assert sys.psi_gain > 0 and np.all(sys.psi([2.0, 3.0]) > 0) and np.all(sys.psi([-2.0]) < 0)
    np.testing.assert_allclose(sys.A, A + B @ gain, rtol=1e-12, atol=1e-9)


# --- sector ----------------------------------------------------------------------------------

def test_sector_reproduces_model_md_about_the_origin():
    """With g = 0 the equilibrium is the origin and psi = -Fp: docs/model.md's largest |Fp|/|w| is
    643.4 N s/m at |w| = 2.92 m/s (printed to those digits)."""
    sys = lure_system(vehicle=hc.Vehicle(g=0.0))
    assert np.allclose(sys.x_eq, 0.0, atol=1e-14)
    s = sector(sys)
    assert s.attained and s.alpha >= 0.0
    assert s.beta == pytest.approx(643.4, abs=0.05)
    assert abs(s.y_worst) == pytest.approx(2.92, abs=0.005)
    # the refined sup is above every sample of an independent dense evaluation
    ref = PythonClosedLoop(hc.Params(vehicle=hc.Vehicle(g=0.0)))
    ys = np.linspace(1.0, 6.0, 200001)
    ratio = np.array([-ref.planing(y) / y for y in ys])
    assert ratio.max() <= s.beta * (1 + 1e-12)
    assert ratio.max() >= s.beta * (1 - 1e-6)          # grid step 2.5e-5 m/s, smooth max
    assert sector(sys, 3.5).beta == pytest.approx(s.beta, rel=1e-12)  # max inside 3.5
    assert sector(sys, 1.6).beta == 0.0                # below the contact: no planing


def test_sector_of_a_known_function():
    def psi(y):
        return y * 2.0 / (1.0 + (y - 1.3) ** 2)        # sup psi/y = 2 at y = 1.3
    s = sector(psi, 10.0)
    assert s.beta == pytest.approx(2.0, rel=1e-12)
    assert s.y_worst == pytest.approx(1.3, abs=1e-5)
    with pytest.raises(SectorError, match="not in a sector"):
        sector(lambda y: -y, 1.0)


# --- circle criterion ------------------------------------------------------------------------

def _ss(num, den):
    s = control.ss(control.tf(num, den))
    return np.asarray(s.A), np.asarray(s.B).ravel(), np.asarray(s.C).ravel()


@pytest.mark.parametrize("zeta", [0.1, 0.3, 1.0])
def test_circle_second_order_closed_form(zeta):
    """G = 1/(s^2 + 2 zeta s + 1): min Re G = -1/(4 zeta (1 + zeta)) at omega = sqrt(1 + 2 zeta)
    (d/du of u / (u^2 + 4 zeta^2 (u + 1)) = 0 at u = omega^2 - 1 = 2 zeta)."""
    abc = _ss([1.0], [1.0, 2 * zeta, 1.0])
    cc = circle_criterion(abc, 1.0)
    assert cc.beta_max == pytest.approx(4 * zeta * (1 + zeta), rel=1e-10)
    assert cc.omega_at_min == pytest.approx(math.sqrt(1 + 2 * zeta), rel=1e-5)


def test_circle_third_order_and_first_order():
    """1/(s+1)^3: Re G = (1 - 3 w^2)/(1 + w^2)^3, min -1/4 at w = 1, so beta_max = 4 (Khalil's
    circle-criterion example; the Routh limit for a linear gain is 8). 1/(s+2): Re G > 0."""
    cc = circle_criterion(_ss([1.0], [1.0, 3.0, 3.0, 1.0]), 3.9)
    assert cc.beta_max == pytest.approx(4.0, rel=1e-10) and cc.holds
    assert not circle_criterion(_ss([1.0], [1.0, 3.0, 3.0, 1.0]), 4.1).holds
    assert circle_criterion(_ss([1.0], [1.0, 2.0]), 1e6).beta_max == math.inf
    unstable = circle_criterion(_ss([1.0], [1.0, -1.0]), 1.0)
    assert not unstable.hurwitz and not unstable.holds


def test_frequency_response_against_python_control(lure4):
    omega = np.geomspace(1e-2, 1e4, 301)
    ours = lure4.frequency_response(omega)
    theirs = np.asarray(lure4.to_statespace().frequency_response(omega).complex).ravel()
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)
    # modal form vs batched solve (the fallback path)
    A, B, C = lure4.A, lure4.B, lure4.C
    s = 1j * omega
    direct = np.array([C @ np.linalg.solve(si * np.eye(4) - A, B) for si in s])
    np.testing.assert_allclose(transfer(A, B, C, s), direct, rtol=1e-9)


def test_hssv_circle_criterion_and_y_crit(gain):
    for inj in ("transom", "delta_c"):
        sys = lure_system(hc.Params(K=gain), injection=inj)
        glob = sector(sys)
        cc = circle_criterion(sys, glob.beta)
        assert cc.hurwitz
        assert cc.holds == (glob.beta < cc.beta_max)
        if cc.holds:
            continue
        yc = largest_interval(sys, cc.beta_max)
        assert hc.Vehicle().planing_onset_w - abs(sys.w_eq) < yc < abs(glob.y_worst)
        assert sector(sys, yc * (1 - 1e-6)).beta < cc.beta_max
        assert sector(sys, yc * (1 + 1e-4)).beta > cc.beta_max


@pytest.mark.parametrize("inj, beta_max, y_crit", [("transom", 467.15, 1.7909),
                                                   ("delta_c", 0.071151, 1.7627)])
def test_yt_gain_fails_globally(inj, beta_max, y_crit):
    """The YT gain's measured numbers (docs/roa.md): the criterion fails globally."""
    sys = lure_system(hc.Params(K=_yt_gain()), injection=inj)
    cc = circle_criterion(sys, sector(sys).beta)
    assert not cc.holds
    assert cc.beta_max == pytest.approx(beta_max, rel=1e-4)
    assert largest_interval(sys, cc.beta_max) == pytest.approx(y_crit, rel=1e-4)


# --- Riccati ---------------------------------------------------------------------------------

def test_riccati_scalar_closed_form():
    """G = 1/(s + a): (36) is P^2/2 - (beta + 2 a') P + beta^2/2 = 0 with a' = a - eps/2; the
    stabilising root is the smaller one."""
    a, beta, eps = 2.0, 3.0, 0.4
    ap = a - eps / 2
    b = beta + 2 * ap
    expected = b - math.sqrt(b * b - beta * beta)
    sol = roa.solve_riccati(np.array([[-a]]), [1.0], [1.0], beta, eps)
    assert sol.P[0, 0] == pytest.approx(expected, rel=1e-13)
    assert sol.residual < 1e-14


@pytest.mark.parametrize("servos", [False, True])
@pytest.mark.parametrize("where", ["low", "wide"])
def test_riccati_on_the_hssv(gain, servos, where):
    sys = lure_system(hc.Params(K=gain), servos=servos)
    y_max = (_low if where == "low" else _wide)(sys)
    est = roa.roa_estimate(sys, y_max)
    r = est.riccati
    assert r.residual < roa.RESIDUAL_TARGET
    # independent residual (plain numpy, the equation as printed in docs/model.md)
    P, A, B, C, b, e = est.P, sys.A, sys.B, sys.C, est.beta, est.eps
    n = sys.n
    R = P @ (e / 2 * np.eye(n) + A) + (e / 2 * np.eye(n) + A.T) @ P \
        + 0.5 * np.outer(b * C - P @ B, b * C - B @ P)
    assert np.linalg.norm(R) / np.linalg.norm(P @ A) < 1e-9
    assert np.allclose(P, P.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.all(r.closed_poles.real < 0)           # the stabilising solution
    # both Hurwitz conditions, cross-checked with python-control
    assert np.all(np.linalg.eigvals(A + e / 2 * np.eye(n)).real < 0)
    z = control.ss(A + e / 2 * np.eye(n), B.reshape(-1, 1), b * C.reshape(1, -1), 1.0)
    assert np.all(np.real(z.zeros()) < 0)
    w = np.geomspace(1e-2, 1e5, 3001)
    assert np.min(np.real(np.asarray(z.frequency_response(w).complex))) > 0
    assert r.z_min_real > 0 and r.hurwitz_shift and r.hurwitz_z
    # c3 = min of V on |y| = y_max: V at the minimiser x* = x_eq + y_max P^-1 C / (C P^-1 C)
    xs = est.x_eq + y_max * np.linalg.solve(P, C) / (C @ np.linalg.solve(P, C))
    assert sys.output(xs) == pytest.approx(y_max, rel=1e-12)
    assert est.V(xs) == pytest.approx(est.c3, rel=1e-12)


def test_riccati_fails_with_the_reason():
    abc = _ss([1.0], [1.0, 3.0, 3.0, 1.0])          # beta_max = 4
    roa.solve_riccati(*abc, beta=3.9, eps=1e-3)
    with pytest.raises(roa.NoStabilisingSolution, match="not positive real"):
        roa.solve_riccati(*abc, beta=4.1, eps=1e-3)
    with pytest.raises(roa.NoStabilisingSolution, match="not Hurwitz"):
        roa.solve_riccati(*abc, beta=1.0, eps=2.5)    # eps/2 > 1: eps/2 I + A unstable
    with pytest.raises(roa.NoStabilisingSolution, match="zeros in the closed right"):
        roa.solve_riccati(*abc, beta=9.0, eps=1e-3)   # beyond the Routh limit 8
    assert isinstance(roa.NoStabilisingSolution("x"), ValueError)


def test_paper_interval_has_no_solution(lure4):
    with pytest.raises(roa.NoStabilisingSolution, match="circle criterion fails"):
        roa.roa_estimate(lure4, 3.5, eps=0.02)


def test_paper_numbers_own_c3():
    from hssv_casadi.base.paper import PAPER_ROA as PAPER
    from hssv_casadi.studies.roa_study import paper_comparison as _paper_comparison

    cmp = _paper_comparison(hc.Vehicle())
    assert cmp["c3_from_P_on_abs_w_3_5"] == pytest.approx(7.786, abs=5e-4)   # docs/model.md §7
    assert cmp["c3_from_P_on_abs_w_3_5"] != pytest.approx(PAPER["c3"], rel=0.1)
    assert max(cmp["paper_K_poles"]["real"]) > 0      # its K destabilises this model


def test_eps_is_optimised_within_its_limit(lure4):
    y = _wide(lure4)
    est = roa.roa_estimate(lure4, y)
    assert est.eps_optimised and 0 < est.eps < est.eps_limit
    # the volume with a much smaller eps is at most EPS_VOLUME_TOL larger, a larger eps smaller
    small = roa.roa_estimate(lure4, y, eps=est.eps * 1e-3)
    big = roa.roa_estimate(lure4, y, eps=min(10 * est.eps, 0.5 * est.eps_limit))
    assert 10 ** (small.log10_volume - est.log10_volume) <= 1 / (1 - roa.EPS_VOLUME_TOL) + 1e-6
    assert big.log10_volume < est.log10_volume


# --- Lyapunov decrease and simulation --------------------------------------------------------

def test_vdot_negative_inside_the_estimate(lure4, rng):
    est = roa.roa_estimate(lure4, _wide(lure4))
    xs = est.sample(3000, rng)
    assert np.all(est.V(xs) <= est.c3 * (1 + 1e-12))
    y = lure4.output(xs)
    assert np.all(np.abs(y) <= est.y_max * (1 + 1e-12))       # inside the sector's slab
    vd = roa.lyapunov_derivative(est, lure4, xs)
    v = est.V(xs)
    # V' <= -eps V up to rounding of the terms (|2 dx^T P A dx| ~ 1e3 V)
    assert np.all(vd <= -est.eps * v + 1e-10 * np.abs(2 * v * np.abs(lure4.A).max()))
    # and for any psi in the sector [0, beta]
    psi_any = rng.random(y.size) * est.beta * y
    vd2 = roa.lyapunov_derivative(est, lure4, xs, psi_values=psi_any)
    assert np.all(vd2 <= -est.eps * v + 1e-10 * np.abs(2 * v * np.abs(lure4.A).max()))
    # it can fail: with psi outside the sector V' gets positive somewhere
    vd3 = roa.lyapunov_derivative(est, lure4, xs, psi_values=-20 * est.beta * y)
    assert np.any(vd3 > 0)


@pytest.mark.parametrize("servos, mode", [(False, "no_lag"), (True, "ideal")])
def test_every_simulated_start_inside_converges(model, gain, servos, mode, rng):
    sys = lure_system(hc.Params(K=gain), servos=servos)
    est = roa.roa_estimate(sys, _wide(sys))
    x0 = np.vstack([est.sample(6, rng), est.sample(4, rng, boundary=True)])
    ch = roa_checks.simulate_starts(sys, x0, model, mode=mode, t_final=4.0)
    assert ch.counts()["converged"] == 10, ch.final_error


def test_simulation_check_sees_outside(model):
    """Beyond the estimate some starts do not converge (they settle on a planing equilibrium):
    the check can fail. With the YT gain the true region ends at w_eq + 1.3..1.6 m/s (the
    robust gain's region reaches past w_eq + 10 m/s along w with unlagged servos)."""
    lure4 = lure_system(hc.Params(K=pole_placement_gain(method="YT")), injection="transom",
                        servos=False)
    est = roa.roa_estimate(lure4, _wide(lure4))
    offsets = np.array([2.5, 3.5, 5.0, 7.0])        # w above the equilibrium [m/s]
    x0 = np.repeat(lure4.x_eq[None, :], offsets.size, axis=0)
    x0[:, 1] += offsets
    ch = roa_checks.simulate_starts(lure4, x0, model, t_final=4.0)
    assert not any(est.contains(x) for x in x0)
    # where the true region ends depends on K (YT: w_eq + 1.3..1.6 m/s), but it ends
    assert any(o != "converged" for o in ch.outcome), list(ch.outcome)


@pytest.mark.parametrize("mode", ["no_lag", "limited"])
def test_simulation_check_is_the_single_run_simulator_run_by_run(model, gain, rng, mode):
    """The batch check (one call, a bound a start) classifies each start as one single run
    with that start's bounds does: same final state bitwise, and a divergence where the
    single run raises."""
    from hssv_casadi.base.errors import SimulationDiverged
    from hssv_casadi.runtime import DEFAULT_BOUNDS

    lure4 = lure_system(hc.Params(K=gain), injection="transom", servos=False)
    est = roa.roa_estimate(lure4, _wide(lure4))
    x_eq = lure4.x_eq
    inside = est.sample(6, rng)
    # scaled towards x_eq: 1e-3 converges, 1 leaves 0.5 s unconverged ("other") with
    # unlagged servos and diverges with the limited ones; 1e-2 is mixed
    scale = np.array([1e-3, 1e-3, 1e-2, 1e-2, 1.0, 1.0])[:, None]
    x0 = x_eq + scale * (inside - x_eq)
    t_final = 0.5
    ch = roa_checks.simulate_starts(lure4, x0, model, mode=mode, t_final=t_final)
    assert set(ch.outcome) >= ({"converged", "diverged"} if mode == "limited"
                               else {"converged", "other"}), list(ch.outcome)
    p = hc.Params(K=gain, actuators=hc.Actuators(mode=mode))
    K4 = p.gain[:, :4]
    servo = mode != "no_lag"
    eq = np.r_[x_eq, K4 @ x_eq if servo else np.zeros(2)]
    for x, outcome, e in zip(x0, ch.outcome, ch.final_error):
        full = np.zeros(len(model.cl_states))
        full[:4] = x
        if servo:
            full[4:6] = K4 @ x
        bounds = {nm: max(DEFAULT_BOUNDS[nm],
                          abs(eq[i]) + roa_checks.DIVERGE_FACTOR * abs(full[i] - eq[i]))
                  for i, nm in enumerate(model.cl_states[:6])}
        try:
            r = model.simulate(p, x0=full, t_final=t_final, record_every=5000, bounds=bounds)
        except SimulationDiverged:
            assert outcome == "diverged"
            continue
        assert outcome != "diverged"
        np.testing.assert_array_equal(e, np.abs(r.states[-1, :4] - x_eq))


# --- bad input -------------------------------------------------------------------------------

def test_bad_inputs(lure4):
    with pytest.raises(hc.ParameterError, match="injection"):
        lure_system(injection="nose")
    with pytest.raises(hc.ParameterError, match="2x4 gain"):
        lure_system(hc.Params(K=np.ones((2, 6))), servos=False)
    with pytest.raises(hc.ParameterError, match="y_max"):
        sector(lure4, -1.0)
    with pytest.raises(hc.ParameterError, match="y_max"):
        roa.roa_estimate(lure4, 0.0)
    with pytest.raises(hc.ParameterError, match="beta"):
        roa.roa_estimate(lure4, _wide(lure4), beta=1.0)   # below the sector there
    with pytest.raises(hc.ParameterError, match="eps"):
        roa.solve_riccati(lure4.A, lure4.B, lure4.C, 1.0, -0.1)
    with pytest.raises(hc.ParameterError, match="A \\(n, n\\)"):
        roa.solve_riccati(np.eye(3), [1.0, 2.0], [1.0, 0.0], 1.0, 0.1)
    with pytest.raises(hc.ParameterError, match="omega"):
        nyquist(lure4, omega=[3.0, 2.0, 1.0])
    with pytest.raises(hc.ParameterError, match="lure"):
        roa.roa_estimate("not a system", 1.0)
    with pytest.raises(roa.NoStabilisingSolution, match="\\[0, 0\\]"):
        roa.roa_estimate(lure4, 1.0)                  # no planing on |y| <= 1: beta = 0
    from hssv_casadi.studies.roa_study import study
    with pytest.raises(hc.ParameterError, match="y_max"):
        study(None, y_max=-2.0, simulate=False)


def test_unstable_gain_is_refused_with_the_reason():
    from hssv_casadi.base.paper import PAPER_ROA as PAPER

    sys = lure_system(hc.Params(K=PAPER["K"]))
    assert isinstance(sys, LureSystem) and not sys.hurwitz
    with pytest.raises(roa.NoStabilisingSolution, match="not Hurwitz"):
        roa.roa_estimate(sys, 1.7)


# --- CLI -------------------------------------------------------------------------------------

def test_cli_roa_json_and_out(tmp_path, capsys):
    from hssv_casadi.cli import main

    rc = main(["roa", "--json", "--y-max", "1.6", "--samples", "2", "--grid", "2",
               "--out", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    c = out["cases"]["4-state/transom"]
    assert c["estimate"]["residual"] < 1e-9 and c["estimate"]["y_max"] == 1.6
    assert c["circle"]["holds_global"] is False
    assert set(out["cases"]) == {"4-state/transom", "4-state/delta_c", "6-state/transom",
                                 "6-state/delta_c"}
    assert out["simulation_checks"]["4-state/transom/optimal/no_lag/inside"]["n"] == 2
    for name in ("fig06_nyquist.png", "fig07_roa_4state.png", "fig07b_roa_grid_4state.png",
                 "roa.md", "roa_summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert not list(tmp_path.glob(".*.tmp"))
    assert main(["roa", "--y-max", "-1", "--samples", "0", "--grid", "0"]) == 2


def test_slice_of_the_estimate_is_the_exact_cut(lure4):
    """RoaEstimate.slice: the 2-D cut equals V(x) <= c3 with the other states held fixed."""
    est = roa.roa_estimate(lure4, _wide(lure4))
    point = np.zeros(est.x_eq.size)
    P2, level, centre = est.slice(("z", "w"), point)
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = centre + rng.normal(size=2) * np.sqrt(abs(level) / np.diag(P2))
        x = point.copy()
        x[0], x[1] = u
        inside_cut = (u - centre) @ P2 @ (u - centre) <= level
        assert inside_cut == bool(est.contains(x))
    with pytest.raises(hc.ParameterError, match="point"):
        est.slice(("z", "w"), [0.0, 0.0])
