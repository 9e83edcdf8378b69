"""``hssv sweep``'s work: run a sweep from its TOML file's plan, export it (results.npz,
results.csv), summarise it by its kind of study, render that kind's figure (and Markdown) and
write summary.json."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..base.files import atomic_write_json, atomic_write_text
from ..plotting.figures import save
from ..report.sweeps_section import mc_figure, mc_markdown, roa_figure
from ..sweeps import run_sweep
from ..sweeps.collect import SweepResult
from ..sweeps.export import export_csv, export_npz
from ..control.gain_files import servo_limits
from ..studies.monte_carlo import mc_summary
from ..studies.roa_maps import roa_summary
from ..sweeps.sweep import Sweep


@dataclass(frozen=True)
class SweepRun:
    """What ``sweep_and_write`` did: the result, its summary (as written to summary.json),
    the lines that say it (the last one names the files written) and those files."""
    result: SweepResult
    summary: dict
    lines: list[str]
    written: list[str]


def sweep_and_write(study: str, sweep: Sweep, out: str | Path, *, title: str,
                    executor=None, workers: int | None = None,
                    progress: bool | None = None) -> SweepRun:
    """Run ``sweep`` into ``out`` (resuming its chunks) and write the files of ``study``
    ("roa": roa.png; "monte_carlo": monte_carlo.md/.png; otherwise the fraction diverged
    only). ``title`` names the run in the ROA figure's title."""
    res = run_sweep(sweep, out, executor=executor, workers=workers, progress=progress)
    out = Path(out)
    export_npz(res, out / "results.npz")
    export_csv(res, out / "results.csv")
    written = ["chunks/", "results.npz", "results.csv"]
    summary: dict = {"study": study, "n": len(res), "names": list(res.names),
                     # the base's servos (a sampled limit varies per run: see "names")
                     "servos": {"mode": sweep.base.actuators.mode,
                                **servo_limits(sweep.base.actuators)}}
    if sweep.profile is not None:
        summary["profile"] = {"schedule": sweep.schedule or "unchanged",
                              **({"design": sweep.design} if sweep.schedule else {}),
                              **sweep.profile.as_dict()}
    lines = []
    if study == "roa":
        summary.update(roa_summary(res))
        save(roa_figure(res, title=f"Empirical ROA, {title}"), out / "roa.png")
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
    return SweepRun(result=res, summary=summary, lines=lines, written=written)
