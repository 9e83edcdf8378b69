"""`hssv reproduce`: the paper's scenarios, figures, tables and a Markdown report."""

from __future__ import annotations

import math
from pathlib import Path

from . import plots, scenarios
from .io import atomic_write_json, atomic_write_text

METRIC_COLUMNS = [
    ("delta_c peak [deg]", lambda s: s["delta_c"]["peak_deg"]),
    ("delta_c rate peak [deg/s]", lambda s: s["delta_c"]["peak_rate_deg_s"]),
    ("delta_f peak [deg]", lambda s: s["delta_f"]["peak_deg"]),
    ("delta_f rate peak [deg/s]", lambda s: s["delta_f"]["peak_rate_deg_s"]),
    ("t at angle limit c/f [s]", lambda s: f'{s["delta_c"]["time_at_angle_limit_s"]:.4f} / '
                                           f'{s["delta_f"]["time_at_angle_limit_s"]:.4f}'),
    ("t at rate limit c/f [s]", lambda s: f'{s["delta_c"]["time_at_rate_limit_s"]:.4f} / '
                                          f'{s["delta_f"]["time_at_rate_limit_s"]:.4f}'),
    ("peak abs Fp [N]", lambda s: s["peak_planing_force_N"]),
    ("t in planing [s]", lambda s: s["time_in_planing_s"]),
    ("final z error [m]", lambda s: s["final_depth_error_m"]),
    ("settling [s]", lambda s: s["settling_time_s"]),
    ("diverged at [s]", lambda s: s.get("diverged_at_s")),
]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, float) and math.isnan(v):
        return "not settled"
    return f"{v:.4g}"


def metrics_table(rows: list[tuple[str, dict]]) -> str:
    """A Markdown table: one row per run, the metric columns of MODEL.md section 9."""
    head = "| run | " + " | ".join(c for c, _ in METRIC_COLUMNS) + " |"
    sep = "|" + "---|" * (len(METRIC_COLUMNS) + 1)
    lines = [head, sep]
    for name, s in rows:
        if not s:
            lines.append(f"| {name} | " + " | ".join("-" for _ in METRIC_COLUMNS) + " |")
            continue
        lines.append(f"| {name} | " + " | ".join(_fmt(f(s)) for _, f in METRIC_COLUMNS) + " |")
    return "\n".join(lines)


def pole_placement_figures(model, out: Path) -> tuple[str, dict]:
    """Figures 2-4 with ideal and limited actuators; returns (Markdown section, summaries)."""
    outcomes = [scenarios.run(scenarios.pole_placement(mode), model)
                for mode in ("ideal", "limited")]
    runs = [(o.scenario.name, o.result) for o in outcomes]
    plots.save(plots.states_figure(runs, "Fig. 2: motion states, pole placement"),
               out / "fig02_states.png")
    plots.save(plots.planing_figure(runs, "Fig. 3: planing force and immersion, pole placement"),
               out / "fig03_planing.png")
    plots.save(plots.actuators_figure(runs, "Fig. 4: actuators, pole placement"),
               out / "fig04_actuators.png")
    summaries = {o.scenario.name: o.summary for o in outcomes}
    K = outcomes[0].scenario.params.gain[:, :4]
    text = [
        "## Figures 2-4: pole placement alone",
        "",
        f"K (YT placement of the poles {scenarios.PAPER_POLES} on the s = +1 model at "
        f"V = {outcomes[0].scenario.params.vehicle.V} m/s), rows [delta_c, delta_f], columns "
        "[z, w, q, theta]:",
        "",
        "```",
        "\n".join("  ".join(f"{v:12.6g}" for v in row) for row in K),
        "```",
        "",
        metrics_table(list(summaries.items())),
        "",
        "![states](fig02_states.png)",
        "![planing](fig03_planing.png)",
        "![actuators](fig04_actuators.png)",
        "",
    ]
    return "\n".join(text), summaries


def reproduce(out: str | Path, model=None) -> Path:
    """Run every implemented scenario; write figures, ``summary.json`` and ``report.md``."""
    from .runtime import load_compiled

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = model or load_compiled()
    sections, summary = [], {}
    text, s = pole_placement_figures(model, out)
    sections.append(text)
    summary["pole_placement"] = s
    report = "\n".join([
        "# hssv_casadi: the paper's simulations (Bai & Song 2022)",
        "",
        "Start from rest, actuators at zero, no trim feed-forward, x0 = [0.05 m, 0, 0, 0], "
        "t in [0, 2] s, RK4 at dt = 1e-4 s in the compiled library. Limits: 20 deg and "
        "600 deg/s (MODEL.md section 5). Times at a limit: command beyond the angle limit, or "
        "rate demand beyond the rate limit (with ideal actuators: how long the loop asks for "
        "more than the limits).",
        "",
        *sections,
    ])
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "report.md", report + "\n")
    return out / "report.md"
