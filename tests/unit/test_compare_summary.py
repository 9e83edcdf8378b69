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
