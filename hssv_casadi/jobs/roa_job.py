"""``hssv roa``'s work: the ROA study (circle criterion, Riccati estimate, its check by
simulation), its summary, and with an output folder the figures, roa_summary.json and roa.md."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.saturation import robust_box as rb
from ..analysis.saturation.saturation_sos import MAX_ITERATIONS
from ..base.errors import ParameterError
from ..base.files import atomic_write_json, atomic_write_text
from ..report import saturation_section as sat_report
from ..report.roa_section import markdown, summary, write_figures
from ..model.params import Params
from ..runtime.batch import load_batch
from ..studies import robust_checks as rc
from ..studies import saturation_checks as sc
from ..studies.roa_study import RoaStudy, study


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
                        out: str | Path | None = None, actuators=None) -> RoaRun:
    """The ROA study of gain ``K`` (None: the pole-placement gain) at ``vehicle``, its check
    by ``samples`` simulated starts inside and on the boundary and a ``grid`` beyond (on the
    batch library, loaded only when it simulates); with ``out`` the figures, roa_summary.json
    and roa.md written there. ``actuators``: the servos (default ``Actuators()``)."""
    simulate = samples > 0 or grid > 0
    model = load_batch() if simulate else None
    st = study(model, K=K, vehicle=vehicle, y_max=y_max, n_inside=samples,
               n_boundary=samples, grid_n=grid, seed=seed, t_final=t_final, simulate=simulate,
               actuators=actuators)
    s = summary(st)
    if not out:
        return RoaRun(study=st, summary=s)
    d = Path(out)
    figs = write_figures(st, d)
    atomic_write_json(d / "roa_summary.json", s)
    atomic_write_text(d / "roa.md", markdown(st, figs))
    return RoaRun(study=st, summary=s, figures=figs, markdown_path=d / "roa.md",
                  summary_path=d / "roa_summary.json")


@dataclass(frozen=True)
class RoaLimitsRun:
    """The certified regions with the servo limits: one study a design, the JSON-ready data,
    the text table, and the files written (empty without ``out``)."""
    studies: list
    data: dict
    text: str
    figures: dict = field(default_factory=dict)
    markdown_path: Path | None = None
    summary_path: Path | None = None


def roa_limits_study_and_write(veh, *, gain_file=None, controller=None, objective=None,
                               decay: float = 0.0, planing=None, samples: int = 100,
                               grid: int = 17, seed: int = 20221115, t_final=None,
                               out: str | Path | None = None,
                               hull: bool = False, sos: bool = False,
                               sos_iterations: int | None = None,
                               actuators=None) -> RoaLimitsRun:
    """Certified regions with the servo limits of ``actuators`` (default ``Actuators()``:
    20 deg, 600 deg/s; docs/saturation.md) of the gain file's law, one shipped design
    (``controller``) or all of them, each checked by simulation; with ``out`` the figures,
    roa_limits.json and roa_limits.md written there. Errors name the CLI's options."""
    t_final = sc.T_FINAL if t_final is None else float(t_final)
    if not t_final > 0:
        raise ParameterError("--t-final", t_final, "a horizon > 0 [s]")
    if gain_file and controller:
        raise ParameterError("--controller", controller, "not with --gain-file")
    if sos_iterations is not None and not sos:
        raise ParameterError("--sos-iterations", sos_iterations, "only with --sos")
    if sos_iterations is not None and not 0 <= sos_iterations <= MAX_ITERATIONS:
        raise ParameterError("--sos-iterations", sos_iterations,
                             f"an integer in [0, {MAX_ITERATIONS}]")
    if gain_file:
        loops = [(gain_file, sc.gain_file_loop(gain_file, veh, actuators))]
    elif controller:
        if controller not in sc.SHIPPED:
            raise ParameterError("--controller", controller, f"one of {sc.SHIPPED}")
        loops = sc.shipped_loops(veh, (controller,), actuators)
    else:
        loops = sc.shipped_loops(veh, actuators=actuators)
    model = None
    if samples > 0 or grid > 0:
        model = load_batch()
    planing = planing or "both"
    t0 = time.perf_counter()
    studies = []
    for name, loop in loops:
        st = sc.design_study(name, loop, objective=objective or "logdet",
                             alpha=decay, sector=planing in ("sector", "both"),
                             n_samples=samples, grid=grid, seed=seed,
                             model=model, t_final=t_final, strict=False, hull=hull,
                             sos=sos, **({} if sos_iterations is None
                                         else {"sos_iterations": sos_iterations}))
        if planing == "sector":
            st = dataclasses.replace(st, certificates={"sector": st.certificates["sector"]})
        studies.append(st)
    data = {"designs": [s.as_dict() for s in studies], "elapsed_s": time.perf_counter() - t0,
            "operating_point": {"V_m_s": loops[0][1].params.vehicle.V,
                                "sigma": loops[0][1].params.vehicle.sigma,
                                "trim_deflections_deg": np.degrees(loops[0][1].trim_u).tolist(),
                                "x_eq": loops[0][1].x_eq.tolist()},
            "limits": {"delta_max_deg": float(np.degrees(loops[0][1].params.actuators.delta_max)),
                       "rate_max_deg_s": float(np.degrees(loops[0][1].params.actuators.rate_max)),
                       "servo_omega_rad_s": float(loops[0][1].params.actuators.omega)}}
    text = sat_report.text_table(studies)
    if not out:
        return RoaLimitsRun(studies=studies, data=data, text=text)
    d = Path(out)
    figs = sat_report.write_figures(studies, d)
    atomic_write_json(d / "roa_limits.json", data)
    atomic_write_text(d / "roa_limits.md", sat_report.markdown(studies, figs))
    return RoaLimitsRun(studies=studies, data=data, text=text, figures=figs,
                        markdown_path=d / "roa_limits.md", summary_path=d / "roa_limits.json")


