"""The console command and the atomic result files."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hssv_casadi.base import files
from hssv_casadi.cli import main


def test_linearize_json(capsys):
    assert main(["linearize", "--json", "--speed", "75", "--convention", "published"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["states"] == ["z", "w", "q", "theta"]
    assert out["inputs"] == ["delta_c", "delta_f"]
    assert out["A"][1][1] == pytest.approx(-15.30385, abs=1e-5)
    assert out["trim"]["delta_c_deg"] == pytest.approx(7.5322, abs=1e-4)


def test_linearize_benchmark_order(capsys):
    assert main(["linearize", "--json", "--order", "benchmark"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["states"] == ["z", "theta", "w", "q"]
    assert out["A"][0][1] == -75.0


def test_simulate_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--controller", "pp", "--actuators", "ideal", "--t-final", "0.5",
                 "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["delta_f"]["peak_rate_deg_s"] > 600
    for name in ("trajectory.npz", "trajectory.csv", "simulation.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]
    data = np.load(out / "trajectory.npz")
    assert data["states"].shape == (5001, 9)
    assert list(data["state_names"][:4]) == ["z", "w", "q", "theta"]
    lines = (out / "trajectory.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["t [s]", "z [m]", "w [m/s]"] and "planing_force [N]" in header
    assert len(header) == len(set(header))              # the applied angles appear once
    assert "delta_f [rad]" in header and "delta_f_rate [rad/s]" in header
    assert len(lines) == 1 + 501                        # every 1 ms of 0.5 s by default
    assert json.loads((out / "summary.json").read_text()) == summary
    prov = summary["provenance"]
    assert prov["x0"][:4] == [0.05, 0.0, 0.0, 0.0] and prov["params"]["disturbance"]
    assert prov["controller"]["gain"]["source"] == "controller"
    assert prov["library"]["build_id"] and prov["versions"]["hssv_casadi"]


def test_simulate_divergence_is_reported(tmp_path, capsys, model):
    import hssv_casadi as hc
    from hssv_casadi.control.controllers import pole_placement_gain

    code = main(["simulate", "--controller", "pp", "--t-final", "1.0", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 3 and "diverged at t =" in err
    s = json.loads((tmp_path / "summary.json").read_text())
    # the paper's point: robust pole placement with the limits diverges; the CLI reports
    # the same time as the Python API
    with pytest.raises(hc.SimulationDiverged) as info:
        model.simulate(hc.Params(K=pole_placement_gain()), t_final=1.0)
    assert s["diverged_at_s"] == pytest.approx(info.value.time_s, abs=1e-12)
    assert f"t = {info.value.time_s:.6g} s" in err


def test_bad_cli_value_is_a_clear_error(capsys):
    assert main(["simulate", "--speed", "-5"]) == 2
    assert "Vehicle.V = -5.0 is not allowed" in capsys.readouterr().err


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "hssv_casadi", "linearize", "--json"],
                       capture_output=True, text=True, check=True)
    assert json.loads(r.stdout)["states"][0] == "z"


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    path = tmp_path / "x.json"
    files.atomic_write_json(path, {"a": 1})

    class Boom:
        pass

    with pytest.raises(TypeError):
        files.atomic_write_json(path, {"a": Boom()})
    assert json.loads(path.read_text()) == {"a": 1}
    assert os.listdir(tmp_path) == ["x.json"]


def test_result_files_get_the_usual_mode(tmp_path):
    """Not mkstemp's 0600: what any new file gets under the process umask."""
    path = files.atomic_write_text(tmp_path / "r.md", "x")
    plain = tmp_path / "plain"
    plain.write_text("x")
    assert path.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777 == 0o666 & ~files._UMASK


def test_json_nan_is_null(tmp_path):
    files.atomic_write_json(tmp_path / "n.json", {"v": float("nan"), "a": np.array([1.0, np.inf])})
    assert json.loads((tmp_path / "n.json").read_text()) == {"v": None, "a": [1.0, None]}


def test_figures_label_degrees_and_grid_every_visible_axes(model):
    """The figures are built from results only: degrees on the angle axes (labelled), a grid
    on every axes that is shown, none on the blank ones a layout leaves."""
    import hssv_casadi as hc
    from hssv_casadi.plotting import figures as plots
    from hssv_casadi.control.controllers import pole_placement_gain

    res = model.simulate(hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal")),
                         x0=(0.05, 0, 0, 0), t_final=0.2, record_every=10)
    for fig in (plots.states_figure([("a", res), ("b", res)]), plots.actuators_figure(res),
                plots.overview_figure(res)):
        shown = [ax for ax in fig.axes if ax.axison]
        assert shown and all(ax.xaxis.get_gridlines()[0].get_visible() for ax in shown)
        labels = [ax.get_ylabel() for ax in shown]
        assert any("[deg" in lab for lab in labels) and not any("[rad" in lab for lab in labels)
    ang = plots.actuators_figure(res).axes[0]
    peak_deg = np.degrees(np.abs(res.signal("delta_c")).max())
    assert np.isclose(max(np.abs(line.get_ydata()).max() for line in ang.get_lines()
                          if line.get_linestyle() == "-"), peak_deg)
