"""``hssv reproduce``: the paper's report (a module of its own: the report pulls in every study,
which no other command needs at its start)."""

from __future__ import annotations

from ..report import reproduce
from ..reproduction.sizes import SIZES
from .commands import help_of


def cmd_reproduce(args) -> int:
    """``hssv reproduce``: the paper report into ``--out``, at ``--size``.

    Calls :func:`hssv_casadi.report.reproduce` and prints a line naming the files written.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv reproduce``.

    Returns
    -------
    int
        0.
    """
    folder = reproduce(args.out, size=SIZES[args.size]).parent
    files = [f for f in ("report.md", "report.html", "summary.json", "report_data.npz")
             if (folder / f).is_file()]
    n_png = len(list(folder.glob("*.png")))
    print(f"wrote {folder}: {', '.join(files)}, {n_png} figures"
          + (", sweeps/" if (folder / "sweeps").is_dir() else ""))
    return 0


def register(sub) -> None:
    """Add ``reproduce``."""
    r = sub.add_parser("reproduce", help=help_of("reproduce"))
    r.add_argument("--out", default="results", help="folder for report.md, summary.json, "
                                                     "the figures and the sweeps")
    r.add_argument("--size", choices=sorted(SIZES), default="full",
                   help="full: the report's studies; quick: the same code on a few cases and "
                        "samples (minutes), its numbers not the report's")
    r.set_defaults(func=cmd_reproduce)


__all__ = ["register", "cmd_reproduce"]
