"""Sweeps of every controller from TOML, one-dimensional sweeps and their attracted interval,
and the CSV export (issue 13)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi import cli, controllers
from hssv_casadi.errors import ParameterError
from hssv_casadi.report import sweeps as sweep_report
from hssv_casadi.studies import Grid, Sweep, run_sweep
from hssv_casadi.studies import roa_maps
from hssv_casadi.studies.configs import CONTROLLER_KINDS, load_config
from hssv_casadi.studies.export import export_csv

ROOT = Path(__file__).resolve().parent.parent

HEAD = """
[sweep]
study = "custom"
t_final = 0.2
chunk_size = 4
x0 = [0.01, 0.0, 0.0, 0.0]
[samples]
kind = "grid"
[samples.parameters]
"x0.z" = {values = [0.0, 0.01]}
"""


def _config(tmp_path, controller: str, name="c.toml") -> Path:
    path = tmp_path / name
    path.write_text(HEAD + "[controller]\n" + controller)
    return path


def _same(params: hc.Params, ctrl: controllers.Controller):
    np.testing.assert_array_equal(params.gain, ctrl.params().gain)
    assert params.ladrc == ctrl.ladrc


@pytest.mark.parametrize("kind, expect", [
    ('kind = "ladrc"', lambda: controllers.ladrc()),
    ('kind = "ladrc"\npreset = "paper"', lambda: controllers.ladrc(preset="paper")),
    ('kind = "ladrc"\nladrc.preset = "paper-model-b"\nladrc.omega_o = 12.0',
     lambda: controllers.ladrc(preset="paper-model-b", omega_o=12.0)),
    ('kind = "ladrc"\nb = 2.5\nomega_c = 4.0', lambda: controllers.ladrc(b=2.5, omega_c=4.0)),
    ('kind = "lqr-rate"', lambda: controllers.lqr_rate()),
    ('kind = "pp-slow"', lambda: controllers.pole_placement_slow()),
    ('kind = "pp"', lambda: controllers.pole_placement()),
    ('kind = "paper-k"', lambda: controllers.paper_k()),
    ('kind = "open-loop"', lambda: controllers.by_name("open-loop")),
])
def test_every_named_controller_is_the_library_design(tmp_path, kind, expect):
    _, sw, _ = load_config(_config(tmp_path, kind))
    _same(sw.base, expect())


def test_the_controller_is_designed_at_the_base_operating_point(tmp_path):
    path = _config(tmp_path, 'kind = "ladrc"\n[base]\n"vehicle.V" = 60.0\n')
    _, sw, _ = load_config(path)
    _same(sw.base, controllers.ladrc(hc.Vehicle(V=60.0)))
    assert not np.allclose(sw.base.gain, controllers.ladrc().K)


def test_gain_file_relative_to_the_toml_and_beside_a_kind(tmp_path):
    K = controllers.pole_placement_slow().K
    (tmp_path / "K.json").write_text(json.dumps({"K": K.tolist(), "note": "design --out"}))
    _, sw, _ = load_config(_config(tmp_path, 'kind = "gain"\ngain_file = "K.json"'))
    np.testing.assert_array_equal(sw.base.gain[:, :4], K)
    # a LADRC around the file's gain (the K of a kind replaced, its LADRC kept)
    _, sw, _ = load_config(_config(tmp_path, 'kind = "ladrc"\npreset = "paper"\n'
                                             'gain_file = "K.json"'))
    _same(sw.base, controllers.ladrc(preset="paper", K=K))


@pytest.mark.parametrize("controller, name", [
    ('kind = "pp"\nomega_o = 3.0', "omega_o"),
    ('kind = "ladrc"\nladrc.omega = 3.0', "omega"),
    ('kind = "ladrc"\npreset = "fast"', "controller.preset"),
    ('kind = "ladrc"\nomega_c = -1.0', "omega_c"),
    ('kind = "ladrc"\nb = "big"', "b"),
    ('kind = "ladrc"\nb = 1.0\nladrc.b = 2.0', "b"),
    ('kind = "hinf"', "kind"),
    ('kind = "gain"', "K"),
    ('kind = "gain"\ngain_file = "missing.json"', "gain_file"),
    ('kind = "gain"\ngain_file = "K.json"\nK = [[0, 0, 0, 0], [0, 0, 0, 0]]', "gain_file"),
    ('kind = "paper-k"\nK = [[0, 0, 0, 0], [0, 0, 0, 0]]', "K"),
    ('kind = "ladrc"\n[base]\n"ladrc.omega_o" = 9.0', "ladrc.omega_o"),
])
def test_bad_controller_tables_refused_by_name(tmp_path, controller, name):
    (tmp_path / "K.json").write_text("[[0, 0, 0, 0], [0, 0, 0, 0]]")
    with pytest.raises(ParameterError, match=name):
        load_config(_config(tmp_path, controller))


def test_every_kind_is_documented_in_the_module():
    from hssv_casadi.studies import configs

    for kind in CONTROLLER_KINDS:
        assert f'"{kind}"' in configs.__doc__


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.toml")), ids=lambda p: p.name)
def test_shipped_sweep_files_load(path):
    study, sw, workers = load_config(path)
    assert study in ("roa", "monte_carlo") and sw.n >= 81 and workers >= 1


def _shrunk(tmp_path, name: str, edits) -> Path:
    text = (ROOT / "sweeps" / name).read_text()
    for a, b in edits:
        assert a in text, a
        text = text.replace(a, b)
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_ladrc_monte_carlo_small(tmp_path, capsys):
    """sweeps/mc_ladrc.toml at n = 12, 0.5 s: the CLI's results are those of the library's
    LADRC design swept from Python."""
    path = _shrunk(tmp_path, "mc_ladrc.toml", [("n = 1000", "n = 12"), ("t_final = 2.0",
                                                "t_final = 0.5"), ("workers = 2", "workers = 1")])
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}: chunks/, results.npz, results.csv, monte_carlo.md" in text
    _, sw, _ = load_config(path)
    ref = run_sweep(Sweep(base=controllers.ladrc().params(hc.Params()), samples=sw.samples,
                          x0=sw.x0, t_final=0.5, chunk_size=250), tmp_path / "py")
    with np.load(out / "results.npz") as z:
        np.testing.assert_array_equal(z["raw"], ref.raw)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n"] == 12 and summary["fraction_diverged"] == 0.0


def test_shipped_ladrc_roa_map_small(tmp_path, capsys):
    path = _shrunk(tmp_path, "roa_ladrc.toml", [("n = 41}", "n = 3}"),
                                                ("t_final = 2.0", "t_final = 1.0"),
                                                ("workers = 2", "workers = 1")])
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress", "--json"]) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert summary["n"] == 9 and "attracted_interval" not in summary  # a 2-D map
    assert "% attracted" in cap.err and (out / "roa.png").stat().st_size > 0


# --- one-dimensional sweeps -----------------------------------------------------------------

ONE_D = """
[sweep]
study = "roa"
t_final = 3.0
chunk_size = 16
x0 = [0.0, 0.0, 0.0, 0.0]
[controller]
kind = "ladrc"
actuators = "limited"
[samples]
kind = "grid"
[samples.parameters]
"x0.z" = {low = -0.3, high = 0.3, n = 13}
"""


@pytest.fixture(scope="module")
def one_d(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("oned")
    path = tmp / "z.toml"
    path.write_text(ONE_D)
    out = tmp / "out"
    _, sw, _ = load_config(path)
    return path, sw, run_sweep(sw, out, progress=False), out


def test_attracted_needs_no_user_reference(one_d):
    _, sw, res, _ = one_d
    np.testing.assert_array_equal(res.x_ref, roa_maps.reference_final_state(sw))
    a = roa_maps.attracted(res)
    np.testing.assert_array_equal(a, roa_maps.attracted(res, roa_maps.reference_final_state(sw)))
    assert 0 < a.sum() < len(res)  # the grid reaches past the region on one side


def test_attracted_interval_matches_single_runs(one_d, model):
    """The interval's ends converge as single runs and the samples one step beyond do not:
    the interval is the simulated one, with the grid's resolution."""
    _, sw, res, _ = one_d
    iv = roa_maps.attracted_interval(res)
    assert iv["name"] == "x0.z" and iv["unit"] == "m"
    assert iv["grid_step"] == pytest.approx(0.05)
    a, v = roa_maps.attracted(res), res.value("x0.z")
    inside = (v >= iv["low"]) & (v <= iv["high"])
    assert a[inside].all() and iv["low"] <= iv["equilibrium"] <= iv["high"]
    for end, step, at_edge in ((iv["low"], -iv["grid_step"], iv["at_grid_low"]),
                               (iv["high"], iv["grid_step"], iv["at_grid_high"])):
        r = model.simulate(sw.base, x0=(end, 0, 0, 0), t_final=3.0)
        assert abs(r.z[-1] - res.x_ref[0]) <= roa_maps.ATTRACTED_Z_M
        if not at_edge:
            assert not a[np.isclose(v, end + step)].any()
    assert not (iv["at_grid_low"] and iv["at_grid_high"])


