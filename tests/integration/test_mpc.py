"""The MPC (hssv_casadi.control.mpc): the OCP's constraints, RTI vs the full NLP, the compiled
functions, the closed loop at the limits, failed solves, bad options, stale libraries."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import mpc
from hssv_casadi.base.errors import LibraryError, ParameterError
from hssv_casadi.control.mpc import mpc_compiled as compiled, mpc_ocp as O
from hssv_casadi.control.mpc.mpc_solvers import NlpSolver, RtiSolver


@pytest.fixture(scope="module")
def problem():
    return O.build_ocp(hc.Params())


#: x0 with the transom in planing contact (w above the onset, 1.64 m/s), servos at the trim:
#: the prediction's planing force is active and the soft |w| row needs its slack, so the NLP
#: is nonlinear. (Deeper in contact, w >= 1.7 m/s, the rate limit cannot stop the tail slap
#: within the 0.1 s horizon and the NLP has no well-behaved solution: IPOPT does not converge.)
X_PLANING = np.array([0.02, 1.66, 0.0, 0.0, 0.032, 0.099])
X_OFFSET = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])


def _path_rows(ocp, w):
    """All path rows of all stages, and how far each family is outside its bounds."""
    out = []
    for k in range(ocp.N):
        r = ocp.G_path @ np.concatenate([w[ocp.x_index(k)], w[ocp.u_index(k)]])
        out.append(np.maximum(ocp.lbg_path - r, r - ocp.ubg_path))
    return np.array(out)


def test_constraints_hold_on_the_plan(problem):
    """The RTI and fatrop plans satisfy the dynamics (RK4 of the symbolic graph), the hard
    rate and angle rows, the bounds, and the slack rows, to the solvers' tolerances; and the
    rate limit is active (the test would not see a violation of an inactive row)."""
    ocp = problem
    rti = RtiSolver(ocp)
    for x0 in (X_OFFSET, X_PLANING):
        w, _ = rti.iterate(x0, O.initial_guess(ocp, x0), 8)
        v = O.constraint_violation(ocp, w)
        assert v["dynamics"] < 1e-8 and v["path_rows"] < 1e-7 and v["bounds"] < 1e-7, v
        assert np.max(_path_rows(ocp, w)) < 1e-7
        assert np.allclose(w[ocp.x_index(0)], x0, rtol=0, atol=1e-9)
    # at the 5 cm offset the first command is on the rate limit (omega |c - delta| = rate_max')
    rate0 = ocp.params.actuators.omega * (O.command(ocp, w)[:2] - X_PLANING[4:6])
    w_off, _ = rti.iterate(X_OFFSET, O.initial_guess(ocp, X_OFFSET), 4)
    rate_off = ocp.params.actuators.omega * O.command(ocp, w_off)
    assert np.isclose(np.max(np.abs(rate_off)), ocp.params.actuators.rate_max * (1 - O.LIMIT_BACKOFF),
                      rtol=1e-7)
    assert np.all(np.isfinite(rate0))
    fat = NlpSolver(ocp, solver="fatrop")
    s = fat.solve(X_PLANING, O.initial_guess(ocp, X_PLANING))
    assert s.ok, s.status
    # fatrop found the multiple-shooting structure: N stages of 6 states, 3 controls and 4
    # path rows (rate, soft |w|; the angle limits are bounds), none at the end
    st = fat._solver.stats()
    assert st["N"] == ocp.N and st["nx"] == [6] * (ocp.N + 1)
    assert st["nu"] == [3] * ocp.N + [0] and st["ng"] == [4] * ocp.N + [0]
    v = O.constraint_violation(ocp, s.w)
    assert v["dynamics"] < 1e-7 and v["path_rows"] < 1e-6 and v["bounds"] < 1e-6, v


def test_rti_iterated_converges_to_the_nlp_solution(problem):
    """Iterated, the Gauss-Newton RTI reaches IPOPT's (and fatrop's) solution of the full NLP
    from a start in planing contact, where the prediction is nonlinear."""
    ocp = problem
    g = O.initial_guess(ocp, X_PLANING)
    w_rti, steps = RtiSolver(ocp).iterate(X_PLANING, g, 30)
    assert steps[0] > 1e-2          # the first step does move the plan
    assert steps[-1] < 1e-9         # converged (the NLP is nonlinear: not in one step)
    assert sum(s > 1e-9 for s in steps) >= 3
    ip = NlpSolver(ocp, solver="ipopt", tol=1e-10).solve(X_PLANING, g)
    fa = NlpSolver(ocp, solver="fatrop", tol=1e-10).solve(X_PLANING, g)
    assert ip.ok and fa.ok
    # the NLP's solution, to the interior-point tolerance (scaled by the state's size)
    assert np.max(np.abs(w_rti - ip.w)) < 1e-6
    assert np.max(np.abs(fa.w - ip.w)) < 1e-6
    # slack used: the soft constraint is active, not ignored
    slack = np.array([w_rti[ocp.u_index(k)][2] for k in range(ocp.N)])
    assert slack.max() > 1e-3


def test_the_qp_solvers_agree(problem):
    ocp = problem
    g = O.initial_guess(ocp, X_PLANING)
    ws = {qp: RtiSolver(ocp, qp=qp).solve(X_PLANING, g) for qp in ("piqp", "osqp", "hpipm")}
    for qp, s in ws.items():
        assert s.ok, (qp, s.status)
    assert np.max(np.abs(ws["osqp"].w - ws["piqp"].w)) < 1e-4
    assert np.max(np.abs(ws["hpipm"].w - ws["piqp"].w)) < 1e-5


def test_compiled_stage_functions_match_the_graph(problem):
    fns = compiled.load_mpc_functions()
    sym = O.stage_jacobian_function()
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = X_PLANING + rng.normal(0, 0.05, 6)
        v = rng.normal(0, 0.1, 2)
        a = [np.array(m) for m in fns["hssv_mpc_stage_jac"](x, v, problem.theta)]
        b = [np.array(m) for m in sym(x, v, problem.theta)]
        for ma, mb in zip(a, b):
            assert np.allclose(ma, mb, rtol=1e-12, atol=1e-12)


def test_closed_loop_respects_the_limits():
    """Pure MPC over the compiled plant with limited servos: the command never asks beyond a
    limit (0 s at each), the servo angle and rate stay inside, no solve fails."""
    res = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(), x0=(0.05, 0.0, 0.0, 0.0),
                           t_final=0.5)
    s = res.summary
    a = hc.Params().actuators
    for u in ("delta_c", "delta_f"):
        assert s[u]["time_at_angle_limit_s"] == 0.0 and s[u]["time_at_rate_limit_s"] == 0.0
        assert s[u]["peak_rate_deg_s"] <= math.degrees(a.rate_max)
        assert s[u]["peak_deg"] <= math.degrees(a.delta_max)
    # the limit is used (within 1 % of it): a loop that never gets near it proves nothing
    assert max(s[u]["peak_rate_deg_s"] for u in ("delta_c", "delta_f")) > 0.99 * 600
    m = res.extra["mpc"]
    assert m["failed_solves"] == 0 and m["solves"] == 100
    assert m["solve_time_ms"]["p50"] > 0 and m["solve_time_ms"]["max"] >= m["solve_time_ms"]["p99"]
    assert np.all(np.isfinite(res.states))
    # the held command is what the compiled loop applied
    cmd = res.signal("delta_f_cmd")
    assert np.allclose(cmd[:50], res.extra["mpc_commands"][0, 1])


def test_a_failed_qp_is_survived_and_counted():
    ctl = mpc.make_controller(hc.Params(), mpc.MpcOptions())
    calls = {"n": 0}
    orig = ctl.solver.solve_shifted

    def failing(x6, prev):
        calls["n"] += 1
        if calls["n"] in (5, 6, 7, 30):
            ctl.solver.fail_next = True     # a NaN Hessian: the QP fails
        return orig(x6, prev)

    ctl.solver.solve_shifted = failing
    res = mpc.simulate_mpc(hc.Params(), x0=(0.05, 0.0, 0.0, 0.0), t_final=0.3,
                           controller=ctl)
    m = res.extra["mpc"]
    assert m["failed_solves"] == 4
    assert [f["t_s"] for f in m["failures"]] == pytest.approx([0.025, 0.03, 0.035, 0.15])
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.signals))
    s = res.summary
    for u in ("delta_c", "delta_f"):
        assert s[u]["time_at_angle_limit_s"] == 0.0 and s[u]["time_at_rate_limit_s"] == 0.0


@pytest.mark.parametrize("kw, field", [
    ({"horizon": 0}, "mpc horizon"), ({"horizon": 2.5}, "mpc horizon"),
    ({"period": -1.0}, "mpc period"), ({"period": "fast"}, "mpc period"),
    ({"solver": "acados"}, "mpc solver"), ({"qp": "gurobi"}, "mpc qp solver"),
    ({"functions": "jit"}, "mpc functions"), ({"cascade": "yes"}, "mpc cascade"),
    ({"z_ref": math.nan}, "mpc z_ref"), ({"max_depth_error": 0.0}, "mpc max_depth_error"),
])
def test_bad_options_are_refused_by_name(kw, field):
    with pytest.raises(ParameterError) as exc:
        mpc.MpcOptions(**kw)
    assert exc.value.name == field


def test_bad_weights_and_periods_refused():
    with pytest.raises(ParameterError, match="Weights.z"):
        mpc.Weights(z=-1.0)
    with pytest.raises(ParameterError, match="mpc period"):
        mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(period=5.05e-3), t_final=0.1)


def test_cli_refuses_bad_mpc_options(capsys):
    from hssv_casadi.cli import main

    assert main(["simulate", "--controller", "mpc", "--mpc-horizon", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mpc horizon" in err[0]


def test_stale_or_missing_mpc_library_refused(tmp_path):
    from hssv_casadi.runtime.library import default_library_dir

    src = default_library_dir()
    d = tmp_path / "gen"
    d.mkdir()
    with pytest.raises(LibraryError, match="make build"):
        compiled.load_mpc_functions(d)
    for n in (compiled.MANIFEST, compiled.C_BASENAME + ".c", compiled.LIB_NAME,
              compiled.LIB_NAME + ".build.json"):   # the library and the record make wrote
        shutil.copy(src / n, d / n)
    assert "hssv_mpc_stage_jac" in compiled.load_mpc_functions(d)
    c = d / (compiled.C_BASENAME + ".c")
    c.write_text(c.read_text() + "\n/* edited */\n")
    compiled._load.cache_clear()
    with pytest.raises(LibraryError, match=r"hssv_mpc_gen\.c.*make build"):
        compiled.load_mpc_functions(d)
    shutil.copy(src / c.name, c)
    m = d / compiled.MANIFEST
    m.write_text(m.read_text().replace('"graph_sha256": "', '"graph_sha256": "0'))
    with pytest.raises(LibraryError, match="stale"):
        compiled.load_mpc_functions(d)
    compiled._load.cache_clear()


def test_offset_free_mpc_removes_the_steady_error_of_a_wrong_model():
    """Flying at 90 m/s with the 75 m/s model: without the disturbance estimate the MPC's
    trim is wrong and z stays off zero (by about a millimetre at 1.5 s); with it the error
    goes to zero (to rounding)."""
    plant = hc.Params(vehicle=hc.Vehicle(V=90.0))
    runs = {}
    for of in (False, True):
        opts = mpc.MpcOptions(model=hc.Params(), offset_free=of)
        runs[of] = mpc.simulate_mpc(plant, opts, x0=(0.05, 0.0, 0.0, 0.0), t_final=1.5)
    assert abs(runs[False].state("z")[-1]) > 5e-4
    assert abs(runs[True].state("z")[-1]) < 1e-6
    d = runs[True].extra["mpc"]["final_disturbance_estimate"]
    assert np.all(np.isfinite(d)) and np.max(np.abs(d)) > 0.1   # it did estimate something


def test_cascade_keeps_within_the_limits():
    """The cascade's command moves within a period (the inner loop runs at dt); with the
    back-off of its limits it still never asks beyond one on the 5 cm offset."""
    res = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(cascade=True), x0=(0.05, 0.0, 0.0, 0.0),
                           t_final=0.5)
    s = res.summary
    for u in ("delta_c", "delta_f"):
        assert s[u]["time_at_angle_limit_s"] == 0.0 and s[u]["time_at_rate_limit_s"] == 0.0
    assert res.params.gain[1, 5] != 0.0          # the inner loop is on (lqr-rate's K)
    assert res.extra["mpc"]["controller"] == "mpc-cascade"


def test_cli_mpc_summary_and_held_commands(tmp_path, capsys):
    import csv
    import json

    from hssv_casadi.cli import main

    assert main(["simulate", "--controller", "mpc", "--t-final", "0.2", "--out",
                 str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    t = out["mpc"]["solve_time_ms"]
    assert set(t) == {"p50", "p95", "p99", "max"} and t["p50"] <= t["p95"] <= t["max"]
    assert out["mpc"]["deadline_misses"] >= 0 and out["mpc"]["solves"] == 40
    assert out["mpc"]["cpu"] and "perf_counter" in out["mpc"]["clock"]
    rows = list(csv.reader(open(tmp_path / "mpc_commands.csv")))
    assert rows[0] == ["t", "v_delta_c", "v_delta_f", "solve_ms"] and len(rows) == 41
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["mpc"]["solves"] == 40
