"""``hssv sweep CONFIG.toml --out DIR``: a sweep from a TOML file (the format:
:mod:`hssv_casadi.studies.configs`)."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

from ..errors import ParameterError
from ..files import atomic_write_json, atomic_write_text, jsonable
from ..plots import save
from ..report.sweeps import mc_figure, mc_markdown, roa_figure
from ..studies import run_sweep
from ..studies.configs import CONTROLLER_KINDS, load_config
from ..studies.export import export_csv, export_npz
from ..studies.monte_carlo import mc_summary
from ..studies.roa_maps import roa_summary
from .common import note, note_ignored, positive_int


def cmd_sweep(args) -> int:
    with warnings.catch_warnings(record=True) as caught:  # a gain file's operating point
        warnings.simplefilter("always")
        study, sweep, workers = load_config(args.config, args.controller)
    for w in caught:
        note(str(w.message))
    if args.dask:
        note_ignored(args, ("workers",), "--dask runs the chunks on the cluster's workers")
    elif args.workers is not None:
        workers = args.workers
    executor, client = None, None
    if args.dask:
        client = _dask_client(args.dask)
        executor = client.get_executor()
    try:
        res = run_sweep(sweep, args.out, executor=executor, workers=workers,
                        progress=None if not args.no_progress else False)
    finally:
        if client is not None:
            client.close()
    out = Path(args.out)
    export_npz(res, out / "results.npz")
    export_csv(res, out / "results.csv")
    written = ["chunks/", "results.npz", "results.csv"]
    summary: dict = {"study": study, "n": len(res), "names": list(res.names)}
    lines = []
    if study == "roa":
        summary.update(roa_summary(res))
        save(roa_figure(res, title=f"Empirical ROA, {Path(args.config).stem}"),
             out / "roa.png")
        written.append("roa.png")
        lines.append(f"{len(res)} runs: {100 * summary['fraction_attracted']:.1f} % attracted, "
                     f"{100 * summary['fraction_diverged']:.1f} % diverged")
        if "attracted_text" in summary:
            lines.append(summary["attracted_text"])
    elif study == "monte_carlo":
        summary.update(mc_summary(res))
        atomic_write_text(out / "monte_carlo.md", mc_markdown({"this run": summary}))
        save(mc_figure(res), out / "monte_carlo.png")
        written += ["monte_carlo.md", "monte_carlo.png"]
        lines.append(f"{len(res)} runs: {100 * summary['fraction_diverged']:.1f} % diverged, "
                     f"{100 * summary['fraction_saturating']:.1f} % ask beyond a servo limit")
    else:
        summary["fraction_diverged"] = float(res.columns["diverged"].mean())
        lines.append(f"{len(res)} runs: {100 * summary['fraction_diverged']:.1f} % diverged")
    atomic_write_json(out / "summary.json", summary)
    written.append("summary.json")
    lines.append(f"wrote {out}: {', '.join(written)}")
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    for line in lines:  # with --json the numbers go to stdout, these lines to stderr
        print(line, file=sys.stderr if args.json else sys.stdout)
    return 0


#: Seconds to reach a Dask scheduler before the sweep is refused (fail fast, not after 30 s).
DASK_CONNECT_TIMEOUT_S = 5


def _dask_client(address: str):
    try:
        from dask.distributed import Client  # optional: the dask extra, only for --dask
    except ImportError:
        raise ParameterError("--dask", address, "an installed dask extra "
                             "(pip install 'hssv_casadi[dask]')") from None
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ParameterError("--dask", address, f"the address of a reachable Dask scheduler "
                             f"(tcp://host:port): {_first_line(exc)}") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def register(subparsers) -> None:
    s = subparsers.add_parser("sweep", help="run a sweep (ROA map, Monte Carlo, custom) from "
                                            "a TOML file")
    s.add_argument("config", help="TOML file (examples in sweeps/)")
    s.add_argument("--out", required=True, help="folder: chunks/, results.npz, results.csv, "
                                                "summary.json, figures; re-run to resume")
    s.add_argument("--controller", choices=tuple(CONTROLLER_KINDS), metavar="KIND",
                   help="replace the file's [controller] kind (one of "
                        f"{', '.join(CONTROLLER_KINDS)}; the table's other keys still apply)")
    s.add_argument("--workers", type=positive_int,
                   help="local worker processes (overrides the file)")
    s.add_argument("--dask", metavar="ADDRESS", help="run the chunks on the Dask scheduler at "
                                                     "ADDRESS (tcp://host:8786)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true", help="print the summary as JSON (the "
                                                       "summary lines then go to stderr)")
    s.set_defaults(func=cmd_sweep)
