"""``hssv plot DIR [DIR ...]``: saved runs (``hssv simulate --out DIR``) side by side."""

from __future__ import annotations

from ..jobs.plot_job import plot_saved_runs
from .commands import help_of


def register(subparsers) -> None:
    """Add ``hssv plot`` to the ``hssv`` command."""
    p = subparsers.add_parser("plot", help=help_of("plot"))
    p.add_argument("runs", nargs="+", metavar="DIR", help="run folders")
    p.add_argument("--out", default="runs.png", help="the PNG to write")
    p.add_argument("--title", default="Saved runs", help="figure title")
    p.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    """``hssv plot``: draw saved run folders side by side into one PNG.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv plot``.

    Returns
    -------
    int
        0.
    """
    saved = plot_saved_runs(args.runs, args.out, args.title)
    print(f"wrote {args.out} ({len(saved)} run{'s' if len(saved) > 1 else ''})")
    return 0


__all__ = ["register", "cmd_plot"]
