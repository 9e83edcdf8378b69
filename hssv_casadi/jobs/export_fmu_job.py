"""``hssv export-fmu``'s work: the plant and the closed loop of a scenario written as FMUs
(FMI 2.0 co-simulation, FMI 3.0 model exchange), docs/fmu.md."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..base.errors import ParameterError
from ..flight import fmu
from ..scenarios.paper_runs import Scenario

#: The FMI versions written: "2" co-simulation, "3" model exchange.
FMI_VERSIONS = ("2", "3")
#: The FMU kinds (:data:`hssv_casadi.flight.fmu.KINDS`).
KINDS = fmu.KINDS
#: The communication step of the DefaultExperiment [s] (ten RK4 steps of the default dt).
DEFAULT_STEP = 1.0e-3


@dataclass(frozen=True)
class ExportFmuRun:
    """The FMUs written: (file, kind, FMI version, what it holds), in the order written."""

    files: tuple[tuple[Path, str, str, str], ...]

    def lines(self) -> list[str]:
        """One line an FMU, for the command line."""
        return [f"{path}: {kind}, FMI {version} {'co-simulation' if version == '2' else 'model exchange'}"
                f" ({path.stat().st_size // 1024} kB): {what}"
                for path, kind, version, what in self.files]


def export_fmus(out, scenario: Scenario, kinds=KINDS, versions=FMI_VERSIONS) -> ExportFmuRun:
    """Write the FMUs of ``scenario`` into the folder ``out``: for each kind of ``kinds``
    ("plant", "closed-loop") and FMI version of ``versions`` ("2" co-simulation, "3" model
    exchange): ``hssv_plant.fmu``, ``hssv_closed_loop.fmu``, ``hssv_plant_me.fmu``,
    ``hssv_closed_loop_me.fmu``.

    The scenario's parameters are the FMUs' start values (the closed loop's controller,
    reference and disturbance; the plant's vehicle and servos), its x0 the initial state,
    its dt the RK4 step inside fmi2DoStep, its horizon the DefaultExperiment's stop time.
    Everything is checked before anything is built.

    Raises
    ------
    ParameterError
        An unknown kind or version, a scenario with a profile (an FMU's parameters are
        constant), a bad x0 or dt, a no_lag plant.
    """
    kinds, versions = tuple(kinds), tuple(versions)
    for k in kinds:
        if k not in KINDS:
            raise ParameterError("kind", k, f"one of {KINDS}")
    for v in versions:
        if v not in FMI_VERSIONS:
            raise ParameterError("fmi", v, f"one of {FMI_VERSIONS}")
    if not kinds or not versions:
        raise ParameterError("kinds" if not kinds else "versions", [], "at least one")
    if scenario.profile is not None:
        raise ParameterError("profile", "a speed/sigma/depth profile",
                             "none: an FMU's parameters are constant along its run")
    x0 = tuple(scenario.x0)
    out = Path(out)
    plan = []   # each build checks its inputs when it is made, before anything is built
    if "2" in versions:
        for k in kinds:
            plan.append((k, "2", fmu.fmu2_build(
                k, scenario.params, out / f"{fmu.MODEL_IDENTIFIERS[k]}.fmu",
                x0=x0[:6] if k == "plant" else x0, dt=scenario.dt,
                stop_time=scenario.t_final, step=DEFAULT_STEP)))
    if "3" in versions and "plant" in kinds:
        plan.append(("plant", "3", fmu.fmu3_plant_build(
            scenario.params, out / f"{fmu.ME_MODEL_IDENTIFIER}.fmu")))
    if "3" in versions and "closed-loop" in kinds:
        plan.append(("closed-loop", "3", fmu.fmu3_closed_loop_build(
            scenario.params, out / f"{fmu.ME_CL_MODEL_IDENTIFIER}.fmu", x0)))
    out.mkdir(parents=True, exist_ok=True)
    paths = fmu.build_fmus([b for _, _, b in plan])
    what = {("plant", "2"): "the plant with its servos and the planing force; inputs "
                            "delta_c_cmd, delta_f_cmd, d_w",
            ("closed-loop", "2"): f"the closed loop of {scenario.name or 'the scenario'}, "
                                  f"RK4 at dt = {scenario.dt:g} s",
            ("plant", "3"): "the plant with its servos and the planing force (CasADi "
                            "DaeBuilder)",
            ("closed-loop", "3"): f"the closed loop of {scenario.name or 'the scenario'} "
                                  f"(CasADi DaeBuilder)"}
    return ExportFmuRun(tuple((path, k, v, what[k, v])
                              for path, (k, v, _) in zip(paths, plan)))
