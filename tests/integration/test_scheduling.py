"""Scheduling along a profile, and the profile interfaces (CLI, scenario and sweep TOML)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi import cli
from hssv_casadi.model.profiles import Profile
from hssv_casadi.scenarios.scenario_files import load_scenario, parse_scenario, scenario_dir
from hssv_casadi.control.scheduling import design_at, design_grid, schedule_table, trim_x0

DECEL = Profile(speed="0:100,5:50", depth="0:0,5:-1")


def test_grid_table_interpolates_the_node_designs():
    base = hc.Params()
    table = schedule_table("lqr-rate", DECEL, base, schedule="grid")
    grid = design_grid("lqr-rate", base.vehicle, DECEL)
    # knots: the profile's two plus the three interior crossings of the 12.5 m/s grid
    assert table.times == (0.0, 1.25, 2.5, 3.75, 5.0)
    for t, p in zip(table.times, table.params):
        V = 100.0 - 10.0 * t
        d = design_at("lqr-rate", hc.Vehicle(V=V))
        assert p.vehicle.V == pytest.approx(V, abs=1e-12)
        np.testing.assert_allclose(p.gain, d.K, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(p.delta_ff, d.trim, rtol=1e-12)
        np.testing.assert_allclose(p.x_ref[4:], d.trim, rtol=1e-12)
    K, _, _ = grid.at(81.25, base.vehicle.sigma)  # half-way between nodes 75 and 87.5
    np.testing.assert_allclose(K, 0.5 * (design_at("lqr-rate", hc.Vehicle(V=75.0)).K
                                         + design_at("lqr-rate", hc.Vehicle(V=87.5)).K))


def test_none_schedule_flies_the_first_point_design():
    table = schedule_table("pp", DECEL, hc.Params(), schedule="none")
    d = design_at("pp", hc.Vehicle(V=100.0))
    for p in table.params:
        np.testing.assert_array_equal(p.gain, d.K)
        assert p.delta_ff == d.trim
    assert [p.vehicle.V for p in table.params] == [100.0, 50.0]


def test_scheduled_trim_removes_the_final_offset(model):
    """Decelerating with the 100 m/s design and trim flown unchanged leaves a depth offset
    (the trim of 50 m/s differs and the state feedback has no integral action); scheduled,
    the trim at the end is the 50 m/s one and the offset vanishes."""
    out = {}
    for sch in ("grid", "none"):
        table = schedule_table("pp", DECEL, hc.Params(), schedule=sch)
        r = model.simulate(table.params[0], x0=trim_x0(table), t_final=6.0, record_every=100,
                           profile=table)
        out[sch] = r.z[-1] - (-1.0)
    assert abs(out["grid"]) < 5e-3
    assert abs(out["none"]) > 10 * abs(out["grid"])


def test_ladrc_refuses_a_depth_profile():
    with pytest.raises(hc.ParameterError, match="profile.depth"):
        schedule_table("ladrc", DECEL, hc.Params())


def test_cli_profile_summary(tmp_path, capsys):
    rc = cli.main(["simulate", "--controller", "lqr-rate", "--speed-profile", "0:50,1:60",
                   "--sigma-profile", "0:0.03,1:0.031", "--schedule", "grid", "--t-final", "1",
                   "--record-every", "50", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["profile"]["schedule"] == "grid"
    assert s["profile"]["speed"] == [[0.0, 50.0], [1.0, 60.0]]
    assert s["profile"]["sigma"] == [[0.0, 0.03], [1.0, 0.031]]
    assert s["profile"]["n_knots"] >= 2


@pytest.mark.parametrize("argv, word", [
    (["--speed-profile", "0:50,1:0"], "profile.speed[1]"),
    (["--speed-profile", "1:50,0.5:60"], "profile.speed[1].t"),
    (["--sigma-profile", "0:0.03,1:0.3"], "profile.sigma at t"),
    (["--speed-profile", "0:50", "--controller", "paper-k"], "controller"),
    (["--schedule", "grid"], "--schedule"),
])
def test_cli_bad_profiles_exit_2_with_one_line(capsys, argv, word):
    rc = cli.main(["simulate", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and word in err and "Traceback" not in err and err.count("\n") == 1


def test_profile_scenario_files():
    for name in ("accelerate_50_100", "decelerate_100_50"):
        sc = load_scenario(scenario_dir() / f"{name}.toml")
        assert sc.profile is not None and sc.profile.schedule == "grid"
        assert sc.profile.params[0].vehicle.V in (50.0, 100.0)
    with pytest.raises(hc.ParameterError, match="profile.speeds"):
        parse_scenario({"name": "x", "controller": "pp", "profile": {"speeds": "0:50"}})
    with pytest.raises(hc.ParameterError, match="schedule"):
        parse_scenario({"name": "x", "controller": "pp",
                        "profile": {"speed": "0:50", "schedule": "lpv"}})


def test_sweep_with_a_profile(tmp_path):
    from hssv_casadi.sweeps.sweep_files import load_config
    from hssv_casadi.sweeps.sweep import run_sweep

    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\nstudy = "custom"\nt_final = 0.2\nchunk_size = 4\n'
                   '[profile]\nspeed = "0:70,0.2:80"\n'
                   '[samples]\nkind = "grid"\n[samples.parameters]\n'
                   '"vehicle.m" = {low = 1.9, high = 2.1, n = 3}\n')
    study, sweep, _ = load_config(cfg)
    assert sweep.profile.speed == ((0.0, 70.0), (0.2, 80.0))
    res = run_sweep(sweep, tmp_path / "out", progress=False)
    assert len(res) == 3 and not res.columns["diverged"].any()
    bad = tmp_path / "b.toml"
    bad.write_text(cfg.read_text().replace('"vehicle.m" = {low = 1.9, high = 2.1, n = 3}',
                                           '"vehicle.V" = {low = 70, high = 80, n = 3}'))
    with pytest.raises(hc.ParameterError, match="vehicle.V"):
        load_config(bad)


def test_cli_memory_and_located_flags(tmp_path, capsys):
    rc = cli.main(["simulate", "--controller", "pp", "--actuators", "ideal", "--cavity-memory",
                   "--speed-profile", "0:70,0.2:80", "--t-final", "0.2", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["cavity_memory"] is True and s["profile"]["speed"] == [[0.0, 70.0], [0.2, 80.0]]
    capsys.readouterr()
    rc = cli.main(["simulate", "--locate-switches", "--speed-profile", "0:70,0.2:80",
                   "--t-final", "0.2"])
    err = capsys.readouterr().err
    assert rc == 2 and "locate_switches" in err


def test_sat_lmi_is_scheduled_on_its_node_syntheses(model):
    """The saturation-aware law on the grid: at every knot (here all grid nodes) the table
    holds that node's own LMI synthesis (K about that node's trim, delta_ff = the trim) and
    the trim; decelerating, the design of 100 m/s flown unchanged is left metres off (its
    depth gain is small, the 50 m/s trim far from the 100 m/s one), the scheduled one not."""
    from hssv_casadi.analysis.saturation.saturation_synthesis import synthesize
    from hssv_casadi.analysis.linear.trim import trim

    base = hc.Params(actuators=hc.Actuators(mode="limited"))
    table = schedule_table("sat-lmi", DECEL, base, schedule="grid")
    assert table.times == (0.0, 1.25, 2.5, 3.75, 5.0)
    for t, p in zip(table.times, table.params):
        veh = hc.Vehicle(V=100.0 - 10.0 * t)
        r = synthesize(hc.Params(vehicle=veh), alpha=2.0, objective="box")
        np.testing.assert_allclose(p.gain, r.K, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(p.delta_ff, r.delta_ff, rtol=1e-12)
        np.testing.assert_allclose(p.x_ref[4:], trim(hc.Params(vehicle=veh)).u, rtol=1e-12)
        assert not p.ladrc.enabled
    out = {}
    for sch in ("grid", "none"):
        tb = schedule_table("sat-lmi", DECEL, base, schedule=sch)
        r = model.simulate(tb.params[0], x0=trim_x0(tb), t_final=6.0, record_every=100,
                           profile=tb)
        out[sch] = r.z[-1] - (-1.0)
    assert abs(out["grid"]) < 0.02
    assert out["none"] > 1.0


def test_sat_lmi_scheduled_loop_passes_the_rate_bounded_lmi():
    """The scheduled sat-lmi (a state feedback: the closed loop's exact Jacobian with the
    interpolated K) has a parameter-dependent Lyapunov function for |dV/dt| <= 10 m/s^2 with
    decay 1.5 1/s over 50..100 m/s but not for 1000 m/s^2; no single P for all speeds exists
    for it even without decay (a rate-free quadratic test would not certify it)."""
    from hssv_casadi.analysis.lpv.lpv_stability import loop_jacobians, max_certified_decay, rate_bounded_lyapunov
    from hssv_casadi.control.scheduling import design_params_at

    veh = hc.Vehicle()
    speeds = np.linspace(50.0, 100.0, 5)
    grid = design_grid("sat-lmi", veh, Profile(speed="0:50,5:100"))
    As = loop_jacobians(design_params_at("sat-lmi", veh, grid=grid), speeds)
    assert max(np.linalg.eigvals(A).real.max() for A in As) < -2.0
    assert rate_bounded_lyapunov(As, speeds, 10.0, decay=1.5)["feasible"]
    assert not rate_bounded_lyapunov(As, speeds, 1.0e3, decay=1.5)["feasible"]
    assert max_certified_decay(As, speeds, 0.0, iters=1, parameter_dependent=False) == 0.0


def test_sweep_with_a_scheduled_profile(tmp_path):
    """``[profile] schedule = "grid"`` flies the scheduled design (the same knot table as
    ``schedule_table``), each sample's change applied at every knot; "none" flies the
    first point's design; the trim moves with V, so decelerating the first point's design
    ends off the depth target where the scheduled one does not."""
    from hssv_casadi.sweeps.sweep_files import load_config
    from hssv_casadi.sweeps.sweep import run_sweep

    text = ('[sweep]\nstudy = "custom"\nt_final = 3.0\nchunk_size = 4\nsettling = false\n'
            'x0 = [0.0, 0.0, 0.0, 0.0]\n'
            '[controller]\nkind = "lqr-rate"\n'
            '[profile]\nspeed = "0:100,2:60"\nschedule = "SCH"\n'
            '[samples]\nkind = "grid"\n[samples.parameters]\n'
            '"vehicle.m" = {values = [1.95, 2.05]}\n')
    res = {}
    for sch in ("grid", "none"):
        cfg = tmp_path / f"{sch}.toml"
        cfg.write_text(text.replace("SCH", sch))
        _, sweep, _ = load_config(cfg)
        assert sweep.schedule == sch and sweep.design == "lqr-rate"
        want = schedule_table("lqr-rate", sweep.profile, sweep.base, schedule=sch)
        (tab,) = sweep.knot_tables(("vehicle.m",), np.array([[1.95]]))
        assert tab.times == want.times
        for p, q in zip(tab.params, want.params):
            assert p.vehicle.m == 1.95 and p.vehicle.V == q.vehicle.V
            np.testing.assert_array_equal(p.gain, q.gain)
            assert p.delta_ff == q.delta_ff
        r = run_sweep(sweep, tmp_path / sch, progress=False)
        assert len(r) == 2 and not r.columns["diverged"].any()
        res[sch] = np.abs(r.x_final[:, 0]).max()
    assert res["grid"] < 5e-3 < res["none"]


@pytest.mark.parametrize("profile, controller, word", [
    ('speed = "0:70,1:80"\nschedule = "lpv"', 'kind = "pp"', "profile.schedule"),
    ('speed = "0:70,1:80"\nschedule = "grid"', 'kind = "paper-k"', "[controller] kind"),
    ('speed = "0:70,1:80"\nschedule = "grid"', 'kind = "ladrc"\nb = 3.0', "[controller] b"),
    ('speed = "0:70,1:80"\nschedule = 1', 'kind = "pp"', "profile.schedule"),
])
def test_sweep_schedule_refusals(tmp_path, profile, controller, word):
    from hssv_casadi.sweeps.sweep_files import load_config

    cfg = tmp_path / "s.toml"
    cfg.write_text(f'[sweep]\nt_final = 0.2\n[controller]\n{controller}\n[profile]\n{profile}\n'
                   '[samples]\nkind = "grid"\n[samples.parameters]\n'
                   '"vehicle.m" = {values = [2.0]}\n')
    with pytest.raises(hc.ParameterError) as exc:
        load_config(cfg)
    assert word in str(exc.value)
