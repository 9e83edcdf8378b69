"""``hssv sweep CONFIG.toml --out DIR``: a sweep from a TOML file (the format:
:mod:`hssv_casadi.studies.configs`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..files import atomic_write_json, atomic_write_npz, atomic_write_text, jsonable
from ..plots import save
from ..report.sweeps import mc_figure, mc_markdown, roa_figure
from ..studies import run_sweep
from ..studies.configs import load_config
from ..studies.monte_carlo import mc_summary
from ..studies.roa_maps import reference_final_state, roa_summary


def cmd_sweep(args) -> int:
    study, sweep, workers = load_config(args.config)
    if args.workers is not None:
        workers = args.workers
    executor, client = None, None
    if args.dask:
        from dask.distributed import Client  # optional: the dask extra, only for --dask

        client = Client(args.dask)
        executor = client.get_executor()
    try:
        res = run_sweep(sweep, args.out, executor=executor, workers=workers,
                        progress=None if not args.no_progress else False)
    finally:
        if client is not None:
            client.close()
    out = Path(args.out)
    atomic_write_npz(out / "results.npz", names=np.array(res.names), values=res.values,
                     x0=res.x0, x_final=res.x_final, raw=res.raw,
                     **{f"col_{k}": v for k, v in res.columns.items()})
    summary: dict = {"study": study, "n": len(res), "names": list(res.names)}
    if study == "roa":
        x_ref = reference_final_state(sweep)
        summary.update(roa_summary(res, x_ref))
        save(roa_figure(res, x_ref, title=f"Empirical ROA, {Path(args.config).stem}"),
             out / "roa.png")
    elif study == "monte_carlo":
        summary.update(mc_summary(res))
        atomic_write_text(out / "monte_carlo.md", mc_markdown({"this run": summary}))
        save(mc_figure(res), out / "monte_carlo.png")
    else:
        summary["fraction_diverged"] = float(res.columns["diverged"].mean())
    atomic_write_json(out / "summary.json", summary)
    print(json.dumps(jsonable(summary), indent=2), file=sys.stdout)
    return 0


def register(subparsers) -> None:
    s = subparsers.add_parser("sweep", help="run a sweep (ROA map, Monte Carlo, custom) from "
                                            "a TOML file")
    s.add_argument("config", help="TOML file (examples in sweeps/)")
    s.add_argument("--out", required=True, help="folder: chunks/, results.npz, summary.json, "
                                                "figures; re-run to resume")
    s.add_argument("--workers", type=int, help="local worker processes (overrides the file)")
    s.add_argument("--dask", metavar="ADDRESS", help="run the chunks on the Dask scheduler at "
                                                     "ADDRESS (tcp://host:8786)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)
