"""benchmarks/compare_summary.py: the before/after check of `make reproduce` can fail."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "compare_summary", Path(__file__).resolve().parents[2] / "benchmarks" / "compare_summary.py")
cs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cs)


def test_identical_apart_from_wall_clock():
    a = {"x": [1.0, {"y": None}], "roa": {"seconds": {"analysis": 1.0}, "n": 3}}
    b = {"x": [1.0, {"y": None}], "roa": {"seconds": {"analysis": 2.5}, "n": 3}}
    assert cs.compare(a, b) == (3, 1, [])


def test_every_kind_of_difference_is_reported():
    a = {"x": [1.0, 2.0], "s": "a", "only_before": 1, "t": 1}
    b = {"x": [1.0, 2.0000000000000004], "s": "b", "only_after": 1, "t": 1.0}
    _, _, diffs = cs.compare(a, b)
    assert len(diffs) == 5 and any("only in before" in d for d in diffs) \
        and any("only in after" in d for d in diffs) and any(d.startswith("t:") for d in diffs)


def test_wall_clock_leaves_are_named_not_guessed():
    assert cs.is_timing(("headline", "mpc_ideal", "mpc", "solve_time_ms", "p50"))
    assert cs.is_timing(("saturation", "designs", 0, "timing_s", "lmi"))
    assert cs.is_timing(("envelope", "work_precision", "compiled RK4", 3, 1))
    assert not cs.is_timing(("envelope", "work_precision", "compiled RK4", 3, 0))   # the error
    assert not cs.is_timing(("headline", "pp_limited", "diverged_at_s"))
    assert not cs.is_timing(("headline", "pp_limited", "delta_f", "time_at_rate_limit_s"))