def test_one_d_cli_says_the_interval_and_draws_a_line(one_d, tmp_path, capsys):
    path, _, res, _ = one_d
    out = tmp_path / "cli"
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    iv = roa_maps.attracted_interval(res)
    assert f"attracted for z0 in [{iv['low']:.4g}, {iv['high']:.4g}] m (grid step 0.05 m" in text
    assert json.loads((out / "summary.json").read_text())["attracted_interval"] == iv
    fig = sweep_report.roa_figure(res)
    assert [a.get_xlabel() for a in fig.axes] == ["", "initial z [m]"]
    assert not any(a.collections and type(a.collections[0]).__name__ == "QuadMesh"
                   for a in fig.axes)


def test_a_one_value_second_axis_is_the_same_one_d_sweep(one_d, tmp_path):
    path, _, res, _ = one_d
    two = tmp_path / "zw.toml"
    two.write_text(path.read_text() + '"x0.w" = {values = [0.0]}\n')
    _, sw, _ = load_config(two)
    r2 = run_sweep(sw, tmp_path / "zw", progress=False)
    assert r2.names == ("x0.z", "x0.w")
    assert roa_maps.attracted_interval(r2) == roa_maps.attracted_interval(res)
    fig = sweep_report.roa_figure(r2)
    assert fig.axes[-1].get_xlabel() == "initial z [m]"


