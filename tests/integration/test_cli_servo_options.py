"""The servo limits and bandwidth on every command that flies or certifies (docs/batch.md,
docs/saturation.md): --delta-max-deg, --rate-max-deg-s, --servo-omega on simulate, sweep, roa,
roa --limits and design --saturation; a gain file records the servos its law was designed for
and is flown with them."""

from __future__ import annotations

import json

import pytest

from hssv_casadi.cli import main


def _json(capsys):
    return json.loads(capsys.readouterr().out)


def test_simulate_flies_the_limits_given_and_records_them(capsys):
    assert main(["simulate", "--controller", "lqr-rate", "--t-final", "0.3", "--json"]) == 0
    default = _json(capsys)
    assert main(["simulate", "--controller", "lqr-rate", "--t-final", "0.3", "--json",
                 "--rate-max-deg-s", "100", "--delta-max-deg", "15",
                 "--servo-omega", "200"]) == 0
    s = _json(capsys)
    assert (s["delta_max_deg"], s["rate_max_deg_s"], s["servo_omega_rad_s"]) == \
        pytest.approx((15.0, 100.0, 200.0), rel=1e-12)
    # the default run asks for more than 100 deg/s; the limited one is held at the limit
    assert default["delta_c"]["peak_rate_deg_s"] > 100.0
    assert s["delta_c"]["peak_rate_deg_s"] <= 100.0 * (1 + 1e-9)
    assert s["delta_c"]["time_at_rate_limit_s"] > 0.0


@pytest.mark.parametrize("option, value", [("--delta-max-deg", "0"), ("--delta-max-deg", "91"),
                                           ("--rate-max-deg-s", "-1"),
                                           ("--servo-omega", "nan")])
def test_a_bad_servo_option_is_one_line_and_exit_2(option, value, capsys):
    assert main(["simulate", option, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0]


def test_a_gain_file_is_flown_with_the_limits_it_records(tmp_path, capsys):
    # (`hssv design --saturation` writes "limits": tests/integration/test_saturation.py)
    from hssv_casadi.control import controllers

    k = tmp_path / "K.json"
    k.write_text(json.dumps({"K": controllers.lqr_rate().K.tolist(), "limits": {
        "delta_max_deg": 15.0, "rate_max_deg_s": 400.0, "servo_omega_rad_s": 250.0}}))
    assert main(["simulate", "--gain-file", str(k), "--t-final", "0.2", "--json"]) == 0
    s = _json(capsys)
    assert (s["delta_max_deg"], s["rate_max_deg_s"], s["servo_omega_rad_s"]) == \
        pytest.approx((15.0, 400.0, 250.0))
    assert s["provenance"]["controller"]["gain"]["designed_for_limits"]["delta_max_deg"] == \
        pytest.approx(15.0)
    # other limits than the design's: flown as asked, and said
    assert main(["simulate", "--gain-file", str(k), "--t-final", "0.2", "--json",
                 "--delta-max-deg", "20"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["delta_max_deg"] == pytest.approx(20.0)
    assert "was designed for servo limits 15 deg" in out.err


def test_roa_limits_certifies_at_the_limits_given(capsys):
    # smaller limits cannot certify a larger region (the same law, a subset of the commands)
    regions = {}
    for deg in ("20", "10"):
        assert main(["roa", "--limits", "--controller", "lqr-rate", "--planing", "slab",
                     "--samples", "0", "--grid", "0", "--delta-max-deg", deg, "--json"]) == 0
        d = _json(capsys)
        assert d["limits"]["delta_max_deg"] == pytest.approx(float(deg))
        regions[deg] = d["designs"][0]["certificates"]["slab"]["intercepts"]["z"]
    assert regions["10"] < regions["20"]


def test_sweep_takes_the_servo_options_and_degree_keys(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\nstudy = "monte_carlo"\nt_final = 0.2\nchunk_size = 4\n'
                   '[controller]\nkind = "lqr-rate"\n'
                   '[base]\n"actuators.rate_max_deg_s" = 100.0\n'
                   '[samples]\nkind = "grid"\n[samples.parameters]\n'
                   '"vehicle.V" = {values = [70.0, 80.0]}\n')
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "a"), "--no-progress",
                 "--json"]) == 0
    capsys.readouterr()
    base = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "b"), "--no-progress", "--json",
                 "--delta-max-deg", "5"]) == 0
    capsys.readouterr()
    over = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert base["servos"]["rate_max_deg_s"] == pytest.approx(100.0, rel=1e-12)
    assert base["servos"]["delta_max_deg"] == pytest.approx(20.0, rel=1e-12)
    assert over["servos"]["delta_max_deg"] == pytest.approx(5.0, rel=1e-12)
    assert over["servos"]["rate_max_deg_s"] == pytest.approx(100.0, rel=1e-12)
    # the limit bites: a smaller angle limit changes the runs' peaks
    assert over["delta_f_peak_deg"]["max"] <= 5.0 * (1 + 1e-9) < base["delta_f_peak_deg"]["max"]


def test_an_mpc_scenario_file_is_the_mpc_of_the_options(tmp_path, capsys):
    # the MPC in a scenario file (controller = "mpc", an [mpc] table, the servo keys of
    # [actuators]) flies what `hssv simulate --controller mpc --mpc-* --rate-max-deg-s` flies
    sc = tmp_path / "mpc.toml"
    sc.write_text('name = "mpc_step"\ncontroller = "mpc"\nx0 = [0.3, 0.0, 0.0, 0.0]\n'
                  't_final = 0.1\n[actuators]\nrate_max_deg_s = 300.0\n'
                  '[mpc]\nhorizon = 15\nperiod = 0.005\n')
    assert main(["simulate", "--scenario", str(sc), "--json"]) == 0
    a = _json(capsys)
    assert main(["simulate", "--controller", "mpc", "--x0", "0.3", "0", "0", "0",
                 "--t-final", "0.1", "--rate-max-deg-s", "300", "--mpc-horizon", "15",
                 "--json"]) == 0
    b = _json(capsys)
    assert a["rate_max_deg_s"] == b["rate_max_deg_s"] == pytest.approx(300.0)
    for key in ("final_depth_m", "peak_abs_w_m_s"):
        assert a[key] == b[key]
    assert a["delta_f"] == b["delta_f"]
    sc.write_text('name = "x"\ncontroller = "pp"\n[mpc]\nhorizon = 15\n')
    assert main(["simulate", "--scenario", str(sc)]) == 2
    assert "[mpc] table only with controller" in capsys.readouterr().err
