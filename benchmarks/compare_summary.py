"""Compare two `make reproduce` summary.json files key by key.

    python benchmarks/compare_summary.py BEFORE/summary.json AFTER/summary.json

Every leaf (a number, string, bool or null, addressed by its path of keys and list indices) is
compared exactly: the runs are deterministic (seeded samples, fixed-step RK4 in the same
compiled code), so a refactoring that keeps behaviour keeps every number bitwise. A path
present in one file only is a difference too.

Excluded, because they are wall-clock measurements of this machine and not results:
``roa.seconds.analysis`` and ``roa.seconds.simulation`` (every path with a key named
``seconds``: the ROA study's wall time of its analysis and of its simulation checks). Nothing
else in summary.json is timing: ``*_time_s``/``settling_time_s``/``diverged_at_s`` are
simulated times, results like any other.

Exit status: 0 identical, 1 different, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: Keys whose whole subtree is wall-clock timing (see the module docstring).
EXCLUDED_KEYS = ("seconds",)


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
        if any(k in excluded for k in p if isinstance(k, str)):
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
    print(f"{compared} keys compared, {skipped} excluded ({', '.join(EXCLUDED_KEYS)}: "
          f"wall-clock), {len(diffs)} differences: {'identical' if not diffs else 'DIFFERENT'}")
    return 0 if not diffs else 1


if __name__ == "__main__":
    raise SystemExit(main())
