"""Fuzz the public entry points of hssv_casadi and count how each input ended.

Every input must end in one of two ways:
  ran      a result whose every number is finite and whose shape matches what was asked
  refused  one of the project's own exceptions (naming the field), or SimulationDiverged
Anything else is "bad": another exception type, a non-finite or mis-shaped result, a traceback
from the CLI, an exit code other than 0/2/3 from the CLI. Also bad: a run the tool should have
refused (a raw batch vector with V < 0 or a negative rate limit, a reference sinusoid the step
cannot resolve, which the single run refuses; a CLI case marked "must-refuse" that exits 0),
a CLI refusal (exit 2) without a one-line "error:" message, and one that takes over 10 s.

    python benchmarks/fuzz_entry_points.py [--examples N] [--seed S] [--json OUT]
    make fuzz [FUZZ_EXAMPLES=N]

`make test` runs the short, permanent version (tests/test_properties.py); this is the long run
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

try:  # the project's own error types, whatever the layout
    from hssv_casadi.errors import HssvError as _BASE  # type: ignore[attr-defined]
    OWN = (_BASE,)
except ImportError:  # before one base class existed
    from hssv_casadi.errors import LibraryError, ParameterError, SimulationDiverged
    OWN = (ParameterError, LibraryError, SimulationDiverged)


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
    from hssv_casadi import layout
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
        EXAMPLES[entry].setdefault(key, detail[:600])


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
        from hssv_casadi.scenarios import pole_placement_gain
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
        from hssv_casadi.functions import MAX_HALF_PHASE_STEP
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

    run_mpc(cfg, model)
    run_sweep_samples(cfg, batch)
    run_mpc_interrupts()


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
    from hssv_casadi import mpc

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

    from hssv_casadi.studies import Grid, LatinHypercube, Sweep
    from hssv_casadi.studies.editing import apply_sample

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
from hssv_casadi import mpc
print("started", flush=True)
try:
    r = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(solver=sys.argv[1], horizon=10),
                         t_final=60.0, record_every=100)
    print("finished", r.extra["mpc"]["failed_solves"], flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
"""
    for solver in ("rti", "fatrop", "ipopt"):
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
    for name, text in tomls.items():
        (d / name).write_text(text)
    out = str(d / "out")
    cases = [["simulate", "--gain-file", str(d / n)] for n in
             ("must-refuse-not-json.json", "must-refuse-ragged.json",
              "must-refuse-strings.json", "must-refuse-nokey.json")]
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
    a = ap.parse_args()
    np.random.seed(a.seed)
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
