"""Sweeps: samples, chunk files, resume, worker independence, configs refused by name."""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi import cli
from hssv_casadi.report import sweeps as sweep_report
from hssv_casadi.studies import monte_carlo, roa_maps
from hssv_casadi.studies.configs import load_config
from hssv_casadi.errors import ParameterError
from hssv_casadi.studies import (Grid, LatinHypercube, RandomUniform, SerialExecutor, Sweep,
                               chunk_path, collect, run_sweep)


@pytest.fixture(scope="module")
def small_sweep():
    from hssv_casadi.controllers import pole_placement_gain

    base = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="limited"))
    return Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5),
                                                   "x0.z": (-0.08, 0.08)}, n=45, seed=7),
                 t_final=0.4, chunk_size=8)


def _digests(out, n_chunks):
    return [hashlib.sha256(chunk_path(out, c).read_bytes()).hexdigest() for c in range(n_chunks)]


def test_worker_count_does_not_change_files(small_sweep, tmp_path):
    r1 = run_sweep(small_sweep, tmp_path / "serial")
    r2 = run_sweep(small_sweep, tmp_path / "pool", workers=2)
    assert _digests(tmp_path / "serial", 6) == _digests(tmp_path / "pool", 6)
    np.testing.assert_array_equal(r1.raw, r2.raw)
    assert len(r1) == 45 and r1.values.shape == (45, 2)
    # the sweep exercises both outcomes
    assert 0 < r1.columns["diverged"].sum() < 45


class _CrashAfter(cf.Executor):
    """Runs tasks in-process; after `k` of them, the next one 'crashes' the run."""

    def __init__(self, k):
        self.k, self.ran = k, []

    def submit(self, fn, task):
        f = cf.Future()
        if len(self.ran) >= self.k:
            f.set_exception(KeyboardInterrupt("simulated crash"))
        else:
            self.ran.append(task.index)
            f.set_result(fn(task))
        return f


def test_resume_after_crash_gives_the_same_files(small_sweep, tmp_path):
    ref = tmp_path / "ref"
    run_sweep(small_sweep, ref)
    out = tmp_path / "crashed"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(small_sweep, out, executor=_CrashAfter(3))
    done = sorted(c for c in range(6) if chunk_path(out, c).is_file())
    assert 1 <= len(done) <= 3
    # a half-written temporary file, as a kill during a write leaves it
    (out / "chunks" / ".chunk_00005.npz.abc.tmp").write_bytes(b"partial")
    before = {c: chunk_path(out, c).stat().st_mtime_ns for c in done}
    again = _CrashAfter(100)
    res = run_sweep(small_sweep, out, executor=again)
    assert sorted(again.ran) == [c for c in range(6) if c not in done]  # nothing redone
    assert {c: chunk_path(out, c).stat().st_mtime_ns for c in done} == before
    assert _digests(out, 6) == _digests(ref, 6)
    np.testing.assert_array_equal(res.raw, collect(ref).raw)


class _Failing(cf.Executor):
    """Runs tasks in-process; the first `fails[c]` attempts of chunk c fail with `exc`."""

    def __init__(self, fails, exc):
        self.fails, self.exc, self.ran = dict(fails), exc, []

    def submit(self, fn, task):
        f = cf.Future()
        self.ran.append(task.index)
        if self.fails.get(task.index, 0) > 0:
            self.fails[task.index] -= 1
            f.set_exception(self.exc)
        else:
            f.set_result(fn(task))
        return f


def test_lost_chunk_results_are_resubmitted_and_the_files_do_not_change(small_sweep, tmp_path):
    """As Dask's executor does when the worker holding a finished result dies."""
    ref = tmp_path / "ref"
    run_sweep(small_sweep, ref)
    ex = _Failing({2: 2, 4: 1}, ValueError("too many values to unpack (expected 3)"))
    res = run_sweep(small_sweep, tmp_path / "flaky", executor=ex)
    assert sorted(ex.ran) == [0, 1, 2, 2, 2, 3, 4, 4, 5]
    assert _digests(tmp_path / "flaky", 6) == _digests(ref, 6)
    np.testing.assert_array_equal(res.raw, collect(ref).raw)


def test_retries_are_bounded_and_the_last_error_is_raised(small_sweep, tmp_path):
    ex = _Failing({3: 10}, OSError("worker lost"))
    with pytest.raises(OSError, match="worker lost"):
        run_sweep(small_sweep, tmp_path / "out", executor=ex, retries=1)
    assert ex.ran.count(3) == 2
    # the other chunks were kept: a rerun does only chunk 3
    again = _Failing({}, None)
    run_sweep(small_sweep, tmp_path / "out", executor=again)
    assert again.ran == [3]


class _Broken(_Failing):
    """A pool that breaks: chunk 2's future fails, and every submit after the first round
    raises (as a ProcessPoolExecutor whose worker died); or, with ``at``, from that chunk on."""

    def __init__(self, at=None):
        super().__init__({2: 1}, cf.BrokenExecutor("a worker died"))
        self.at = at

    def submit(self, fn, task):
        if len(self.ran) >= (6 if self.at is None else self.at):
            raise cf.BrokenExecutor("the pool is broken")
        return super().submit(fn, task)


