"""The batch engines against the single-run path, and against each other.

Tolerance: none. The SIMD engine runs, lane by lane, the same IEEE operations as the scalar
generated step (the translator maps each statement to its vector form; libm functions are
called per lane or once for a uniform argument, never approximated), and both engines
accumulate the metrics in the same order as hssv_casadi.runtime.metrics does on the recorded
trajectory. So final states and metrics must be bitwise equal; a difference is a bug.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.runtime.batch import METRIC_FIELDS, load_batch
from hssv_casadi.base import vectors as layout
from hssv_casadi.base.errors import LibraryError, ParameterError
from hssv_casadi.scenarios.paper_runs import Scenario, run

T_FINAL = 0.4


@pytest.fixture(scope="module")
def batch():
    return load_batch()


def same_values(a, b) -> bool:
    """Equal dicts/values, NaN equal to NaN."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same_values(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _cases(rng, pp_gain, mode: str, n: int):
    """Mixed set: perturbed vehicles, initial states from benign to divergent, a disturbance,
    and a reference sinusoid with lane-varying frequency (per-lane libm calls)."""
    params, x0 = [], []
    for i in range(n):
        kw = {}
        if i % 4 == 1:
            kw["reference"] = hc.Reference(sin_amp=0.01, sin_omega=float(rng.uniform(1, 9)))
        if i % 4 == 2:
            kw["disturbance"] = hc.Disturbance(amplitude=float(rng.uniform(-20, 20)),
                                               start=0.05, width=0.02)
        if i % 6 == 3:
            kw["ladrc"] = hc.Ladrc(enabled=True, output_row=(1.0, 0, 0, 0, 0, 0))
        params.append(hc.Params(vehicle=hc.Vehicle(V=float(rng.uniform(68, 82))),
                                actuators=hc.Actuators(mode=mode), K=pp_gain, **kw))
        scale = 1.0 if i % 2 else 0.1  # half inside the limited loop's small ROA
        x0.append(scale * np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.5, 0.5),
                                    rng.uniform(-0.5, 0.5), rng.uniform(-0.02, 0.02)]))
    return params, np.array(x0)


@pytest.mark.parametrize("mode", ["limited", "ideal", "no_lag"])
def test_batch_equals_single_runs(batch, model, rng, pp_gain, mode):
    """Every trajectory's final state and metrics equal those of simulate() + summarize()."""
    if mode == "no_lag":
        pp_gain = np.asarray(pp_gain)[:, :4]
    params, x0 = _cases(rng, pp_gain, mode, 13)  # 13: a full block of 8 and a padded one
    for engine in ("scalar", "auto"):
        res = batch.run(params, x0, t_final=T_FINAL, engine=engine)
        for i in range(len(params)):
            out = run(Scenario(name="t", params=params[i], x0=tuple(x0[i]), t_final=T_FINAL),
                      model)
            if out.diverged is None:
                x_ref = out.result.states[-1]
            else:
                x_ref = np.array(list(out.diverged.state.values()))
            np.testing.assert_array_equal(res.x_final[i], x_ref, err_msg=f"{engine} {i}")
            assert same_values(res.summary(i), out.summary), (engine, i, res.summary(i), out.summary)
    if mode == "limited":  # the set must exercise divergence, else the test proves less
        assert res.diverged.any() and not res.diverged.all()


def test_simd_equals_scalar_bitwise(batch, rng, pp_gain):
    if batch.simd_width == 1:
        pytest.skip("this CPU has no vector engine")
    params, x0 = _cases(rng, pp_gain, "limited", 37)
    a = batch.run(params, x0, t_final=T_FINAL, engine="scalar")
    b = batch.run(params, x0, t_final=T_FINAL, engine="simd", threads=2)
    np.testing.assert_array_equal(a.x_final, b.x_final)
    np.testing.assert_array_equal(a.raw, b.raw)
    assert b.engine_width == batch.simd_width


def test_narrow_vector_engine_equals_scalar(batch, rng, pp_gain):
    """The AVX2 fallback (4 lanes) gives the same bits too."""
    if batch.simd_width < 4:
        pytest.skip("this CPU has no AVX2")
    params, x0 = _cases(rng, pp_gain, "limited", 11)
    a = batch.run(params, x0, t_final=T_FINAL, engine="scalar")
    b = batch.run(params, x0, t_final=T_FINAL, engine="simd4")
    assert b.engine_width == 4
    np.testing.assert_array_equal(a.x_final, b.x_final)
    np.testing.assert_array_equal(a.raw, b.raw)


