"""``hssv sweep CONFIG.toml --out DIR``: a sweep from a TOML file (the format:
:mod:`hssv_casadi.sweeps.sweep_files`)."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

from ..base.errors import ParameterError
from ..base.files import jsonable
from ..jobs.sweep_job import sweep_and_write
from ..sweeps.sweep_files import CONTROLLER_KINDS, load_config
from .common import add_sensor_arguments, note, note_ignored, positive_int, sensors_spec


def _config(args):
    """(study, Sweep, workers) of the TOML file and --controller, --workers, --dask; a gain
    file's operating-point warning becomes a note."""
    with warnings.catch_warnings(record=True) as caught:  # a gain file's operating point
        warnings.simplefilter("always")
        study, sweep, workers = load_config(args.config, args.controller,
                                            sensors=sensors_spec(args))
    for w in caught:
        note(str(w.message))
    if args.dask:
        note_ignored(args, ("workers",), "--dask runs the chunks on the cluster's workers")
    elif args.workers is not None:
        workers = args.workers
    return study, sweep, workers


def cmd_sweep(args) -> int:
    """``hssv sweep``: run the sweep of a TOML file, export it and print its summary.

    Locally or on ``--dask``; the summary as lines, or JSON with ``--json``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv sweep``.

    Returns
    -------
    int
        0.
    """
    study, sweep, workers = _config(args)
    client = _dask_client(args.dask) if args.dask else None
    try:
        run = sweep_and_write(study, sweep, args.out, title=Path(args.config).stem,
                              executor=client.get_executor() if client is not None else None,
                              workers=workers, progress=None if not args.no_progress else False)
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps(jsonable(run.summary), indent=2))
    for line in run.lines:  # with --json the numbers go to stdout, these lines to stderr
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
    """Add ``hssv sweep`` to the ``hssv`` command."""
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
    add_sensor_arguments(s)
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true", help="print the summary as JSON (the "
                                                       "summary lines then go to stderr)")
    s.set_defaults(func=cmd_sweep)
