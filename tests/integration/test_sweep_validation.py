"""Sweeps validate every sample before writing anything, and their sizes are held to the
memory budget (issue 20): a refused sweep leaves no folder behind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hssv_casadi import cli
from hssv_casadi.control import mpc
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.model.params import Actuators, Params
from hssv_casadi.sweeps import Grid, LatinHypercube, RandomUniform, Sweep, run_sweep

BASE = Params(actuators=Actuators(mode="ideal"))
#: Each end alone is a valid vehicle with the other at its base value (L = 1.8 m, sigma =
#: 0.03), but a 2.1 m body at sigma = 0.034 has no real cavity radius at its transom.
CORNER = {"vehicle.L": (1.8, 2.1), "vehicle.sigma": (0.03, 0.034)}


def test_the_ends_alone_are_valid():
    """The premise of the corner cases below: each range end passes the per-name check."""
    Sweep(base=BASE, samples=Grid({"vehicle.L": [1.8, 2.1]}), t_final=0.01)
    Sweep(base=BASE, samples=Grid({"vehicle.sigma": [0.03, 0.034]}), t_final=0.01)


def test_a_corner_of_two_ranges_is_refused_before_any_write(tmp_path):
    """Before, chunks 0-2 were written, chunk 3 (the corner) failed in the worker and the
    folder, holding finished chunks of a sweep that cannot finish, was locked."""
    sw = Sweep(base=BASE, samples=Grid({k: list(v) for k, v in CORNER.items()}),
               t_final=0.01, chunk_size=1)
    out = tmp_path / "out"
    with pytest.raises(ParameterError) as exc:
        run_sweep(sw, out, progress=False)
    assert exc.value.name.startswith("sample 3 (vehicle.L = 2.1, vehicle.sigma = 0.034)")
    assert "cavity" in str(exc.value)
    assert not out.exists()


@pytest.mark.parametrize("sampler", [RandomUniform, LatinHypercube])
def test_a_random_sample_in_the_corner_is_refused(tmp_path, sampler):
    sw = Sweep(base=BASE, samples=sampler(CORNER, n=40, seed=3), t_final=0.01, chunk_size=4)
    vals = sw.sample_values()
    assert np.any((vals[:, 0] > 2.05) & (vals[:, 1] > 0.0335))   # some sample lies there
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=r"^sample \d+ \(vehicle\.L"):
        run_sweep(sw, out, progress=False)
    assert not out.exists()


def test_the_cli_refuses_the_corner_in_one_line_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "corner.toml"
    cfg.write_text("""