# --- hssv roa --limits --robust (docs/robust.md) ----------------------------------------------
@dataclass(frozen=True)
class RoaRobustRun:
    """What ``hssv roa --limits --robust`` computed: one study a design (JSON-ready), the
    text table, and whether every simulated start converged."""

    data: dict
    text: str
    passed: bool


def roa_robust(veh, *, controller=None, rel=None, box_file=None, objective=None,
               decay: float = 0.0, samples: int = 4, seed: int = 20221115) -> RoaRobustRun:
    """The regions certified for every vehicle of the box (``rel`` about ``veh``, or the TOML
    ``box_file``), per shipped design (or one), each checked on the worst vehicles by
    ``samples`` starts a vehicle. Errors name the CLI's options."""
    if rel is not None and box_file is not None:
        raise ParameterError("--rel", rel, "not with --box")
    if controller is not None and controller not in sc.SHIPPED:
        raise ParameterError("--controller", controller, f"one of {sc.SHIPPED}")
    if box_file is not None:      # read and checked before any work
        rb.read_box_file(box_file, Params(vehicle=veh))
    loops = sc.shipped_loops(veh, (controller,)) if controller else sc.shipped_loops(veh)
    model = load_batch() if samples > 0 else None
    rows, lines, passed = [], [], True
    for name, loop in loops:
        if box_file is not None:
            box = rb.read_box_file(box_file, loop.params)
        else:
            r = 0.10 if rel is None else rel
            if isinstance(r, bool) or not (isinstance(r, (int, float)) and 0 <= r < 0.5):
                raise ParameterError("--rel", r, "a fraction in [0, 0.5)")
            box = rb.ParameterBox.relative(loop.params, float(r))
        st = rc.robust_study(name, loop, box, objective=objective or "logdet", alpha=decay,
                             n_per_vehicle=samples, seed=seed, model=model)
        rows.append(st)
        if st["robust"] is None:
            lines.append(f"{name}: no robust region ({st['reason'][:160]})")
        else:
            ic = st["robust"]["intercepts_display"]
            chk = st.get("check", {})
            passed &= bool(chk.get("all_converged", True))
            lines.append(f"{name}: z {ic['z']:.4g} m, w {ic['w']:.4g} m/s, theta "
                         f"{ic['theta_deg']:.4g} deg (nominal x "
                         + ", ".join(f"{v:.2f}" for v in st["ratio_to_nominal"].values())
                         + f"); starts converged {chk.get('converged', 0)}/"
                         f"{chk.get('n_starts', 0)}")
    return RoaRobustRun(data={"designs": rows}, text="\n".join(lines), passed=passed)