def test_interval_around_an_unattracted_equilibrium_says_so(one_d):
    _, _, res, _ = one_d
    far = np.array(res.x_ref)
    far[0] = -0.3  # pretend the equilibrium sits where the runs diverge
    iv = roa_maps.attracted_interval(res, far)
    assert iv["low"] is None
    assert roa_maps.interval_text(iv).startswith("not attracted at the sample nearest")


def test_sweep_of_a_parameter_has_no_interval(tmp_path):
    sw = Sweep(base=controllers.ladrc().params(), samples=Grid({"vehicle.V": [70.0, 75.0]}),
               t_final=0.3, x0=(0.0, 0, 0, 0))
    assert roa_maps.attracted_interval(run_sweep(sw, tmp_path, progress=False)) is None


# --- CSV export -------------------------------------------------------------------------------

def test_csv_one_row_per_run_with_units(one_d, tmp_path):
    _, _, res, _ = one_d
    path = export_csv(res, tmp_path / "r.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert len(body) == len(res) and len(set(header)) == len(header)
    assert header[:2] == ["run", "x0.z [m]"]
    assert all(h.endswith("]") for h in header[1:])
    col = {h: np.array([float(r[i]) for r in body]) for i, h in enumerate(header)}
    np.testing.assert_array_equal(col["x0.z [m]"], res.value("x0.z"))
    np.testing.assert_array_equal(col["delta_f_peak_rate [deg/s]"],
                                  res.columns["delta_f_peak_rate_deg_s"])
    np.testing.assert_array_equal(col["final z [m]"], res.x_final[:, 0])
    np.testing.assert_array_equal(col["diverged [0/1]"], res.columns["diverged"])
    assert body[3][0] == "3"


def test_parameter_units_come_from_params():
    from hssv_casadi.studies.export import name_unit

    assert name_unit("vehicle.V") == "m/s" and name_unit("actuators.rate_max") == "rad/s"
    assert name_unit("vehicle.sigma") == "-" and name_unit("x0.q") == "rad/s"


# --- the forkserver guard ---------------------------------------------------------------------

SCRIPT = """
import hssv_casadi as hc
from hssv_casadi.studies import RandomUniform, Sweep, run_sweep

def main():
    base = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5)}, n=8, seed=1),
               t_final=0.1, chunk_size=4)
    print("runs", len(run_sweep(sw, OUT, workers=2, progress=False)))
"""


@pytest.mark.parametrize("tail, ok", [
    ("main()\n", False),                                   # the user's script of issue 13
    ("if True:\n    main()\n", False),
    ('if __name__ == "__main__":\n    main()\n', True),
])
def test_unguarded_script_gets_one_error_naming_the_guard(tmp_path, tail, ok):
    import subprocess
    import sys

    script = tmp_path / "user_script.py"
    script.write_text(f"OUT = {str(tmp_path / 'out')!r}\n" + SCRIPT + tail)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    if ok:
        assert r.returncode == 0 and "runs 8" in r.stdout, r.stderr[-2000:]
    else:
        assert r.returncode == 1
        assert "BrokenProcessPool" not in r.stderr
        last = r.stderr.strip().splitlines()[-1]
        assert last.startswith("hssv_casadi.errors.ParameterError: workers = 2")
        assert 'if __name__ == "__main__":' in last and f"{script} (line" in last
        assert not (tmp_path / "out").exists()  # refused before any work


def test_gain_file_from_another_operating_point_warns(tmp_path, capsys):
    from hssv_casadi.gains import GainOperatingPointWarning

    assert cli.main(["design", "--speed", "60", "--out", str(tmp_path / "K.json")]) == 0
    path = _config(tmp_path, 'kind = "gain"\ngain_file = "K.json"')
    with pytest.warns(GainOperatingPointWarning, match="V = 60 m/s"):
        load_config(path)
    path.write_text(path.read_text().replace("[controller]", '[base]\n"vehicle.V" = 60.0\n'
                                                              '[controller]'))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # at the file's own operating point: no warning
        load_config(path)


def test_cli_controller_replaces_the_files_kind(tmp_path, capsys):
    path = _config(tmp_path, 'kind = "pp"\nactuators = "limited"')
    _, sw, _ = load_config(path, "ladrc")
    _same(sw.base, controllers.ladrc())
    assert sw.base.actuators.mode == "limited"
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--controller", "lqr-rate",
                     "--json", "--no-progress"]) == 0
    capsys.readouterr()
    with np.load(out / "results.npz") as z:
        ref = run_sweep(Sweep(base=controllers.lqr_rate().params(), samples=sw.samples,
                              x0=sw.x0, t_final=sw.t_final, chunk_size=sw.chunk_size),
                        tmp_path / "ref")
        np.testing.assert_array_equal(z["raw"], ref.raw)
    with pytest.raises(ParameterError, match="preset"):  # a LADRC key with another kind
        load_config(_config(tmp_path, 'kind = "ladrc"\npreset = "paper"', "l.toml"), "pp")


def test_the_guard_is_recognised_in_either_order():
    import ast

    from hssv_casadi.studies.executor import _is_main_guard

    for text, ok in (('if __name__ == "__main__": pass', True),
                     ('if "__main__" == __name__: pass', True),
                     ('if __name__ != "__main__": pass', False),
                     ('if name == "__main__": pass', False)):
        assert _is_main_guard(ast.parse(text).body[0]) is ok, text