@pytest.mark.parametrize("at, kept", [(None, [0, 1, 3, 4, 5]), (4, [0, 1, 3])])
def test_broken_pool_raises_and_keeps_the_finished_chunks(small_sweep, tmp_path, at, kept):
    """The retry of chunk 2 is refused by the broken pool (or the pool breaks while the
    chunks are being submitted): the error is raised, every chunk that finished is on disk,
    and a rerun does only the rest."""
    ex = _Broken(at)
    with pytest.raises(cf.BrokenExecutor):
        run_sweep(small_sweep, tmp_path / "out", executor=ex)
    assert [c for c in range(6) if chunk_path(tmp_path / "out", c).is_file()] == kept
    again = _Failing({}, None)
    run_sweep(small_sweep, tmp_path / "out", executor=again)
    assert sorted(again.ran) == [c for c in range(6) if c not in kept]


def test_own_errors_are_not_retried(small_sweep, tmp_path):
    ex = _Failing({1: 1}, ParameterError("vehicle.V", -1.0, "a value > 0"))
    with pytest.raises(ParameterError):
        run_sweep(small_sweep, tmp_path / "out", executor=ex)
    assert ex.ran.count(1) == 1


@pytest.mark.parametrize("retries", [-1, 1.5, True])
def test_bad_retries_refused_by_name(small_sweep, tmp_path, retries):
    with pytest.raises(ParameterError, match="retries"):
        run_sweep(small_sweep, tmp_path / "out", retries=retries)
    assert not (tmp_path / "out").exists()


def test_other_sweep_in_same_folder_refused(small_sweep, tmp_path):
    import dataclasses

    run_sweep(small_sweep, tmp_path, max_chunks=1)
    other = dataclasses.replace(small_sweep, t_final=0.2)
    with pytest.raises(ParameterError, match="out"):
        run_sweep(other, tmp_path)


def test_samples_deterministic_and_seeded():
    r = RandomUniform({"vehicle.V": (70, 80)}, n=10, seed=1)
    a, b = r.values(4), r.values(4)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (10, 1) and np.all((a >= 70) & (a <= 80))
    assert not np.array_equal(a, RandomUniform({"vehicle.V": (70, 80)}, n=10, seed=2).values(4))
    lhs = LatinHypercube({"vehicle.V": (70, 80), "x0.w": (-1, 1)}, n=20, seed=3).values()
    # one sample per stratum of each axis
    for j, (lo, hi) in enumerate([(70, 80), (-1, 1)]):
        strata = np.floor((lhs[:, j] - lo) / (hi - lo) * 20).astype(int)
        assert sorted(strata) == list(range(20))
    g = Grid({"x0.z": [0.0, 0.1], "x0.w": [1.0, 2.0, 3.0]})
    assert g.n == 6 and g.values()[:, 0].tolist() == [0, 0, 0, 0.1, 0.1, 0.1]


@pytest.mark.parametrize("make, name", [
    (lambda: RandomUniform({"vehicle.speed": (70, 80)}, n=5), "vehicle.speed"),
    (lambda: Grid({"x0.depth": [0.0]}), "x0.depth"),
    (lambda: RandomUniform({"vehicle.V": (80, 80)}, n=5), "range 'vehicle.V'"),
    (lambda: RandomUniform({"vehicle.V": (80, 70)}, n=5), "range 'vehicle.V'"),
    (lambda: RandomUniform({"vehicle.V": (70, 80)}, n=-3), "samples n"),
    (lambda: Grid.linspace("x0.z", 0.0, 1.0, 0), "grid 'x0.z' n"),
])
def test_bad_samples_refused_by_name(make, name):
    with pytest.raises(ParameterError, match=name.replace(".", r"\.")):
        make()


def test_range_the_model_refuses_is_refused_before_work(small_sweep):
    samples = RandomUniform({"vehicle.sigma": (0.01, 0.9)}, n=5)  # sigma >= 0.64 is invalid
    with pytest.raises(ParameterError, match="samples 'vehicle.sigma'"):
        Sweep(base=small_sweep.base, samples=samples)


CONFIG = """
[sweep]
study = "custom"
t_final = 0.2
chunk_size = 5
x0 = [0.01, 0.0, 0.0, 0.0]
[controller]
kind = "pole_placement"
actuators = "ideal"
[samples]
kind = "grid"
[samples.parameters]
"x0.z" = {low = -0.02, high = 0.02, n = 4}
"x0.w" = {values = [0.0, 0.1, 0.2]}
"""


