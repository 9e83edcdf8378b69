"""Scenario files (TOML), controller presets and the simulate CLI."""

import json

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi import cli
from hssv_casadi.control import controllers
from hssv_casadi.scenarios.scenario_files import load_scenario, parse_scenario, scenario_dir


def test_all_scenario_files_load():
    files = sorted(scenario_dir().glob("*.toml"))
    assert len(files) >= 8
    for f in files:
        sc = load_scenario(f)
        assert sc.name == f.stem


def test_unknown_top_level_key_refused(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\ncontroler = "pp"\n')
    with pytest.raises(hc.ParameterError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert "controler" in msg and "controller" in msg


@pytest.mark.parametrize("table,key", [("ladrc", "omega_0"), ("actuators", "rate_max"),
                                       ("disturbance", "amp"), ("reference", "step_t"),
                                       ("vehicle", "speed")])
def test_unknown_table_key_refused(table, key):
    data = {"name": "x", "controller": "ladrc", table: {key: 1.0}}
    with pytest.raises(hc.ParameterError) as exc:
        parse_scenario(data)
    assert f"{table}.{key}" in str(exc.value)


def test_bad_values_refused(tmp_path):
    with pytest.raises(hc.ParameterError, match="omega_c"):
        parse_scenario({"name": "x", "controller": "ladrc", "ladrc": {"omega_c": -1.0}})
    with pytest.raises(hc.ParameterError, match="preset"):
        parse_scenario({"name": "x", "controller": "ladrc", "ladrc": {"preset": "nope"}})
    with pytest.raises(hc.ParameterError, match="ladrc"):
        parse_scenario({"name": "x", "controller": "pp", "ladrc": {"b": 3.0}})
    with pytest.raises(hc.ParameterError, match="x0"):
        parse_scenario({"name": "x", "x0": [0.05]})
    f = tmp_path / "broken.toml"
    f.write_text("name = ")
    with pytest.raises(hc.ParameterError, match="valid TOML"):
        load_scenario(f)


def test_scenario_file_values_reach_params():
    sc = load_scenario(scenario_dir() / "fig16-18_ladrc_disturbance.toml")
    d = sc.params.disturbance
    assert (d.amplitude, d.start, d.width) == (10.0, 1.0, 0.1)
    assert sc.params.ladrc.enabled and sc.params.ladrc.output_row[0] == 1.0
    sc = load_scenario(scenario_dir() / "fig13-15_ladrc_paper.toml")
    assert sc.params.ladrc.b == 10.0
    np.testing.assert_allclose(sc.params.ladrc.output_row[:4], 3 * sc.params.gain[0, :4])


def test_paper_k_preset():
    c = controllers.paper_k()
    assert c.K.tolist() == [[100.1615, -1.2001, -3.2425, -50.02],
                            [-3.4707, 0.4148, 1.0375, 62.8821]]


def test_cli_simulate_ladrc_options(tmp_path, capsys):
    rc = cli.main(["simulate", "--controller", "ladrc", "--omega-c", "5", "--omega-o", "20",
                   "--actuators", "ideal", "--t-final", "0.5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["ladrc"]["omega_c"] == 5.0 and out["ladrc"]["omega_o"] == 20.0
    rc = cli.main(["simulate", "--scenario", str(scenario_dir() / "fig10_leso.toml"),
                   "--out", str(tmp_path)])
    assert rc == 0 and (tmp_path / "summary.json").exists()
    capsys.readouterr()
    assert cli.main(["simulate", "--controller", "pp", "--b", "3"]) == 2
    assert "--controller" in capsys.readouterr().err


def test_unknown_controller_refused():
    with pytest.raises(hc.ParameterError, match="controller"):
        controllers.by_name("pid")
    with pytest.raises(hc.ParameterError, match="preset"):
        controllers.ladrc(preset="fast")


def test_reproduce_sweeps_discard_an_earlier_runs_chunks(tmp_path):
    """A second `make reproduce` after a rebuild must not stop on the first run's sweep folders
    (run_sweep refuses to mix builds): the shipped studies start their chunk folders afresh,
    and keep every other file."""
    import json

    from hssv_casadi.reproduction.shipped_sweeps import discard_stale_sweeps

    stale = tmp_path / "sweeps" / "roa_c0"
    stale.mkdir(parents=True)
    (stale / "sweep.json").write_text(json.dumps({"batch_build_id": "an older build"}))
    keep = tmp_path / "sweeps" / "roa_c0.png"
    keep.write_bytes(b"png")
    discard_stale_sweeps(tmp_path / "sweeps")
    assert sorted(p.name for p in (tmp_path / "sweeps").iterdir()) == ["roa_c0.png"]


def test_reproduce_sweeps_run_on_the_given_model(tmp_path, monkeypatch, model):
    """reproduce(out, model=m): the sweep section runs on m's library, from fresh folders."""
    from hssv_casadi.reproduction import compute as reproduction
    from hssv_casadi.reproduction.shipped_sweeps import ShippedStudies

    seen = {}

    def fake_run(folder, controllers, **kw):
        seen.update(kw)
        return ShippedStudies((), 0, 0)

    monkeypatch.setattr(reproduction, "run_shipped_studies", fake_run)
    reproduction.sweeps_study(model, tmp_path)
    assert seen["library_dir"] == model.directory and seen["fresh"] is True
