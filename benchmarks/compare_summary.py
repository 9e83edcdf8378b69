"""Compare two `make reproduce` summary.json files key by key.

    python benchmarks/compare_summary.py BEFORE/summary.json AFTER/summary.json

Every leaf (a number, string, bool or null, addressed by its path of keys and list indices) is
compared exactly: the runs are deterministic (seeded samples, fixed-step RK4 in the same
compiled code), so a refactoring that keeps behaviour keeps every number bitwise. A path
present in one file only is a difference too.

Excluded, because they are wall-clock measurements of this machine and not results: every
path with a key named ``seconds`` (the ROA study's analysis and simulation checks),
``timing``, ``timing_s`` or ``elapsed_s`` (the MPC's, the certificates' and the saturation
study's wall times), a key starting with
``solve_time`` or ``deadline_miss`` (the MPC's solves against its period) or ending in
``_ms_median_over_runs``/``_ms_max_over_runs``/``_solve_ms``, and the time of each work-precision point (the
second entry of each ``work_precision`` pair: [error, seconds]). ``*_time_s``,
``settling_time_s`` and ``diverged_at_s`` are simulated times, results like any other.

Exit status: 0 identical, 1 different, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: Keys whose whole subtree is wall-clock timing (see the module docstring).
EXCLUDED_KEYS = ("seconds", "timing", "timing_s", "elapsed_s")
#: Key prefixes and suffixes of wall-clock leaves (see the module docstring).
EXCLUDED_PREFIXES = ("solve_time", "deadline_miss")
EXCLUDED_SUFFIXES = ("_ms_median_over_runs", "_ms_max_over_runs", "_solve_ms")


def is_timing(path: tuple, excluded=EXCLUDED_KEYS) -> bool:
    """Is the leaf at ``path`` a wall-clock measurement (see the module docstring)?"""
    keys = [k for k in path if isinstance(k, str)]
    if any(k in excluded for k in keys):
        return True
    if any(k.startswith(EXCLUDED_PREFIXES) or k.endswith(EXCLUDED_SUFFIXES) for k in keys):
        return True
    return "work_precision" in keys and len(path) >= 2 and path[-1] == 1 \
        and isinstance(path[-2], int)


def leaves(obj, path=()) -> dict[tuple, object]:
    """{path: leaf value} of a parsed JSON document."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(leaves(v, path + (str(k),)))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(leaves(v, path + (i,)))
        return out
    return {path: obj}


def compare(a: dict, b: dict, excluded=EXCLUDED_KEYS) -> tuple[int, int, list[str]]:
    """(leaves compared, leaves excluded, differences as text)."""
    la, lb = leaves(a), leaves(b)
    keys = sorted(set(la) | set(lb), key=lambda p: [str(x) for x in p])
    compared, skipped, diffs = 0, 0, []
    for p in keys:
        if is_timing(p, excluded):
            skipped += 1
            continue
        name = ".".join(str(x) for x in p)
        if p not in la or p not in lb:
            diffs.append(f"{name}: only in {'after' if p not in la else 'before'}")
            continue
        compared += 1
        va, vb = la[p], lb[p]
        if type(va) is not type(vb) or va != vb:
            diffs.append(f"{name}: {va!r} != {vb!r}")
    return compared, skipped, diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    args = ap.parse_args(argv)
    try:
        a, b = (json.loads(Path(f).read_text()) for f in (args.before, args.after))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"compare_summary: error: {exc}", file=sys.stderr)
        return 2
    compared, skipped, diffs = compare(a, b)
    for d in diffs:
        print(d)
    print(f"{compared} keys compared, {skipped} excluded (wall-clock timings), {len(diffs)} "
          f"differences: {'identical' if not diffs else 'DIFFERENT'}")
    return 0 if not diffs else 1


if __name__ == "__main__":
    raise SystemExit(main())