[sweep]
study = "custom"
t_final = 0.01
chunk_size = 1
[controller]
kind = "pp"
actuators = "ideal"
[samples]
kind = "grid"
[samples.parameters]
"vehicle.L" = {values = [1.8, 2.1]}
"vehicle.sigma" = {values = [0.03, 0.034]}
""")
    out = tmp_path / "out"
    assert cli.main(["sweep", str(cfg), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hssv: error: sample 3"), err
    assert not out.exists()


def test_mpc_servo_angles_of_every_sample_checked_before_any_write(tmp_path):
    """x0.delta_c sampled up to 57 deg: the MPC's OCP has no feasible plan from there (its
    loop refuses such a start); the sweep refuses it before the first chunk."""
    sw = Sweep(base=Params(actuators=Actuators(mode="limited")),
               samples=Grid({"x0.delta_c": [0.0, 0.2, math.radians(57)]}),
               x0=(0.05, 0, 0, 0, 0, 0, 0, 0, 0), t_final=0.01, chunk_size=1,
               mpc=mpc.MpcOptions(horizon=5))
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=r"sample 2 x0\[delta_c\].*servo angle"):
        run_sweep(sw, out, progress=False)
    assert not out.exists()


def test_an_mpc_sweep_whose_base_has_no_trim_writes_nothing(tmp_path):
    """The base run (the MPC at the base Params) is computed before the first write: with
    a 0.5 deg angle limit the level trim lies beyond it, and no folder is left."""
    base = Params(actuators=Actuators(mode="limited", delta_max=math.radians(0.5)))
    sw = Sweep(base=base, samples=Grid({"x0.z": [0.0, 0.01]}), t_final=0.01,
               mpc=mpc.MpcOptions(horizon=5))
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match="trim"):
        run_sweep(sw, out, progress=False)
    assert not out.exists()


@pytest.mark.parametrize("samples", [
    Grid({"x0.z": np.linspace(-1, 1, 100_000), "x0.w": np.linspace(-1, 1, 100_000),
          "vehicle.V": np.linspace(70, 80, 100_000)}),         # 10^15 points
    RandomUniform({"vehicle.V": (70.0, 80.0)}, n=10**12),
    LatinHypercube({"vehicle.V": (70.0, 80.0)}, n=10**12),
])
def test_sample_counts_are_held_to_the_memory_budget(samples):
    """Refused when the Sweep is made, before a sample is drawn (before: the grid's 10^15
    points or the 10^12 draws were allocated by run_sweep)."""
    with pytest.raises(ParameterError, match="memory budget") as exc:
        Sweep(base=BASE, samples=samples, t_final=0.01)
    assert exc.value.name == "samples n"


def test_the_budget_is_the_environments(monkeypatch):
    from hssv_casadi.sweeps.sweep import sample_bytes
    one = sample_bytes(1, 9)
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", str(100 * one))
    Sweep(base=BASE, samples=RandomUniform({"vehicle.V": (70.0, 80.0)}, n=100), t_final=0.01)
    with pytest.raises(ParameterError, match="memory budget"):
        Sweep(base=BASE, samples=RandomUniform({"vehicle.V": (70.0, 80.0)}, n=101),
              t_final=0.01)


def test_a_valid_sweep_still_runs(tmp_path):
    sw = Sweep(base=BASE, samples=Grid({"vehicle.L": [1.8, 2.0], "vehicle.sigma": [0.03, 0.032]}),
               t_final=0.01, chunk_size=2)
    res = run_sweep(sw, tmp_path / "ok", progress=False)
    assert len(res) == 4 and not res.columns["diverged"].any()


def test_a_grid_axis_beyond_the_budget_is_refused_before_it_is_made(tmp_path, capsys):
    """`{low, high, n = 10^12}` in a sweep TOML allocated 7.3 TiB (a numpy traceback)."""
    with pytest.raises(ParameterError, match="memory budget"):
        Grid.linspace("x0.z", -1.0, 1.0, 10**12)
    cfg = tmp_path / "axis.toml"
    cfg.write_text('[sweep]\nstudy = "custom"\nt_final = 0.01\n[controller]\nkind = "pp"\n'
                   '[samples]\nkind = "grid"\n[samples.parameters]\n'
                   '"x0.z" = {low = -1.0, high = 1.0, n = 1000000000000}\n')
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # the sweep file's schema refuses the sample table first (the file, the field, the value)
    assert len(err) == 1 and "axis.toml: [samples.parameters] n = [1000000000000]" in err[0] \
        and "memory budget" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_sample_invalid_at_a_profiles_knot_is_refused(tmp_path):
    """L = 2.1 m is valid at the base sigma = 0.03 but not along the profile's rise to 0.034:
    each end passes the per-name check; the sample failed in its worker, after the first
    chunk was written, and is now refused before the first write."""
    from hssv_casadi.model.profiles import Profile
    from hssv_casadi.model.params import Ladrc
    from hssv_casadi.control.controllers import pole_placement_gain
    base = Params(K=pole_placement_gain(), actuators=Actuators(mode="ideal"),
                  ladrc=Ladrc(order=2))
    sw = Sweep(base=base, samples=Grid({"vehicle.L": [1.8, 2.1]}), t_final=0.2,
               profile=Profile(sigma="0:0.03,0.1:0.034"), chunk_size=1)
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=r"sample 1 \(vehicle\.L = 2\.1\).*profile\.sigma"):
        run_sweep(sw, out, progress=False)
    assert not out.exists()
