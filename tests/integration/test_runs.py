"""Saved runs reload with their provenance; gain files say where they were designed."""

import json
import warnings

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.base import schema
from hssv_casadi.cli import main
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control.gain_files import GainOperatingPointWarning, read_gain_file
from hssv_casadi.base.files import jsonable
from hssv_casadi.model.params import params_from_dict, params_to_dict
from hssv_casadi.runtime import saved_runs as runs


def _params():
    return controllers.ladrc().params(hc.Params(
        vehicle=hc.Vehicle(V=80.123456789, sigma=0.0291, convention="published"),
        actuators=hc.Actuators(mode="limited", rate_max=9.5),
        disturbance=hc.Disturbance(amplitude=1.0 / 3.0, start=0.1, width=0.05),
        reference=hc.Reference(step=0.01, step_time=0.2), delta_ff=(0.01, -0.02)))


def test_params_dict_round_trip_is_lossless():
    p = _params()
    q = params_from_dict(json.loads(json.dumps(params_to_dict(p))))
    assert q == p and np.array_equal(q.to_vector(), p.to_vector())
    assert params_from_dict({}) == hc.Params()


def test_params_dict_refuses_unknown_fields():
    with pytest.raises(ParameterError, match="params.vehicle.speed"):
        params_from_dict({"vehicle": {"speed": 70.0}})
    with pytest.raises(ParameterError, match="params.gain"):
        params_from_dict({"gain": [[0.0] * 4] * 2})


@pytest.mark.parametrize("t_final", [0.3, 2.0])
def test_save_load_gives_the_same_result(tmp_path, model, t_final):
    p = _params()
    try:
        res, div = model.simulate(p, x0=(0.04, 0.1, 0.0, 0.01), t_final=t_final), None
    except hc.SimulationDiverged as exc:      # a partial run reloads too
        res, div = exc.partial, exc.time_s
    prov = runs.provenance(res, model=model, t_final=t_final, controller="ladrc",
                           gain={"source": "controller"})
    summary = runs.run_summary(res, diverged_at_s=div, provenance_info=prov)
    hc.save_run(tmp_path, res, summary)
    back = hc.load_run(tmp_path)
    r = back.result
    assert r.params == p and r.dt == res.dt and r.record_every == res.record_every
    assert r.state_names == res.state_names
    for a in ("time", "states", "signals"):
        assert np.array_equal(getattr(r, a), getattr(res, a))
    assert json.loads(json.dumps(jsonable(r.summary))) == \
        json.loads(json.dumps(jsonable(res.summary)))
    assert back.summary == json.loads((tmp_path / "summary.json").read_text())
    assert back.diverged_at_s == div and np.array_equal(back.x0, res.states[0])
    assert back.provenance["disturbance"]["amplitude_m_s2"] == 1.0 / 3.0


def test_save_run_records_the_controller(tmp_path, model):
    c = controllers.lqr_rate()
    res = model.simulate(c.params(), t_final=0.1)
    hc.save_run(tmp_path, res, controller=c, model=model)
    prov = hc.load_run(tmp_path).provenance
    assert prov["controller"]["name"] == "lqr-rate"
    assert prov["controller"]["gain"]["source"] == "controller"
    assert "LQR" in prov["controller"]["description"]


def test_load_refuses_a_run_whose_files_disagree(tmp_path, model):
    res = model.simulate(hc.Params(K=controllers.lqr_rate().K), t_final=0.2)
    hc.save_run(tmp_path, res, runs.run_summary(res, provenance_info=runs.provenance(
        res, model=model)))
    s = json.loads((tmp_path / "summary.json").read_text())
    s["delta_f"]["peak_deg"] *= 1.01
    (tmp_path / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ParameterError, match="sha256.summary"):   # edited after saving
        hc.load_run(tmp_path)
    # with its hash recomputed, the metrics still disagree with the trajectory
    s["sha256"]["summary"] = schema.json_sha256({k: v for k, v in s.items() if k != "sha256"})
    (tmp_path / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ParameterError, match="delta_f"):
        hc.load_run(tmp_path)
    with pytest.raises(ParameterError, match="summary.json"):
        hc.load_run(tmp_path / "nothing")


