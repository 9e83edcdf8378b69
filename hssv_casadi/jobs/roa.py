"""``hssv roa``'s work: the ROA study (circle criterion, Riccati estimate, its check by
simulation), its summary, and with an output folder the figures, roa_summary.json and roa.md."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..files import atomic_write_json, atomic_write_text
from ..report.roa import markdown, summary, write_figures
from ..runtime.batch import load_batch
from ..studies.roa import RoaStudy, study


@dataclass(frozen=True)
class RoaRun:
    """The study, its summary, and the files written (empty without ``out``)."""
    study: RoaStudy
    summary: dict
    figures: dict = field(default_factory=dict)
    markdown_path: Path | None = None
    summary_path: Path | None = None


def roa_study_and_write(K, vehicle, *, y_max=None, samples: int = 100, grid: int = 17,
                        seed: int = 20221115, t_final: float = 4.0,
                        out: str | Path | None = None) -> RoaRun:
    """The ROA study of gain ``K`` (None: the pole-placement gain) at ``vehicle``, its check
    by ``samples`` simulated starts inside and on the boundary and a ``grid`` beyond (on the
    batch library, loaded only when it simulates); with ``out`` the figures, roa_summary.json
    and roa.md written there."""
    simulate = samples > 0 or grid > 0
    model = load_batch() if simulate else None
    st = study(model, K=K, vehicle=vehicle, y_max=y_max, n_inside=samples,
               n_boundary=samples, grid_n=grid, seed=seed, t_final=t_final, simulate=simulate)
    s = summary(st)
    if not out:
        return RoaRun(study=st, summary=s)
    d = Path(out)
    figs = write_figures(st, d)
    atomic_write_json(d / "roa_summary.json", s)
    atomic_write_text(d / "roa.md", markdown(st, figs))
    return RoaRun(study=st, summary=s, figures=figs, markdown_path=d / "roa.md",
                  summary_path=d / "roa_summary.json")
