"""The shipped sweeps of ``make reproduce``: for each controller an empirical ROA map over
(z0, w0) and a +-10 % Monte Carlo, run into a folder and returned as data
(:class:`ShippedStudies`); :mod:`hssv_casadi.report.sweeps_section` renders them."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control import controllers
from ..control.controllers import pole_placement_gain
from ..model.params import Actuators, Params
from ..runtime.batch import load_batch
from ..sweeps.collect import SweepResult
from ..studies.monte_carlo import mc_failures, mc_summary, monte_carlo_sweep
from ..studies.roa_maps import reference_final_state, roa_sweep, roa_summary
from ..sweeps.sweep import run_sweep


def default_controllers() -> dict[str, Params]:
    """The controllers of the shipped studies: pole placement (the robust design of the
    paper's poles) with ideal and with limited servos, and the default LADRC with limited
    servos."""
    K = pole_placement_gain()
    out = {f"pole placement, {m} servos": Params(K=K, actuators=Actuators(mode=m))
           for m in ("ideal", "limited")}
    out["LADRC (default), limited servos"] = controllers.ladrc().params(
        Params(actuators=Actuators(mode="limited")))
    return out


@dataclass(frozen=True)
class ControllerStudies:
    """One controller's map and Monte Carlo: the results and their summaries."""

    name: str
    slug: str                   # the folder and figure stem: roa_<slug>, mc_<slug>
    params: Params
    roa: SweepResult
    x_ref: np.ndarray           # the steady state the map's runs must reach
    roa_summary: dict
    mc: SweepResult
    mc_summary: dict
    mc_failures: list


@dataclass(frozen=True)
class ShippedStudies:
    """Every controller's studies, in order, and the settings they ran with."""

    studies: tuple
    n_mc: int
    grid: int


def discard_stale_sweeps(folder: Path) -> None:
    """Remove the sweep folders (those holding ``sweep.json``) of an earlier run in
    ``folder``: the shipped studies regenerate every number, and run_sweep rightly refuses to
    mix another build's or another plan's chunks with this run's. Other files are kept."""
    if folder.is_dir():
        for sub in folder.iterdir():
            if sub.is_dir() and (sub / "sweep.json").is_file():
                shutil.rmtree(sub)


#: The shipped studies' Monte Carlo plants and ROA-map points per axis.
SHIPPED_MC = 1000
SHIPPED_GRID = 41


def run_shipped_studies(out, controllers: dict[str, Params] | None = None, *,
                        n_mc: int = SHIPPED_MC, grid: int = SHIPPED_GRID, workers: int = 1, threads: int = 2,
                        seed: int = 20221, library_dir=None,
                        fresh: bool = False) -> ShippedStudies:
    """Run the shipped studies into ``out`` (resumable; ``fresh``: start every sweep folder
    afresh) for each controller, on the batch library of ``library_dir`` (default: the built
    one).

    ROA maps over (z0, w0), the other states at zero, on +-0.5 m x +-3 m/s for ideal servos and
    +-5 cm x +-0.5 m/s otherwise (the limited loop's region is small); the Monte Carlo perturbs
    :data:`~hssv_casadi.studies.monte_carlo.MC_PARAMETERS` by +-10 % (Latin hypercube),
    z0 = 5 cm.
    """
    out = Path(out)
    if fresh:
        discard_stale_sweeps(out)
    controllers = controllers or default_controllers()
    model = load_batch(library_dir)
    done = []
    for i, (name, params) in enumerate(controllers.items()):
        slug = f"c{i}"
        wide = params.actuators.mode != "limited"
        zr, wr = (0.5, 3.0) if wide else (0.05, 0.5)
        sw = roa_sweep(params, {"x0.z": np.linspace(-zr, zr, grid),
                                "x0.w": np.linspace(-wr, wr, grid)}, threads=threads,
                       chunk_size=256)
        res = run_sweep(sw, out / f"roa_{slug}", workers=workers, library_dir=library_dir)
        x_ref = reference_final_state(sw, model)
        mc = monte_carlo_sweep(params, n=n_mc, seed=seed, lhs=True, threads=threads,
                               chunk_size=250)
        mres = run_sweep(mc, out / f"mc_{slug}", workers=workers, library_dir=library_dir)
        done.append(ControllerStudies(name, slug, params, res, x_ref, roa_summary(res, x_ref),
                                      mres, mc_summary(mres), mc_failures(mres, params)))
    return ShippedStudies(tuple(done), n_mc, grid)
