"""``hssv plot DIR [DIR ...]``: saved runs (``hssv simulate --out DIR``) side by side."""

from __future__ import annotations

from pathlib import Path

from ..plots import save
from ..run_plots import runs_figure
from ..runtime.runs import load_run


def register(subparsers) -> None:
    p = subparsers.add_parser("plot", help="draw saved runs (folders of `hssv simulate "
                                           "--out`) side by side into a PNG")
    p.add_argument("runs", nargs="+", metavar="DIR", help="run folders")
    p.add_argument("--out", default="runs.png", help="the PNG to write")
    p.add_argument("--title", default="Saved runs", help="figure title")
    p.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    saved = [load_run(d) for d in args.runs]
    save(runs_figure(saved, args.title), Path(args.out))
    print(f"wrote {args.out} ({len(saved)} run{'s' if len(saved) > 1 else ''})")
    return 0


__all__ = ["register", "cmd_plot"]