def test_threads_do_not_change_results(batch, rng, pp_gain):
    params, x0 = _cases(rng, pp_gain, "ideal", 21)
    one = batch.run(params, x0, t_final=0.2, threads=1)
    two = batch.run(params, x0, t_final=0.2, threads=2)
    np.testing.assert_array_equal(one.raw, two.raw)
    np.testing.assert_array_equal(one.x_final, two.x_final)


def test_without_settling_pass(batch, pp_gain):
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    with_s = batch.run(p, t_final=0.3)
    without = batch.run(p, t_final=0.3, settling=False)
    assert without.metric("last_out")[0] == -2 and math.isnan(without.settling_time_s[0])
    keep = [i for i, n in enumerate(METRIC_FIELDS) if n != "last_out"]
    np.testing.assert_array_equal(with_s.raw[:, keep], without.raw[:, keep])


def test_start_outside_bounds_is_diverged_at_zero(batch, pp_gain):
    res = batch.run(hc.Params(K=pp_gain), x0=[2000.0, 0, 0, 0], t_final=0.1)
    assert res.diverged[0] and res.diverged_at_s[0] == 0.0
    assert res.summary(0) == {"diverged_at_s": 0.0}


@pytest.mark.parametrize("engine", ["scalar", "simd"])
def test_bounds_per_run_equal_separate_calls(batch, rng, pp_gain, engine):
    """One bound dict a run, in one call (lanes of one vector block with different bounds),
    gives bitwise what each run gives alone with its bound."""
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="limited"))
    n = 11
    x0 = np.zeros((n, 4))
    x0[:, 0] = rng.uniform(-0.05, 0.05, n)
    bounds = [{"z": 10.0}, {"w": 0.05}, {"delta_f": 0.01}, {}] * 2 + [{"q": 0.5}, {}, {"z": 1.0}]
    together = batch.run(p, x0, t_final=T_FINAL, bounds=bounds, engine=engine)
    assert 0 < together.diverged.sum() < n
    for i in range(n):
        alone = batch.run(p, x0[i], t_final=T_FINAL, bounds=bounds[i], engine=engine)
        np.testing.assert_array_equal(together.raw[i], alone.raw[0])
        np.testing.assert_array_equal(together.x_final[i], alone.x_final[0])
    assert together.bounds[1] == {"w": 0.05}
    with pytest.raises(ParameterError, match=r"bounds .*one per run \(11\)"):
        batch.run(p, x0, t_final=T_FINAL, bounds=bounds[:3])
    with pytest.raises(ParameterError, match=r"bounds\[2\]\['z'\]"):
        batch.run(p, x0, t_final=T_FINAL, bounds=bounds[:2] + [{"z": -1.0}] + bounds[3:])


def test_bad_input_refused_by_name(batch, pp_gain):
    p = hc.Params(K=pp_gain)
    with pytest.raises(ParameterError, match="engine"):
        batch.run(p, engine="gpu")
    with pytest.raises(ParameterError, match="x0"):
        batch.run([p, p], x0=np.zeros((3, 4)))
    with pytest.raises(ParameterError, match="dt"):
        batch.run(p, dt=3e-4, t_final=0.001)
    with pytest.raises(ParameterError, match="threads"):
        batch.run(p, threads=0)


def _copy_generated(tmp_path):
    src = batch_dir = load_batch().directory
    dst = tmp_path / "generated"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("*.o"))
    return batch_dir, dst


def test_stale_batch_library_refused(tmp_path):
    _, d = _copy_generated(tmp_path)
    man = json.loads((d / "manifest.json").read_text())
    man["batch_build_id"] = "0" * 64           # the library on disk is now from other sources
    (d / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(LibraryError, match="stale batch library"):
        load_batch(d)


def test_edited_vector_step_refused(tmp_path):
    _, d = _copy_generated(tmp_path)
    with open(d / "hssv_step_simd.h", "a") as fh:
        fh.write("/* edited */\n")
    with pytest.raises(LibraryError, match="translated vector step"):
        load_batch(d)


def test_missing_batch_library_refused(tmp_path):
    _, d = _copy_generated(tmp_path)
    (d / "libhssv_batch.so").unlink()
    with pytest.raises(LibraryError, match="make build"):
        load_batch(d)


def test_translator_refuses_unknown_statements():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "codegen"))
    import simd_translate as tr

    c = ("CASADI_SYMBOL_EXPORT int f(const casadi_real** arg, casadi_real** res, casadi_int* iw,"
         " casadi_real* w, int mem){\n  return casadi_f0(arg, res, iw, w, mem);\n}\n"
         "static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
         "casadi_real* w, int mem) {\n  casadi_real a0, a1;\n  a0=arg[0]? arg[0][0] : 0;\n"
         "  a1=STATEMENT;\n  if (res[0]!=0) res[0][0]=a1;\n  return 0;\n}\n")
    ok, n_sites = tr.translate(c.replace("STATEMENT", "sin(a0)"), "f", "g", {0: "X[{j}]"},
                               {0: "Y[{j}]"})
    assert "hssv_vcall(sin,a0,&cache[0])" in ok and n_sites == 1
    assert "Y[0]=a1;" in ok
    with pytest.raises(tr.TranslationError, match="unknown function"):
        tr.translate(c.replace("STATEMENT", "hypot3(a0)"), "f", "g", {0: "X[{j}]"}, {0: "Y[{j}]"})
    with pytest.raises(tr.TranslationError, match="not understood"):
        tr.translate(c.replace("STATEMENT", "w[3]"), "f", "g", {0: "X[{j}]"}, {0: "Y[{j}]"})