@pytest.mark.parametrize("edit, name", [
    (('"x0.w" = {values', '"x0.wobble" = {values'), "x0.wobble"),
    (("t_final = 0.2", "t_final = 0.2\ntfinal = 3"), "tfinal"),
    (("[controller]", "[controler]"), "controler"),
    (("n = 4", "n = -4"), 'samples.parameters."x0.z".n'),
    (("low = -0.02, high = 0.02", "low = 0.02, high = 0.02"), "grid 'x0.z'"),
    (('kind = "grid"', 'kind = "random"\nn = -5'), "samples.n"),
    (('kind = "grid"', 'kind = "lhs"\nn = 5'), "key 'n'"),
    (('kind = "grid"', 'kind = "sobol"'), "kind"),
    (("n = 4}", "n = 4, step = 1}"), "step"),
])
def test_bad_configs_refused_by_name(tmp_path, edit, name):
    path = tmp_path / "bad.toml"
    text = CONFIG.replace(*edit)
    if edit[1].startswith('kind = "random"'):  # ranges in the random form
        text = text.replace("low = -0.02, high = 0.02, n = 4", "low = -0.02, high = 0.02")
        text = text.replace("values = [0.0, 0.1, 0.2]", "low = 0.0, high = 0.2")
    path.write_text(text)
    with pytest.raises(ParameterError, match=name.replace(".", r"\.")):
        load_config(path)


def test_cli_sweep_end_to_end_and_resume(tmp_path, capsys):
    path = tmp_path / "ok.toml"
    path.write_text(CONFIG)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert (out / "results.npz").is_file() and (out / "summary.json").is_file()
    first = _digests(out, 3)
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert _digests(out, 3) == first
    with np.load(out / "results.npz") as z:
        assert z["values"].shape == (12, 2)
    assert cli.main(["sweep", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2


def test_roa_and_monte_carlo_studies(small_sweep, tmp_path):
    base = small_sweep.base
    sw = roa_maps.roa_sweep(base, {"x0.z": np.linspace(-0.04, 0.04, 5),
                                        "x0.w": np.linspace(-0.3, 0.3, 4)},
                                 t_final=0.3, chunk_size=8)
    res = run_sweep(sw, tmp_path / "roa", executor=SerialExecutor())
    x_ref = roa_maps.reference_final_state(sw)
    s = roa_maps.roa_summary(res, x_ref)
    assert s["n"] == 20 and 0.0 <= s["fraction_attracted"] <= 1.0
    fig = sweep_report.roa_figure(res, x_ref, ellipse=(np.diag([1 / 0.03**2, 1 / 0.2**2]), 1.0))
    assert fig.axes[0].get_xlabel() == "initial z [m]"
    mc = monte_carlo.monte_carlo_sweep(
        hc.Params(K=base.K, actuators=hc.Actuators(mode="ideal")), n=16, seed=1,
        t_final=0.3, chunk_size=8)
    mres = run_sweep(mc, tmp_path / "mc")
    ms = monte_carlo.mc_summary(mres)
    # ideal servos, z0 = 5 cm: the fin's peak rate is the step at t = 0, omega |K_f x0|
    # (1589 deg/s for the YT gain, 1208 for the robust one), whatever the perturbed vehicle
    assert ms["fraction_saturating"] == 1.0 and ms["fraction_diverged"] == 0.0
    K = np.asarray(base.K)
    step_rate = math.degrees(300.0 * abs(K[1, :4] @ np.array([0.05, 0.0, 0.0, 0.0])))
    assert math.isclose(ms["delta_f_peak_rate_deg_s"]["max"], step_rate, rel_tol=1e-9)
    assert "| this |" in sweep_report.mc_markdown({"this": ms})


def test_monte_carlo_failures_name_the_sample_and_its_clearance(tmp_path):
    """Limited servos with pole placement diverge from z0 = 5 cm: the failure table lists the
    earliest ones with their own parameter deviations and the transom clearance Rc - R."""
    from hssv_casadi.controllers import pole_placement_gain

    base = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="limited"))
    mc = monte_carlo.monte_carlo_sweep(base, n=12, seed=3, t_final=0.4, chunk_size=6)
    res = run_sweep(mc, tmp_path / "mc")
    div = np.flatnonzero(res.columns["diverged"].astype(bool))
    assert div.size >= 4
    fails = monte_carlo.mc_failures(res, base, limit=3)
    assert len(fails) == 3
    times = [f["diverged_at_s"] for f in fails]
    assert times == sorted(times) and times[0] == res.columns["diverged_at_s"][div].min()
    for f in fails:
        i = f["sample"]
        assert i in div
        row = dict(zip(res.names, res.values[i]))
        assert math.isclose(f["deviation_percent"]["vehicle.L"],
                            100 * (row["vehicle.L"] / base.vehicle.L - 1), rel_tol=1e-12)
        v = hc.Vehicle(**{k.split(".")[1]: x for k, x in row.items()})
        assert f["clearance_m"] == v.cavity_radius - v.R
    md = sweep_report.mc_failures_markdown(fails, base)
    nominal_mm = 1e3 * (base.vehicle.cavity_radius - base.vehicle.R)
    assert md.count("\n") == 2 + 3 and f"(nominal {nominal_mm:.1f})" in md
