"""Fuzz the public entry points of hssv_casadi and count how each input ended.

Every input must end in one of two ways:
  ran      a result whose every number is finite and whose shape matches what was asked
  refused  one of the project's own exceptions (naming the field), or SimulationDiverged
Anything else is "bad": another exception type, a non-finite or mis-shaped result, a traceback
from the CLI, an exit code other than 0/2/3 from the CLI. Also bad: a run the tool should have
refused (a raw batch vector with V < 0 or a negative rate limit, a reference sinusoid the step
cannot resolve, which the single run refuses; a CLI case marked "must-refuse" that exits 0),
a CLI refusal (exit 2) without a one-line "error:" message, and one that takes over 10 s.

    python benchmarks/fuzz_entry_points.py [--examples N] [--seed S] [--json OUT] [--files-only]
    make fuzz [FUZZ_EXAMPLES=N]

`make test` runs the short, permanent version (tests/unit/test_properties.py); this is the long run
whose counts docs/reliability.md reports.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import signal
import sys
import threading
import time
import traceback
from collections import Counter, defaultdict

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import hssv_casadi as hc
from hssv_casadi.control.controllers import lqr_rate

try:  # the project's own error types, whatever the layout
    from hssv_casadi.base.errors import HssvError as _BASE  # type: ignore[attr-defined]
    OWN = (_BASE,)
except ImportError:  # before one base class existed
    from hssv_casadi.base.errors import LibraryError, ParameterError, SimulationDiverged
    OWN = (ParameterError, LibraryError, SimulationDiverged)


#: --smoke: the harness at its smallest (main sets it).
SMOKE = False


def _load_batch():
    for mod in ("hssv_casadi.runtime.batch", "hssv_casadi.batch"):
        try:
            return __import__(mod, fromlist=["load_batch"]).load_batch()
        except ImportError:
            continue
    raise ImportError("no batch module")


def _cli_main():
    for mod in ("hssv_casadi.cli", "hssv_casadi.cli.main"):
        try:
            m = __import__(mod, fromlist=["main"])
            if hasattr(m, "main"):
                return m.main
        except ImportError:
            continue
    raise ImportError("no cli main")


def _param_names():
    from hssv_casadi.base import vectors as layout
    return layout.param_names()


def _metric_fields():
    for mod in ("hssv_casadi.runtime.batch", "hssv_casadi.batch"):
        try:
            return __import__(mod, fromlist=["METRIC_FIELDS"]).METRIC_FIELDS
        except ImportError:
            continue
    raise ImportError("no batch module")


COUNTS: dict[str, Counter] = defaultdict(Counter)
EXAMPLES: dict[str, dict[str, str]] = defaultdict(dict)


def record(entry: str, outcome: str, detail: str = "") -> None:
    COUNTS[entry][outcome] += 1
    if outcome == "bad":
        key = detail.split("\n")[0][:160]
        EXAMPLES[entry].setdefault(key, detail[:1500])


def finite_tree(obj) -> bool:
    if isinstance(obj, dict):
        return all(finite_tree(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(finite_tree(v) for v in obj)
    if isinstance(obj, np.ndarray):
        return obj.dtype.kind not in "fc" or bool(np.all(np.isfinite(obj)))
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


def attempt(entry: str, fn, check=None) -> None:
    try:
        out = fn()
    except OWN as exc:
        record(entry, "refused")
        return
    except Exception as exc:  # noqa: BLE001 - the point is to see every other type
        record(entry, "bad", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
        return
    problem = check(out) if check else None
    record(entry, "bad" if problem else "ran", problem or "")


# --- strategies --------------------------------------------------------------------------
weird_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-10**20, max_value=10**20),
    st.sampled_from([0, -0.0, 1e-320, 5e-324, 1e308, -1e308, 10**19, 2**63, True, False]),
    st.text(max_size=6), st.none(), st.just([1.0, 2.0]), st.just({"a": 1}), st.just(1j),
)
near = lambda lo, hi: st.one_of(st.floats(min_value=lo, max_value=hi), weird_numbers)  # noqa: E731

VEHICLE = {"g": near(0, 20), "m": near(0.5, 4), "L": near(0.5, 4), "n": near(0, 1),
           "Rn": near(0.005, 0.05), "R": near(0.02, 0.1), "V": near(20, 200),
           "sigma": near(0.01, 0.1), "Cx0": near(0.5, 1), "rho": near(500, 1500),
           "convention": st.one_of(st.sampled_from(["consistent", "published"]), st.text(max_size=4), weird_numbers)}
ACTUATORS = {"mode": st.one_of(st.sampled_from(["limited", "ideal", "no_lag"]), st.text(max_size=4), weird_numbers),
             "omega": near(10, 1000), "delta_max": near(0.01, 1), "rate_max": near(0.1, 30)}
LADRC = {"enabled": st.one_of(st.booleans(), weird_numbers), "order": st.one_of(st.integers(-2, 5), weird_numbers),
         "b": near(-20, 20), "omega_c": near(0.1, 50), "omega_o": near(0.1, 100),
         "output_row": st.one_of(st.lists(st.floats(-2, 2), min_size=6, max_size=6), weird_numbers,
                                 st.lists(weird_numbers, max_size=7)),
         "input_row": st.one_of(st.lists(st.floats(-2, 2), min_size=2, max_size=2), weird_numbers)}
REFERENCE = {"step": near(-1, 1), "step_time": near(0, 2), "sin_amp": near(-1, 1), "sin_omega": near(0, 1e6)}
DISTURBANCE = {"amplitude": near(-50, 50), "start": near(0, 2), "width": near(0, 1)}
GAIN = st.one_of(
    st.lists(st.lists(st.floats(-100, 100), min_size=4, max_size=4), min_size=2, max_size=2),
    st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=6, max_size=6), min_size=2, max_size=2),
    st.lists(st.lists(weird_numbers, max_size=6), max_size=3), weird_numbers,
    st.just([[1e308] * 4, [1e308] * 4]), st.just([[1j, 0, 0, 0], [0, 0, 0, 0]]))


def partial_kwargs(spec):
    return st.fixed_dictionaries({}, optional=spec)


# --- entry points ------------------------------------------------------------------------
def check_sim(t_final, dt, record_every, t0=0.0):
    def check(res):
        if not finite_tree([res.states, res.signals, res.time]):
            return "non-finite values in a returned SimResult"
        n_expected = int(round((t_final - t0) / dt)) // record_every + 1
        if res.states.shape[0] != n_expected:
            return f"{res.states.shape[0]} rows, expected {n_expected}"
        return None
    return check


def run(examples: int, seed: int) -> None:
    model = hc.load_compiled()
    batch = _load_batch()
    cli_main = _cli_main()
    K_ok = np.array(hc.pole_placement_gain()) if hasattr(hc, "pole_placement_gain") else None
    if K_ok is None:
        from hssv_casadi.scenarios.paper_runs import pole_placement_gain
        K_ok = np.array(pole_placement_gain())
    cfg = settings(max_examples=examples, deadline=None, database=None, derandomize=True,
                   suppress_health_check=list(HealthCheck))

    for name, cls, spec in (("Vehicle", hc.Vehicle, VEHICLE), ("Actuators", hc.Actuators, ACTUATORS),
                            ("Ladrc", hc.Ladrc, LADRC), ("Reference", hc.Reference, REFERENCE),
                            ("Disturbance", hc.Disturbance, DISTURBANCE)):
        def make(cls, name):
            @cfg
            @given(partial_kwargs(spec))
            def t(kw):
                def check(obj):
                    # a value that is not a real number (a string, a bool, None) must be
                    # refused, not coerced: "80" today, "eighty" after an edit
                    for k, v in kw.items():
                        if k in ("mode", "convention"):
                            continue
                        if k == "enabled":
                            if not isinstance(v, (bool, np.bool_)):
                                return f"accepted {k}={v!r} as a flag"
                            continue
                        vals = v if isinstance(v, (list, tuple)) else [v]
                        if any(isinstance(x, (str, bytes, bool, type(None), complex)) for x in vals):
                            return f"accepted {k}={v!r} ({type(v).__name__}) as a number"
                    return None
                attempt(name, lambda: cls(**kw), check)
            return t
        make(cls, name)()

    @cfg
    @given(GAIN, st.one_of(st.just(None), weird_numbers, st.lists(st.floats(-1, 1), max_size=7)),
           st.one_of(st.just(None), weird_numbers, st.lists(st.floats(-5, 5), max_size=7)))
    def t_params(K, ff, xr):
        kw = {"K": K}
        if ff is not None:
            kw["delta_ff"] = ff
        if xr is not None:
            kw["x_ref"] = xr
        attempt("Params", lambda: hc.Params(**kw))
    t_params()

    sim_kw = {"t_final": st.one_of(st.floats(0.001, 0.2), weird_numbers, st.just(1e15)),
              "dt": st.one_of(st.sampled_from([1e-4, 5e-4, 1e-3]), weird_numbers, st.just(1e-9)),
              "record_every": st.one_of(st.integers(1, 20), weird_numbers, st.just(10**19)),
              "t0": st.one_of(st.just(0.0), weird_numbers),
              "x0": st.one_of(st.lists(st.floats(-1, 1), min_size=4, max_size=4), weird_numbers,
                              st.lists(weird_numbers, max_size=12)),
              "bounds": st.one_of(st.just(None), st.just({"zz": 1}), st.just({"z": -1}),
                                  st.dictionaries(st.sampled_from(["z", "w", "q"]), weird_numbers), weird_numbers)}

    @cfg
    @given(partial_kwargs(sim_kw), st.one_of(st.just(None), partial_kwargs(REFERENCE)),
           st.sampled_from(["limited", "ideal"]), st.floats(0, 1e308))
    def t_sim(kw, ref, mode, kscale):
        def go():
            params = hc.Params(K=K_ok * (1 if kscale < 1e3 else kscale), actuators=hc.Actuators(mode=mode),
                               reference=hc.Reference(**ref) if ref else hc.Reference())
            return model.simulate(params, **{"t_final": 0.05, **kw})
        try:
            tf = float(kw.get("t_final", 0.05)); dt = float(kw.get("dt", 1e-4))
            re = int(kw.get("record_every", 1)); t0 = float(kw.get("t0", 0.0))
            chk = check_sim(tf, dt, re, t0)
        except Exception:  # noqa: BLE001 - the inputs are nonsense: the entry point must refuse
            chk = None
        attempt("simulate", go, chk)
    t_sim()

    try:
        from hssv_casadi.model.functions import MAX_HALF_PHASE_STEP
    except ImportError:  # pragma: no cover - moved
        MAX_HALF_PHASE_STEP = None

    @cfg
    @given(st.one_of(st.just("list"), st.just(None), weird_numbers, st.just("rawbad"),
                     st.just("rawrate")),
           st.one_of(st.just(None), weird_numbers, st.lists(st.lists(st.floats(-1, 1), min_size=4, max_size=4), min_size=1, max_size=3)),
           partial_kwargs({"t_final": st.one_of(st.floats(0.001, 0.1), weird_numbers, st.just(1e15)),
                           "dt": st.one_of(st.sampled_from([1e-4, 1e-3]), weird_numbers),
                           "threads": st.one_of(st.integers(0, 4), weird_numbers),
                           "settling": st.one_of(st.booleans(), weird_numbers)}),
           partial_kwargs(REFERENCE))
    def t_batch(kind, x0s, kw, ref):
        def go():
            if kind == "list":
                params = [hc.Params(K=K_ok, reference=hc.Reference(**ref))]
            elif kind in ("rawbad", "rawrate"):
                # a raw vector no Params can produce: V = -75, or a negative rate limit
                v = hc.Params(K=K_ok).to_vector()
                names = list(_param_names())
                v[names.index("V" if kind == "rawbad" else "rate_max")] *= -1.0
                params = v[None, :]
            else:
                params = kind
            args = (params,) if x0s is None else (params, x0s)
            return batch.run(*args, **{"t_final": 0.05, **kw})

        def check(res):
            if not finite_tree([getattr(res, "x_final", np.zeros(1))]):
                return "non-finite x_final"
            if kind in ("rawbad", "rawrate"):
                return f"ran a raw parameter vector no Params allows ({kind})"
            dt = kw.get("dt", 1e-4)
            w = abs(float(ref.get("sin_omega", 0.0))) if kind == "list" else 0.0
            if MAX_HALF_PHASE_STEP is not None and w * float(dt) / 2 > MAX_HALF_PHASE_STEP:
                return f"ran a reference sinusoid of {w:g} rad/s at dt = {dt} (simulate refuses it)"
            if getattr(res, "n_steps", 1) < 1 or (res.raw[:, list(_metric_fields()).index("n_rows")] < 1).any():
                return "no step simulated"
            return None
        attempt("batch.run", go, check)
    t_batch()

    cli_cases = st.one_of(
        st.lists(st.sampled_from(["simulate", "--gain", "abc", "[[1,2],[3]]", "--gain-file",
                                  "/nonexistent.json", "/tmp", "--t-final", "abc", "1e15", "-1",
                                  "--dt", "0", "1e-9", "--record-every", "0", "10000000000000000000",
                                  "--speed", "1e308", "--sigma", "2", "--x0", "1", "nan", "0", "0",
                                  "--controller", "lqr-rate", "--actuators", "ideal", "--out", "/proc/x",
                                  "--json", "linearize", "design", "--poles", "-1", "roa", "sweep",
                                  "/nonexistent.toml"]), min_size=1, max_size=7),
    )

    fixed = [["simulate", "--gain", "abc"], ["simulate", "--gain", "[[1,2],[3]]"],
             ["simulate", "--gain", '[["a","b","c","d"],[1,2,3,4]]'],
             ["simulate", "--gain-file", "/nonexistent.json"], ["simulate", "--gain-file", "/tmp"],
             ["simulate", "--t-final", "1e15", "--record-every", "10000000000000000000"],
             ["simulate", "--speed", "1e308"], ["simulate", "--seed", "-1"],
             ["simulate", "--out", "/proc/version"], ["sweep", "/nonexistent.toml"],
             ["sweep", "/etc/hostname"], ["simulate", "--dt", "5e-324"],
             ["simulate", "--dt", "1e-9", "--t-final", "2"]]
    fixed += _file_cases()
    if SMOKE:   # a few of each kind: the code exercised, not the defects counted
        fixed = fixed[:3] + fixed[-3:]
    for argv in fixed:
        err, outb, code = io.StringIO(), io.StringIO(), None
        t_start = time.perf_counter()
        _arm()   # a run that goes on is bad
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(outb):
                code = cli_main(argv)
        except SystemExit as e:
            code = e.code
        except Exception as exc:  # noqa: BLE001
            record("cli-fixed", "bad", f"traceback {type(exc).__name__}: {exc} argv={argv}")
            continue
        finally:
            _ALARM["armed"] = False   # inline, no call before it: an alarm from here is ignored
            _disarm()
        took = time.perf_counter() - t_start
        lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("hssv")]
        if code in (2, 3) and took > 10.0:
            record("cli-fixed", "bad", f"refused only after {took:.0f} s argv={argv}")
        elif code == 2 and not any(ln.startswith(("hssv: error:", "usage: hssv")) or
                                   "error:" in ln for ln in lines):
            record("cli-fixed", "bad", f"exit 2 without a one-line error argv={argv}")
        elif "Traceback" in err.getvalue():
            record("cli-fixed", "bad", f"traceback printed argv={argv}")
        elif code == 2 and _left_behind(argv):
            record("cli-fixed", "bad", f"a refused run left {_left_behind(argv)} argv={argv}")
        elif code in (2, 3):
            record("cli-fixed", "refused")
        elif code in (0, None):
            must_refuse = "1e15" in argv or any("must-refuse" in str(a) for a in argv)
            record("cli-fixed", "bad" if must_refuse else "ran", f"exit 0 argv={argv}")
        else:
            record("cli-fixed", "bad", f"exit code {code!r} argv={argv}")

    @cfg
    @given(cli_cases)
    def t_cli(argv):
        err = io.StringIO()
        outb = io.StringIO()
        code = None
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(outb):
                code = cli_main(argv)
        except SystemExit as e:
            code = e.code
        except Exception as exc:  # noqa: BLE001 - escaping main is a traceback for the user
            record("cli", "bad", f"traceback {type(exc).__name__}: {exc} argv={argv}")
            return
        if "Traceback" in err.getvalue():
            record("cli", "bad", f"traceback printed argv={argv}")
        elif code in (0, None):
            record("cli", "ran")
        elif code in (2, 3):
            record("cli", "refused")
        else:
            record("cli", "bad", f"exit code {code!r} argv={argv}")
    t_cli()
    run_files(cfg, model)
    run_mpc(cfg, model)
    run_sweep_samples(cfg, batch)
    run_mpc_interrupts()


# --- the files the project reads back (issue 20): run folders, gain files, both TOML kinds,
# the manifests ------------------------------------------------------------------------------
JSONISH = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
              st.floats(allow_nan=False), st.text(st.characters(blacklist_categories=("Cs",)),
                                                  max_size=6)),
    lambda kids: st.one_of(st.lists(kids, max_size=4),
                           st.dictionaries(st.text(max_size=6), kids, max_size=4)),
    max_leaves=10)
#: Values that are not numbers of any kind (a number where one of these is found must be
#: refused: the readers never coerce).
NOT_A_NUMBER = st.one_of(st.booleans(), st.text(max_size=4).map(lambda t: "s" + t),
                         st.just([1.0]), st.just({"a": 1}))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return '"null"'
    if isinstance(v, str):
        return '"' + "".join(c if 0x20 <= ord(c) != 0x7f and c not in '"\\' else
                             f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_value(str(k))} = {_toml_value(x)}"
                               for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if v != v else ("inf" if v > 0 else "-inf")
    return repr(v)


def to_toml(doc: dict) -> str:
    """A TOML text of ``doc`` (top-level scalars, then one [table] a dict)."""
    lines = [f"{_toml_value(k)} = {_toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{_toml_value(k)}]")
            lines += [f"{_toml_value(str(kk))} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _outcome(entry: str, fn, must_refuse: bool, same=None) -> None:
    """Call a reader: refused (HssvError), ran, or bad (another exception, a run of a file
    that must be refused, or a result that differs from what was saved)."""
    try:
        out = fn()
    except OWN:
        record(entry, "refused")
        return
    except Exception as exc:  # noqa: BLE001
        record(entry, "bad", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
        return
    if must_refuse:
        record(entry, "bad", "a file that must be refused was accepted")
    elif same is not None and not same(out):
        record(entry, "bad", "accepted, but not what was saved")
    else:
        record(entry, "ran")


def run_files(cfg, model) -> None:
    import shutil
    import tempfile
    from pathlib import Path

    try:   # the hashes a tamperer would recompute (before the schema layer: none to match)
        from hssv_casadi.base import schema
    except ImportError:
        schema = None
    from hssv_casadi.control.gain_files import read_gain_file
    from hssv_casadi.scenarios.scenario_files import load_scenario
    from hssv_casadi.sweeps.sweep_files import load_config

    tmp = Path(tempfile.mkdtemp(prefix="hssv-fuzz-files-"))
    import atexit
    atexit.register(shutil.rmtree, tmp, True)

    # run folders: one saved run, tampered in every way the issue lists
    res = model.simulate(hc.Params(K=lqr_rate().K), x0=(0.05, 0, 0, 0),
                         t_final=0.05)
    saved = tmp / "saved"
    hc.save_run(saved, res, controller="lqr-rate", model=model)
    with np.load(saved / "trajectory.npz") as z:
        orig = {k: z[k] for k in z.files}

    def same_run(back):
        return all(np.array_equal(getattr(back.result, k), orig[k])
                   for k in ("time", "states", "signals"))

    def write_npz(folder, arrays, rehash):
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        (folder / "trajectory.npz").write_bytes(buf.getvalue())
        if rehash and schema is not None:
            sj = json.loads((folder / "summary.json").read_text())
            sj["sha256"]["arrays"] = schema.arrays_sha256(
                {k: v for k, v in arrays.items() if k in orig})
            (folder / "summary.json").write_text(json.dumps(sj))

    tampers = st.one_of(
        st.tuples(st.just("value"), st.sampled_from(["time", "states", "signals"]),
                  st.integers(0, 10**6), st.sampled_from([math.nan, math.inf, 0.5]),
                  st.booleans()),
        st.tuples(st.just("shape"), st.sampled_from(["time", "states", "signals"]),
                  st.integers(1, 5), st.booleans()),
        st.tuples(st.just("dtype"), st.sampled_from(["time", "states", "signals",
                                                     "state_names"]),
                  st.sampled_from(["complex128", "float32", "int64", "object", ">f8"]),
                  st.booleans()),
        st.tuples(st.just("member"), st.sampled_from(["extra", "time", "signal_names"]),
                  st.booleans()),
        st.tuples(st.just("flip"), st.sampled_from(["trajectory.npz", "summary.json"]),
                  st.integers(0, 10**7), st.integers(1, 255)),
        st.tuples(st.just("summary"), st.sampled_from(
            ["provenance.params.K", "provenance.params.vehicle.V", "provenance.x0",
             "provenance.dt_s", "provenance.record_every", "provenance.format", "sha256",
             "sha256.arrays", "diverged_at_s", "provenance", "provenance.params"]),
            JSONISH, st.booleans()),
        st.tuples(st.just("file"), st.sampled_from(["trajectory.npz", "summary.json"]),
                  st.sampled_from(["missing", "empty", "folder", "garbage", "deep"])),
    )

    @cfg
    @given(tampers)
    def t_runs(t):
        d = tmp / "run"
        shutil.rmtree(d, ignore_errors=True)
        shutil.copytree(saved, d)
        a = {k: v.copy() for k, v in orig.items()}
        kind, must, forged_ok = t[0], True, True
        if kind == "value":
            _, key, where, value, rehash = t
            flat = a[key].reshape(-1)
            flat[where % flat.size] = value if not np.isfinite(value) else \
                flat[where % flat.size] + value
            # a finite edit with the hash recomputed is a forgery the checks may not see
            # (docs/reliability.md): counted as ran when it gets through
            must = forged_ok = not (rehash and np.isfinite(value) and key != "time")
            write_npz(d, a, rehash)
        elif kind == "shape":
            _, key, cut, rehash = t
            a[key] = a[key][:-cut]
            write_npz(d, a, rehash)
        elif kind == "dtype":
            _, key, dt, rehash = t
            try:
                a[key] = a[key].astype(dt)
            except (ValueError, TypeError):     # names as numbers: as bytes instead
                a[key] = a[key].astype("S16")
            write_npz(d, a, rehash)
        elif kind == "member":
            _, key, rehash = t
            if key == "extra":
                a["extra"] = np.zeros(10)
            else:
                a.pop(key)
            write_npz(d, a, rehash)
        elif kind == "flip":
            _, name, where, xor = t
            b = bytearray((d / name).read_bytes())
            b[where % len(b)] ^= xor
            (d / name).write_bytes(bytes(b))
            must = False                        # zip metadata or JSON layout: may be harmless
        elif kind == "summary":
            _, path, value, rehash = t
            sj = json.loads((d / "summary.json").read_text())
            node, keys = sj, path.split(".")
            for k in keys[:-1]:
                node = node.setdefault(k, {}) if isinstance(node, dict) else {}
            if node.get(keys[-1], object()) == value:
                must = False
            if rehash and path != "sha256" and not path.startswith("sha256."):
                must = forged_ok = False        # a forgery with its hash: may get through
            node[keys[-1]] = value
            if rehash and schema is not None and isinstance(sj.get("sha256"), dict):
                sj["sha256"]["summary"] = schema.json_sha256(
                    {k: v for k, v in sj.items() if k != "sha256"})
            (d / "summary.json").write_text(json.dumps(sj))
        else:
            _, name, how = t
            p = d / name
            p.unlink()
            if how == "empty":
                p.write_bytes(b"")
            elif how == "folder":
                p.mkdir()
            elif how == "garbage":
                p.write_bytes(bytes(range(256)) * 4)
            elif how == "deep":
                p.write_text("[" * 200_000)
        _outcome("run folders", lambda: hc.load_run(d), must, same_run if forged_ok else None)
    t_runs()

    # gain files: any JSON document, and the design's file with one key replaced
    design = {"K": [[0.1, 0.2, 0.3, 0.4], [0.0, 0.1, 0.0, 0.2]], "method": "robust",
              "vehicle": {"V": 75.0, "sigma": 0.03, "convention": "consistent"},
              "requested_poles": [[-5.0, 0.0], [-15.0, 0.0]], "kappa_F": 3.0}

    @cfg
    @given(st.one_of(
        JSONISH.map(lambda v: ("any", v)),
        st.tuples(st.just("key"), st.sampled_from(["K", "vehicle", "method", "delta_ff",
                                                   "x_ref", "K_columns", "K_rows", "dleta_ff",
                                                   "requested_poles"]), JSONISH),
        st.tuples(st.just("key"), st.sampled_from(["method", "note", "kappa_F", "robustness",
                                                   "requested_poles"]),
                  st.one_of(st.text(max_size=5), st.none(), st.floats(-1, 1))),
        st.tuples(st.just("entry"), st.integers(0, 1), st.integers(0, 3), NOT_A_NUMBER)))
    def t_gains(c):
        p = tmp / "K.json"
        must = False
        if c[0] == "any":
            doc = c[1]
        elif c[0] == "key":
            doc = {**design, c[1]: c[2]}
            must = c[1] == "dleta_ff"           # an unknown key
        else:
            doc = json.loads(json.dumps(design))
            doc["K"][c[1]][c[2]] = c[3]
            must = True                         # a bool, string or list in K
        p.write_text(json.dumps(doc))

        def same(gf):
            return gf.K.shape in ((2, 4), (2, 6)) and bool(np.all(np.isfinite(gf.K)))
        _outcome("gain files", lambda: read_gain_file(p), must, same)
    t_gains()

    # scenario TOML: a valid file with one key set to anything
    scenario = {"name": "s", "controller": "lqr-rate", "t_final": 0.05,
                "x0": [0.05, 0.0, 0.0, 0.0], "vehicle": {"V": 75.0},
                "actuators": {"mode": "limited", "delta_max_deg": 20.0}}
    numbers = ["t_final", "dt", "vehicle.V", "vehicle.sigma", "actuators.delta_max_deg",
               "actuators.rate_max_deg_s", "actuators.omega", "reference.step",
               "disturbance.amplitude"]

    @cfg
    @given(st.sampled_from(numbers + ["x0", "controller", "name", "vehicle.convention",
                                      "profile.speed", "vehicle.speeed", "tfinal"]),
           st.one_of(JSONISH, NOT_A_NUMBER))
    def t_scenarios(key, value):
        doc = json.loads(json.dumps(scenario))
        node, parts = doc, key.split(".")
        for k in parts[:-1]:
            node = node.setdefault(k, {})
        node[parts[-1]] = value
        p = tmp / "s.toml"
        p.write_text(to_toml(doc))
        wrong = (key in numbers and (isinstance(value, (bool, str, list, dict))
                                     or value is None)) or key in ("vehicle.speeed", "tfinal")
        _outcome("scenario TOML", lambda: load_scenario(p), wrong)
    t_scenarios()

    # sweep TOML: a valid file with one key set to anything, or a range with two forms
    sweep = ('[sweep]\nt_final = 0.02\ndt = 1e-3\n[controller]\nkind = "open_loop"\n'
             '[samples]\nkind = "grid"\n[samples.parameters]\n')
    sweep_numbers = ["t_final", "dt", "chunk_size", "threads", "workers"]

    @cfg
    @given(st.one_of(
        st.tuples(st.just("sweep"), st.sampled_from(sweep_numbers + ["settling", "x0",
                                                                     "study", "tfinal"]),
                  st.one_of(JSONISH, NOT_A_NUMBER)),
        st.tuples(st.just("range"), st.fixed_dictionaries(
            {}, optional={"low": st.one_of(st.floats(60, 70), NOT_A_NUMBER),
                          "high": st.one_of(st.floats(80, 90), NOT_A_NUMBER),
                          "n": st.one_of(st.integers(-2, 4), NOT_A_NUMBER),
                          "values": st.one_of(st.lists(st.floats(60, 90), max_size=3),
                                              NOT_A_NUMBER),
                          "rel": st.one_of(st.floats(0, 1), NOT_A_NUMBER)})),
        st.tuples(st.just("mpc"), st.sampled_from(["horizon", "period", "solver", "warm"]),
                  st.one_of(JSONISH, NOT_A_NUMBER))))
    def t_sweeps(c):
        if c[0] == "mpc":
            _, key, value = c
            text = sweep.replace('kind = "open_loop"\n', 'kind = "mpc"\n[controller.mpc]\n'
                                 f'{key} = {_toml_value(value)}\n')
            text += '"vehicle.V" = {values = [70.0, 80.0]}\n'
            wrong = key == "warm" or (key == "horizon" and (isinstance(value, bool) or not
                                                            isinstance(value, int))) \
                or (key == "period" and (isinstance(value, bool) or not
                                         isinstance(value, (int, float)))) \
                or (key == "solver" and not isinstance(value, str))
        elif c[0] == "sweep":
            _, key, value = c
            text = sweep.replace("dt = 1e-3\n", f"dt = 1e-3\n{key} = {_toml_value(value)}\n") \
                if key not in ("t_final", "dt") else \
                sweep.replace(f"{key} = ", f"{key} = {_toml_value(value)}\n#", 1)
            text += '"vehicle.V" = {values = [70.0, 80.0]}\n'
            wrong = (key in sweep_numbers and (isinstance(value, (bool, str, list, dict))
                                               or value is None or isinstance(value, float)
                                               and key not in ("t_final", "dt"))) \
                or (key == "settling" and not isinstance(value, bool)) or key == "tfinal"
        else:
            r = c[1]
            text = sweep + f'"vehicle.V" = {_toml_value(r)}\n'
            forms = [bool(set(r) & {"values"}), bool(set(r) & {"low", "high", "n"}),
                     "rel" in r]
            wrong = sum(forms) > 1 or any(isinstance(v, (bool, str, dict)) for v in r.values())
        p = tmp / "c.toml"
        p.write_text(text)
        _outcome("sweep TOML", lambda: load_config(p), wrong)
    t_sweeps()

    # the manifests: generated/manifest.json and the MPC's, one key replaced or removed
    from hssv_casadi.control.mpc import mpc_compiled as compiled
    from hssv_casadi.runtime import artifacts
    from hssv_casadi.runtime.library import default_library_dir

    src = default_library_dir()
    gen = tmp / "gen"
    gen.mkdir()
    for n in ("manifest.json", compiled.MANIFEST, compiled.C_BASENAME + ".c"):
        shutil.copy(src / n, gen / n)
    manifest = json.loads((src / "manifest.json").read_text())
    mpc_manifest = json.loads((src / compiled.MANIFEST).read_text())

    @cfg
    @given(st.sampled_from(["manifest.json", compiled.MANIFEST]),
           st.one_of(st.tuples(st.just("set"), st.text(max_size=3) | st.sampled_from(
               sorted(manifest) + sorted(mpc_manifest)), JSONISH),
               st.tuples(st.just("drop"), st.sampled_from(sorted(manifest))),
               st.tuples(st.just("bytes"), st.binary(max_size=40))))
    def t_manifests(name, change):
        m = json.loads(json.dumps(manifest if name == "manifest.json" else mpc_manifest))
        must = True
        if change[0] == "set":
            # an unknown key or a value of another type must be refused (a changed hash is
            # refused when the library is opened, not by this reader)
            must = change[1] not in m or type(m[change[1]]) is not type(change[2])
            m[change[1]] = change[2]
            (gen / name).write_text(json.dumps(m))
        elif change[0] == "drop":      # the batch keys are optional (the batch loader's)
            must = change[1] in m and not change[1].startswith("batch_")
            m.pop(change[1], None)
            (gen / name).write_text(json.dumps(m))
        else:
            (gen / name).write_bytes(change[1])
        read = (lambda: artifacts.read_manifest(gen)) if name == "manifest.json" else \
            (lambda: compiled.check_manifest(gen))
        _outcome("manifests", read, must)
        shutil.copy(src / name, gen / name)
    t_manifests()


# --- the MPC (issue 20): options, runs, sweeps' samples, Ctrl-C of every solver ------------
#: Values of t_final beside a short horizon: nonsense and the huge ones the budget refuses
#: (a long horizon that fits would only run long, not show a defect).
MPC_T_FINAL = st.one_of(st.sampled_from([0.01, 0.02, 0.05]),
                        st.sampled_from([0, -1, 1e6, 1e15, 1e308, float("nan"), float("inf"),
                                         True, "0.1", None, 1j, [0.1]]))
MPC_OPTIONS = {"horizon": st.one_of(st.integers(-1, 8), st.just(201), weird_numbers),
               "period": st.one_of(st.sampled_from([5e-3, 2e-3, 1e-3, 5.05e-3]), weird_numbers),
               "solver": st.one_of(st.sampled_from(["rti", "fatrop", "ipopt"]), weird_numbers),
               "qp": st.one_of(st.sampled_from(["piqp", "osqp", "hpipm"]), weird_numbers),
               "cascade": st.one_of(st.booleans(), weird_numbers),
               "z_ref": near(-1, 1), "estimator_gain": near(0, 1),
               "max_depth_error": near(0, 1), "offset_free": st.one_of(st.booleans(), weird_numbers),
               "functions": st.one_of(st.sampled_from(["compiled", "symbolic"]), weird_numbers)}
MPC_NUMBERS = ("horizon", "period", "z_ref", "estimator_gain", "max_depth_error")


def run_mpc(cfg, model) -> None:
    """MpcOptions (a non-real number accepted is bad) and simulate_mpc (a result of the
    rows asked, finite; a start with a servo angle beyond the limit or a horizon beyond the
    memory budget that runs is bad). Horizons of at most 8 intervals and t_final <= 0.05 s:
    each run is a few ms of solves."""
    from hssv_casadi.control import mpc

    @cfg
    @given(partial_kwargs(MPC_OPTIONS))
    def t_options(kw):
        def check(obj):
            for k in MPC_NUMBERS:
                if k in kw and isinstance(kw[k], (str, bytes, bool, type(None), complex, list,
                                                  dict)):
                    return f"accepted {k}={kw[k]!r} ({type(kw[k]).__name__}) as a number"
            for k in ("cascade", "offset_free"):
                if k in kw and not isinstance(kw[k], (bool, np.bool_)):
                    return f"accepted {k}={kw[k]!r} as a flag"
            return None
        attempt("MpcOptions", lambda: mpc.MpcOptions(**kw), check)
    t_options()

    servo = st.floats(-1.2, 1.2)
    x0s = st.one_of(st.lists(st.floats(-0.1, 0.1), min_size=4, max_size=4),
                    st.tuples(st.floats(-0.1, 0.1), st.floats(-0.3, 0.3), st.just(0.0),
                              st.just(0.0), servo, servo, st.just(0.0), st.just(0.0),
                              st.just(0.0)).map(list),
                    weird_numbers, st.lists(weird_numbers, max_size=10))
    run_kw = {"t_final": MPC_T_FINAL,
              "dt": st.one_of(st.sampled_from([1e-4, 5e-4, 1e-3, 5e-3]), weird_numbers),
              "record_every": st.one_of(st.integers(1, 12), weird_numbers, st.just(10**19)),
              "x0": x0s,
              "bounds": st.one_of(st.just(None), st.just({"zz": 1}), st.just({"w": 0.05}),
                                  weird_numbers)}

    @cfg
    @given(partial_kwargs(run_kw), st.sampled_from(["rti", "fatrop", "ipopt"]),
           st.sampled_from(["limited", "ideal", "no_lag"]), st.integers(2, 8))
    def t_run(kw, solver, mode, horizon):
        params = hc.Params(actuators=hc.Actuators(mode=mode))

        def go():
            # a run still going after MPC_RUN_LIMIT_S asked for a horizon the run checks
            # should have refused (t_final = 1e6 ran for hours before): the timer raises
            # _TooLong, again every second in case a solver swallows it
            _arm()
            try:
                return mpc.simulate_mpc(params, mpc.MpcOptions(horizon=horizon, solver=solver),
                                        model=model, **{"t_final": 0.02, **kw})
            finally:
                _ALARM["armed"] = False   # inline: see the CLI cases
                _disarm()

        def check(res):
            if not finite_tree([res.states, res.signals, res.time]):
                return "non-finite values in a returned SimResult"
            x0 = kw.get("x0")
            if isinstance(x0, list) and len(x0) == 9 and \
                    max(abs(x0[4]), abs(x0[5])) > params.actuators.delta_max:
                return f"flew servo angles {x0[4:6]} beyond the limit"
            tf, dt = kw.get("t_final", 0.02), kw.get("dt", 1e-4)
            n = int(round(tf / dt)) // kw.get("record_every", 1) + 1
            if res.states.shape[0] != n:
                return f"{res.states.shape[0]} rows, expected {n}"
            return None
        attempt(f"simulate_mpc[{solver}]", go, check)
    t_run()

    @cfg
    @given(servo, servo, st.sampled_from(["rti", "fatrop", "ipopt"]),
           st.sampled_from(["limited", "ideal"]))
    def t_servo(dc, df, solver, mode):
        # only the servo angles of the start vary: a start beyond the limit must be refused
        params = hc.Params(actuators=hc.Actuators(mode=mode))
        x0 = [0.05, 0.0, 0.0, 0.0, dc, df, 0.0, 0.0, 0.0]

        def check(res):
            if max(abs(dc), abs(df)) > params.actuators.delta_max:
                return f"flew servo angles ({dc:.3g}, {df:.3g}) rad beyond the limit"
            return None if finite_tree([res.states]) else "non-finite states"
        attempt("simulate_mpc x0 servos",
                lambda: mpc.simulate_mpc(params, mpc.MpcOptions(horizon=4, solver=solver),
                                         model=model, x0=x0, t_final=0.01), check)
    t_servo()


MPC_RUN_LIMIT_S = 30.0


class _TooLong(Exception):
    """An MPC run of the fuzz went on beyond MPC_RUN_LIMIT_S (counted as bad)."""


_ALARM = {"armed": False}


def _too_long(signum, frame):
    if _ALARM["armed"]:
        raise _TooLong(f"still running after {MPC_RUN_LIMIT_S:g} s")


def _arm() -> None:
    """Raise _TooLong in this thread after MPC_RUN_LIMIT_S, then every second (a solver may
    swallow one) until :func:`_disarm`."""
    _ALARM["armed"] = True
    signal.signal(signal.SIGALRM, _too_long)
    signal.setitimer(signal.ITIMER_REAL, MPC_RUN_LIMIT_S, 1.0)


def _disarm() -> None:
    """Stop the timer; the caller has already set ``_ALARM["armed"] = False`` inline (CPython
    runs signal handlers at calls, so an alarm on the way in here would otherwise raise)."""
    _ALARM["armed"] = False
    signal.setitimer(signal.ITIMER_REAL, 0.0)


def run_sweep_samples(cfg, batch) -> None:
    """A sweep over boxes of (L, sigma): refused before writing anything exactly when one of
    its samples is not a valid vehicle; a sweep whose pre-check passes with an invalid sample
    (it would fail in a worker after chunks were written) is bad. Nothing is run: the check
    is Sweep.check_runs, what run_sweep calls before its first write."""

    from hssv_casadi.sweeps import Grid, LatinHypercube, Sweep
    from hssv_casadi.sweeps.editing import apply_sample

    base = hc.Params(actuators=hc.Actuators(mode="ideal"))

    @cfg
    @given(st.floats(1.0, 2.4), st.floats(0.0, 0.6), st.floats(0.02, 0.036),
           st.floats(0.0, 0.01), st.sampled_from(["grid", "lhs"]), st.integers(1, 5))
    def t_sweep(L, dL, s, ds, kind, n):
        ranges = {"vehicle.L": (L, L + dL + 1e-6), "vehicle.sigma": (s, s + ds + 1e-6)}
        samples = (Grid({k: list(np.linspace(*v, n)) for k, v in ranges.items()})
                   if kind == "grid" else LatinHypercube(ranges, n=n * n, seed=1))

        def go():
            sw = Sweep(base=base, samples=samples, t_final=0.01)
            sw.check_runs(batch)
            return sw

        def check(sw):
            x = np.zeros(9)
            for row in sw.sample_values():
                try:
                    apply_sample(base, x, sw.samples.names, row)
                except OWN as exc:
                    return f"passed the pre-check with an invalid sample {row.tolist()}: {exc}"
            return None
        attempt("sweep samples", go, check)
    t_sweep()


def run_mpc_interrupts() -> None:
    """Ctrl-C of a long MPC run, once a solver, in a child process: exit 130 with the
    interrupt seen, within 1 s of SIGINT ("ran"); anything else is bad (the run going on, an
    exit 0, a failed solve counted instead)."""
    import os
    import signal as sg
    import subprocess

    code = """