def test_csv_has_units_and_no_duplicates(model):
    res = model.simulate(hc.Params(K=controllers.lqr_rate().K), t_final=0.5)
    header, cols = runs.csv_columns(res, runs.csv_every(res.dt, 1, res.time.size))
    assert len(header) == len(set(header)) and all("[" in h for h in header)
    assert cols[0].size == 501 and cols[0][-1] == res.time[-1]
    # the applied angle signal is the servo state: dropping it loses nothing
    assert np.array_equal(res.signal("delta_f"), res.state("delta_f"))


def _design(tmp_path, speed):
    path = tmp_path / f"K{speed:g}.json"
    assert main(["design", "--speed", str(speed), "--starts", "2", "--out", str(path)]) == 0
    return path


def test_gain_file_records_its_operating_point_and_warns_elsewhere(tmp_path, capsys):
    path = _design(tmp_path, 60.0)
    capsys.readouterr()
    gf = read_gain_file(path, hc.Vehicle(V=60.0))
    assert gf.designed_at == {"V": 60.0, "sigma": 0.03, "convention": "consistent"}
    with pytest.warns(GainOperatingPointWarning, match="V = 60 m/s .designed. vs 75 m/s"):
        read_gain_file(path, hc.Vehicle())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_gain_file(path, hc.Vehicle(V=60.0))          # the same point: no warning
    out = tmp_path / "run"
    code = main(["simulate", "--gain-file", str(path), "--actuators", "ideal",
                 "--t-final", "0.2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0 and "hssv: note: the gain of" in err and "75 m/s (used)" in err
    s = json.loads((out / "summary.json").read_text())
    assert "gain file" in s["description"] and "designed at V = 60 m/s" in s["description"]
    assert s["provenance"]["controller"]["gain"]["designed_at"]["V"] == 60.0
    assert np.allclose(np.asarray(s["K"])[:, :4], gf.K)


def test_plot_command_draws_saved_runs(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, ctrl in ((a, "lqr-rate"), (b, "ladrc")):
        assert main(["simulate", "--controller", ctrl, "--t-final", "0.3", "--out",
                     str(folder)]) == 0
    png = tmp_path / "cmp.png"
    assert main(["plot", str(a), str(b), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000 and str(png) in capsys.readouterr().out
    assert main(["plot", str(tmp_path / "missing")]) == 2


def test_plot_draws_speed_and_sigma_of_profile_runs(tmp_path, capsys):
    # a run along a speed/sigma profile adds the V(t), sigma(t) row; its line follows the
    # profile's knots (piecewise linear), a constant run's its vehicle
    from hssv_casadi.plotting.saved_runs_figure import runs_figure

    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", "--controller", "lqr-rate", "--t-final", "0.2", "--speed-profile",
                 "0:60,0.2:80", "--sigma-profile", "0:0.03,0.2:0.028", "--out", str(a)]) == 0
    assert main(["simulate", "--controller", "lqr-rate", "--t-final", "0.2", "--out",
                 str(b)]) == 0
    capsys.readouterr()
    plain = runs_figure([hc.load_run(b)])
    assert len(plain.axes) == 6
    fig = runs_figure([hc.load_run(a), hc.load_run(b)])
    assert len(fig.axes) == 8
    v_axis, sigma_axis = fig.axes[6], fig.axes[7]
    (t, v), (_, v_const) = (line.get_data() for line in v_axis.get_lines())
    np.testing.assert_allclose(v, np.interp(t, [0.0, 0.2], [60.0, 80.0]), rtol=1e-12)
    assert np.all(v_const == 75.0)
    assert sigma_axis.get_lines()[0].get_data()[1][-1] == pytest.approx(0.028, rel=1e-12)