def test_memory_does_not_grow_with_the_horizon(batch, pp_gain):
    """A 20 s horizon (200,000 steps) for 16 trajectories: storing their trajectories would
    take 16 x 200,001 x 23 doubles = 590 MB; the peak resident size may grow by a few MB."""
    import resource

    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    x0 = np.column_stack([np.linspace(-0.05, 0.05, 16), np.zeros((16, 3))])
    batch.run(p, x0, t_final=0.01)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB
    res = batch.run(p, x0, t_final=20.0, settling=False)
    grown_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert res.n_steps == 200_000 and not res.diverged.any()
    assert grown_kb < 20_000, grown_kb


def test_trajectory_on_request_matches_the_batch(batch, model, pp_gain):
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    res = batch.run(p, np.array([[0.03, 0, 0, 0], [-0.02, 0.1, 0, 0]]), t_final=0.3)
    tr = res.trajectory(1, record_every=10, model=model)
    np.testing.assert_array_equal(tr.states[-1], res.x_final[1])
    assert tr.time[-1] == pytest.approx(0.3)


def test_mixed_servo_modes_in_one_block(batch, rng, pp_gain):
    """A block whose lanes ask for different servo modes runs the general vector step; a
    block of one mode runs the specialised one: both give the scalar engine's bits."""
    if batch.simd_width == 1:
        pytest.skip("this CPU has no vector engine")
    K4 = np.asarray(pp_gain)[:, :4]
    params, x0 = [], []
    for mode in ("limited", "ideal", "no_lag"):
        p, x = _cases(rng, K4, mode, 6)
        params += p
        x0.append(x)
    x0 = np.vstack(x0)
    order = rng.permutation(len(params))          # modes interleaved across the blocks
    params = [params[i] for i in order]
    x0 = x0[order]
    a = batch.run(params, x0, t_final=T_FINAL, engine="scalar")
    b = batch.run(params, x0, t_final=T_FINAL, engine="simd")
    np.testing.assert_array_equal(a.x_final, b.x_final)
    np.testing.assert_array_equal(a.raw, b.raw)


def test_trajectory_of_a_shared_params():
    """One Params for several starts: trajectory(i) re-simulates start i (it was an
    IndexError for i >= 1)."""
    b = load_batch()
    p = hc.Params(K=hc.pole_placement_gain(method="YT"),
                  actuators=hc.Actuators(mode="ideal"))
    x0 = [[0.05, 0, 0, 0], [0.02, 0, 0, 0], [-0.01, 0, 0, 0]]
    res = b.run([p], x0, t_final=0.05)
    for i in range(3):
        tr = res.trajectory(i)
        assert tr.states[0, 0] == x0[i][0]
        np.testing.assert_array_equal(tr.states[-1], res.x_final[i])
    with pytest.raises(hc.ParameterError, match=r"^i = 3 .*index in \[0, 2\]"):
        res.trajectory(3)


@pytest.mark.parametrize("column, value", [("V", -75.0), ("rate_max", -1.0), ("s", 0.0),
                                           ("limits_on", 0.5), ("sigma", 0.9)])
def test_raw_vectors_outside_params_are_refused(column, value):
    v = hc.Params().to_vector()
    v[list(layout.param_names()).index(column)] = value
    with pytest.raises(hc.ParameterError, match=rf"^params\[0, '{column}'\] = "):
        load_batch().run(v[None, :], t_final=0.01)


@pytest.mark.parametrize("params", [None, 3, "params", 1.5j, True])
def test_batch_params_of_the_wrong_type(params):
    with pytest.raises(hc.ParameterError, match=r"^params = "):
        load_batch().run(params, t_final=0.01)