import sys, hssv_casadi as hc
from hssv_casadi.control import mpc
print("started", flush=True)
try:
    r = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(solver=sys.argv[1], horizon=10),
                         t_final=60.0, record_every=100)
    print("finished", r.extra["mpc"]["failed_solves"], flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
"""
    for solver in ("rti",) if SMOKE else ("rti", "fatrop", "ipopt"):
        proc = subprocess.Popen([sys.executable, "-c", code, solver], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True, env=os.environ,
                                preexec_fn=lambda: sg.signal(sg.SIGINT, sg.SIG_DFL))
        seen = [math.inf]

        def watch():   # the child's next line after SIGINT: "interrupted" (or "finished")
            line = proc.stdout.readline()
            if line.strip() == "interrupted":
                seen[0] = time.perf_counter()
        try:
            proc.stdout.readline()
            time.sleep(2.0)
            t = time.perf_counter()
            proc.send_signal(sg.SIGINT)
            reader = threading.Thread(target=watch, daemon=True)
            reader.start()
            reader.join(60)
            proc.wait(timeout=60)
            took, out = time.perf_counter() - t, ""
            seen_s = seen[0] - t
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            took = seen_s = math.inf
        MPC_INTERRUPT_S[solver] = {"interrupt_seen_s": seen_s, "exit_s": took}
        entry = "mpc Ctrl-C"
        if proc.returncode == 130 and seen_s <= 1.0:
            record(entry, "ran")
        else:
            record(entry, "bad", f"{solver}: exit {proc.returncode}, the interrupt seen after "
                                 f"{seen_s:.2f} s, exit after {took:.2f} s")


MPC_INTERRUPT_S: dict[str, dict] = {}


def _left_behind(argv) -> str | None:
    """The --out of a refused "must-refuse" case if it exists (a refusal writes nothing)."""
    from pathlib import Path
    if "--out" in argv[:-1]:
        out = Path(argv[argv.index("--out") + 1])
        if "must-refuse" in out.name and out.exists():
            return str(out)
    return None


def _file_cases() -> list[list[str]]:
    """CLI cases of the issue that need files: malformed gain files, TOML with wrong types or
    tables as scalars, --out naming a file or a folder, --workers 0, settling = "no". A file
    or folder name with "must-refuse" in it marks a case that must not exit 0."""
    import tempfile
    from pathlib import Path

    d = Path(tempfile.mkdtemp(prefix="hssv-fuzz-"))
    import atexit
    import shutil
    atexit.register(shutil.rmtree, d, True)
    (d / "must-refuse-not-json.json").write_text("{K: [1, 2]")
    (d / "must-refuse-ragged.json").write_text('{"K": [[1, 2, 3, 4], [1, 2]]}')
    (d / "must-refuse-strings.json").write_text('{"K": [["a", 0, 0, 0], [0, 0, 0, 0]]}')
    (d / "must-refuse-nokey.json").write_text('{"gain": [[0, 0, 0, 0], [0, 0, 0, 0]]}')
    (d / "a-file").write_text("x")
    base = ('[sweep]\nstudy = "custom"\nt_final = 0.01\ndt = 1e-3\nworkers = 1\n'
            '[controller]\nkind = "open_loop"\n[samples]\nkind = "grid"\n'
            '[samples.parameters]\n"vehicle.V" = {values = [70.0, 80.0]}\n')
    tomls = {
        "must-refuse-settling.toml": base.replace('workers = 1', 'workers = 1\nsettling = "no"'),
        "must-refuse-types.toml": base.replace('t_final = 0.01', 't_final = "long"'),
        "must-refuse-scalar-table.toml": ('controller = 3\n'
                                          + base.replace('[controller]\nkind = "open_loop"\n', '')),
        "must-refuse-base-scalar.toml": 'base = "fast"\n' + base,
        "must-refuse-samples-scalar.toml": base.replace('"vehicle.V" = {values = [70.0, 80.0]}',
                                                        '"vehicle.V" = 5'),
        "must-refuse-x0.toml": base.replace('workers = 1', 'workers = 1\nx0 = "zero"'),
        "must-refuse-K.toml": base.replace('kind = "open_loop"', 'kind = "gain"\nK = 3'),
        "must-refuse-base.toml": base + '[base]\n"vehicle.V" = "fast"\n',
        "ok.toml": base,
    }
    tomls["must-refuse-values-and-range.toml"] = base.replace(
        '"vehicle.V" = {values = [70.0, 80.0]}', '"vehicle.V" = {values = [70.0], low = 60.0, '
                                                  'high = 80.0, n = 2}')
    tomls["must-refuse-chunk-float.toml"] = base.replace("workers = 1",
                                                         "workers = 1\nchunk_size = 2.0")
    # issue 20's scenario classes: a bool is no horizon and no angle limit
    scen = 'name = "s"\ncontroller = "lqr-rate"\n'
    (d / "must-refuse-t-final-true.toml").write_text(scen + "t_final = true\n")
    (d / "must-refuse-delta-max-true.toml").write_text(
        scen + "t_final = 0.01\n[actuators]\ndelta_max_deg = true\n")
    (d / "must-refuse-x0-string.toml").write_text(scen + 't_final = 0.01\nx0 = [0.1, 0, 0, "0"]\n')
    (d / "must-refuse-bool-gain.json").write_text('{"K": [[true, 0, 0, 0], [0, 0, 0, 0]]}')
    (d / "must-refuse-typo-gain.json").write_text('{"K": [[0, 0, 0, 0], [0, 0, 0, 0]], '
                                                  '"delta_f": [0.1, 0]}')
    (d / "must-refuse-run").mkdir()             # an old-format run folder (no hashes)
    (d / "must-refuse-run" / "summary.json").write_text(
        '{"provenance": {"format": "hssv_casadi run 1"}}')
    for name, text in tomls.items():
        (d / name).write_text(text)
    out = str(d / "out")
    cases = [["simulate", "--gain-file", str(d / n)] for n in
             ("must-refuse-not-json.json", "must-refuse-ragged.json",
              "must-refuse-strings.json", "must-refuse-nokey.json",
              "must-refuse-bool-gain.json", "must-refuse-typo-gain.json")]
    cases += [["simulate", "--scenario", str(d / n)] for n in
              ("must-refuse-t-final-true.toml", "must-refuse-delta-max-true.toml",
               "must-refuse-x0-string.toml")]
    cases += [["plot", str(d / "must-refuse-run"), "--out", str(d / "must-refuse.png")]]
    cases += [["simulate", "--gain", '[[1, 2, 3, 4], [1, 2, 3, "x"]]'],
              ["simulate", "--gain", "[[1e400, 0, 0, 0], [0, 0, 0, 0]]"],
              ["simulate", "--t-final", "0.01", "--out", str(d / "a-file" / "must-refuse")],
              ["simulate", "--t-final", "0.01", "--out", str(d / "a-file")],
              ["simulate", "--t-final", "0.01", "--speed", "1e308"],
              ["design", "--seed", "-1"], ["roa", "--seed", "-1"],
              # the quartic certificate's options: refused before any work
              ["roa", "--limits", "--sos", "--sos-iterations", "21", "--controller", "pp-slow",
               "--samples", "0", "--grid", "0", "--out", str(d / "must-refuse-sos21")],
              ["roa", "--sos-iterations", "1", "--out", str(d / "must-refuse-sos-no-limits")],
              ["roa", "--limits", "--sos-iterations", "1", "--controller", "pp-slow",
               "--out", str(d / "must-refuse-sos-iterations-alone")],
              ["design", "--saturation", "--certificate", "sos", "--objective", "axes",
               "--out", str(d / "must-refuse-sos-axes.json")]]
    cases += [["sweep", str(d / n), "--out", out + n, "--no-progress"] for n in tomls
              if n.startswith("must-refuse")]
    cases += [["sweep", str(d / "ok.toml"), "--out", str(d / "must-refuse-w0"), "--workers", "0",
               "--no-progress"],
              ["sweep", str(d / "ok.toml"), "--out", str(d / "a-file"), "--no-progress"],
              ["sweep", str(d / "ok.toml"), "--out", str(d / "must-refuse-dask"), "--dask",
               "tcp://127.0.0.1:9", "--no-progress"],
              ["sweep", str(d / "ok.toml"), "--out", str(d / "ok-run"), "--no-progress"]]
    # the MPC as a first-class run (issue 20)
    (d / "K.json").write_text('{"K": [[1, 2, 3, 4], [0, 0, 0, 0]]}')
    mpc = ["simulate", "--controller", "mpc", "--mpc-horizon", "5"]
    cases += [mpc + ["--t-final", "1e6", "--out", str(d / "must-refuse-mpc-horizon")],
              mpc + ["--gain-file", str(d / "K.json"), "--t-final", "0.01",
                     "--out", str(d / "must-refuse-mpc-gain")],
              ["simulate", "--controller", "mpc-cascade", "--gain", "[[1,2,3,4],[0,0,0,0]]",
               "--t-final", "0.01", "--out", str(d / "must-refuse-cascade-gain")],
              mpc + ["--t-final", "0.01", "--record-every", "3",
                     "--out", str(d / "must-refuse-mpc-record")],
              mpc + ["--t-final", "0.01", "--mpc-period", "0.0051",
                     "--out", str(d / "must-refuse-mpc-period")],
              mpc + ["--t-final", "0.01", "--actuators", "no_lag",
                     "--out", str(d / "must-refuse-mpc-nolag")],
              mpc + ["--t-final", "0.01", "--mpc-solver", "ipopt"],
              ["design", "--starts", "100000000", "--out", str(d / "must-refuse-starts.json")],
              ["design", "--robustness", "--samples", "1000000000",
               "--out", str(d / "must-refuse-samples.json")]]
    corner = base.replace('"vehicle.V" = {values = [70.0, 80.0]}',
                          '"vehicle.L" = {values = [1.8, 2.1]}\n'
                          '"vehicle.sigma" = {values = [0.03, 0.034]}').replace(
        'workers = 1', 'workers = 1\nchunk_size = 1')
    (d / "corner.toml").write_text(corner)
    mpc_servo = base.replace('kind = "open_loop"', 'kind = "mpc"').replace(
        'workers = 1', 'workers = 1\nchunk_size = 1').replace(
        '"vehicle.V" = {values = [70.0, 80.0]}', '"x0.delta_c" = {values = [0.0, 1.0]}').replace(
        "dt = 1e-3", "dt = 1e-4")
    (d / "mpc-servo.toml").write_text(mpc_servo)
    huge = base.replace('"vehicle.V" = {values = [70.0, 80.0]}',
                        '"x0.z" = {low = -1.0, high = 1.0, n = 100000}\n'
                        '"x0.w" = {low = -1.0, high = 1.0, n = 100000}')
    (d / "huge.toml").write_text(huge)
    cases += [["sweep", str(d / n), "--out", str(d / f"must-refuse-{n}"), "--no-progress"]
              for n in ("corner.toml", "mpc-servo.toml", "huge.toml")]
    return cases


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--examples", type=int, default=300, help="inputs per entry point")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the counts here")
    ap.add_argument("--smoke", action="store_true",
                    help="one input an entry point, a few fixed cases, one solver's Ctrl-C: the "
                         "harness exercised (the test suite runs this), nothing counted")
    ap.add_argument("--files-only", action="store_true",
                    help="only the readers of files (run folders, gain files, TOML, manifests)")
    a = ap.parse_args()
    global SMOKE
    if a.smoke:
        SMOKE, a.examples = True, 1
    np.random.seed(a.seed)
    if a.files_only:
        run_files(settings(max_examples=a.examples, deadline=None, database=None,
                           derandomize=True, suppress_health_check=list(HealthCheck)),
                  hc.load_compiled())
    else:
        run(a.examples, a.seed)
    total = Counter()
    print(f"{'entry point':14s} {'inputs':>7s} {'refused':>8s} {'ran':>6s} {'bad':>5s}")
    for entry, c in COUNTS.items():
        n = sum(c.values())
        total.update(c)
        print(f"{entry:14s} {n:7d} {c['refused']:8d} {c['ran']:6d} {c['bad']:5d}")
    print(f"{'all':14s} {sum(total.values()):7d} {total['refused']:8d} {total['ran']:6d} {total['bad']:5d}")
    if MPC_INTERRUPT_S:
        print("MPC Ctrl-C, SIGINT to the KeyboardInterrupt handled / to the exit: " +
              ", ".join(f"{k} {v['interrupt_seen_s']:.3f} / {v['exit_s']:.3f} s"
                        for k, v in MPC_INTERRUPT_S.items()))
    for entry, ex in EXAMPLES.items():
        print(f"\n{entry}: {len(ex)} distinct bad outcomes")
        for k in list(ex)[:12]:
            print("   ", k)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"counts": {k: dict(v) for k, v in COUNTS.items()},
                       "mpc_interrupt_s": MPC_INTERRUPT_S,
                       "bad_examples": {k: list(v) for k, v in EXAMPLES.items()}}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
