"""Old import paths of the modules that moved when the package took one folder a layer
(docs/architecture.md): for one release ``import hssv_casadi.<old>`` imports the new module,
with a ``DeprecationWarning`` that names the new path. The README lists the moves."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module -> new module
MOVED: dict[str, str] = {
    "hssv_casadi.analysis.circle": "hssv_casadi.analysis.lure.circle",
    "hssv_casadi.analysis.conditioning": "hssv_casadi.analysis.linear.conditioning",
    "hssv_casadi.analysis.interval": "hssv_casadi.analysis.lpv.interval",
    "hssv_casadi.analysis.ladrc_design": "hssv_casadi.analysis.design.ladrc_design",
    "hssv_casadi.analysis.linearize": "hssv_casadi.analysis.linear.linearize",
    "hssv_casadi.analysis.lpv_stability": "hssv_casadi.analysis.lpv.lpv_stability",
    "hssv_casadi.analysis.lqr": "hssv_casadi.analysis.design.lqr",
    "hssv_casadi.analysis.lure": "hssv_casadi.analysis.lure.lure",
    "hssv_casadi.analysis.minimal": "hssv_casadi.analysis.linear.minimal",
    "hssv_casadi.analysis.optimise": "hssv_casadi.analysis.design.optimise",
    "hssv_casadi.analysis.placement": "hssv_casadi.analysis.design.placement",
    "hssv_casadi.analysis.roa": "hssv_casadi.analysis.lure.riccati_roa",
    "hssv_casadi.analysis.robustness": "hssv_casadi.analysis.design.robustness",
    "hssv_casadi.analysis.saturation": "hssv_casadi.analysis.saturation.saturation_lmi",
    "hssv_casadi.analysis.saturation_hull": "hssv_casadi.analysis.saturation.saturation_hull",
    "hssv_casadi.analysis.saturation_sos": "hssv_casadi.analysis.saturation.saturation_sos",
    "hssv_casadi.analysis.saturation_synthesis": "hssv_casadi.analysis.saturation.saturation_synthesis",
    "hssv_casadi.analysis.sos": "hssv_casadi.analysis.saturation.sos",
    "hssv_casadi.analysis.trim": "hssv_casadi.analysis.linear.trim",
    "hssv_casadi.cli.design": "hssv_casadi.cli.design_command",
    "hssv_casadi.cli.mpc": "hssv_casadi.cli.mpc_options",
    "hssv_casadi.cli.plot": "hssv_casadi.cli.plot_command",
    "hssv_casadi.cli.roa": "hssv_casadi.cli.roa_command",
    "hssv_casadi.cli.run": "hssv_casadi.cli.run_commands",
    "hssv_casadi.cli.sweep": "hssv_casadi.cli.sweep_command",
    "hssv_casadi.controllers": "hssv_casadi.control.controllers",
    "hssv_casadi.errors": "hssv_casadi.base.errors",
    "hssv_casadi.files": "hssv_casadi.base.files",
    "hssv_casadi.functions": "hssv_casadi.model.functions",
    "hssv_casadi.gains": "hssv_casadi.control.gain_files",
    "hssv_casadi.jobs.design": "hssv_casadi.jobs.design_job",
    "hssv_casadi.jobs.linearize": "hssv_casadi.jobs.linearize_job",
    "hssv_casadi.jobs.plot": "hssv_casadi.jobs.plot_job",
    "hssv_casadi.jobs.roa": "hssv_casadi.jobs.roa_job",
    "hssv_casadi.jobs.simulate": "hssv_casadi.jobs.simulate_job",
    "hssv_casadi.jobs.sweep": "hssv_casadi.jobs.sweep_job",
    "hssv_casadi.layout": "hssv_casadi.base.vectors",
    "hssv_casadi.metrics": "hssv_casadi.runtime.metrics",
    "hssv_casadi.model.ladrc": "hssv_casadi.model.leso_ladrc",
    "hssv_casadi.mpc": "hssv_casadi.control.mpc",
    "hssv_casadi.mpc.compiled": "hssv_casadi.control.mpc.mpc_compiled",
    "hssv_casadi.mpc.loop": "hssv_casadi.control.mpc.mpc_loop",
    "hssv_casadi.mpc.ocp": "hssv_casadi.control.mpc.mpc_ocp",
    "hssv_casadi.mpc.scheduled": "hssv_casadi.control.mpc.mpc_scheduled",
    "hssv_casadi.mpc.solvers": "hssv_casadi.control.mpc.mpc_solvers",
    "hssv_casadi.paper": "hssv_casadi.base.paper",
    "hssv_casadi.params": "hssv_casadi.model.params",
    "hssv_casadi.plots": "hssv_casadi.plotting.figures",
    "hssv_casadi.profiles": "hssv_casadi.model.profiles",
    "hssv_casadi.reference_python": "hssv_casadi.model.reference_python",
    "hssv_casadi.report.data": "hssv_casadi.report.report_data",
    "hssv_casadi.report.design": "hssv_casadi.report.design_section",
    "hssv_casadi.report.envelope": "hssv_casadi.report.envelope_section",
    "hssv_casadi.report.html": "hssv_casadi.report.html_report",
    "hssv_casadi.report.mpc": "hssv_casadi.report.mpc_section",
    "hssv_casadi.report.reproduction": "hssv_casadi.report.markdown_report",
    "hssv_casadi.report.roa": "hssv_casadi.report.roa_section",
    "hssv_casadi.report.saturation": "hssv_casadi.report.saturation_section",
    "hssv_casadi.report.summary": "hssv_casadi.report.summary_section",
    "hssv_casadi.report.sweeps": "hssv_casadi.report.sweeps_section",
    "hssv_casadi.run_plots": "hssv_casadi.plotting.saved_runs_figure",
    "hssv_casadi.runtime.identity": "hssv_casadi.codegen.identity",
    "hssv_casadi.runtime.runs": "hssv_casadi.runtime.saved_runs",
    "hssv_casadi.runtime.simulate": "hssv_casadi.runtime.single_run",
    "hssv_casadi.scenario_files": "hssv_casadi.scenarios.scenario_files",
    "hssv_casadi.scenarios": "hssv_casadi.scenarios.paper_runs",
    "hssv_casadi.scheduling": "hssv_casadi.control.scheduling",
    "hssv_casadi.studies.build": "hssv_casadi.sweeps.worker_library",
    "hssv_casadi.studies.collect": "hssv_casadi.sweeps.collect",
    "hssv_casadi.studies.configs": "hssv_casadi.sweeps.sweep_files",
    "hssv_casadi.studies.design": "hssv_casadi.reproduction.design_study",
    "hssv_casadi.studies.editing": "hssv_casadi.sweeps.editing",
    "hssv_casadi.studies.envelope": "hssv_casadi.reproduction.envelope_study",
    "hssv_casadi.studies.executor": "hssv_casadi.sweeps.executor",
    "hssv_casadi.studies.export": "hssv_casadi.sweeps.export",
    "hssv_casadi.studies.memory": "hssv_casadi.reproduction.memory_study",
    "hssv_casadi.studies.mpc": "hssv_casadi.reproduction.mpc_study",
    "hssv_casadi.studies.mpc_sweeps": "hssv_casadi.sweeps.mpc_chunks",
    "hssv_casadi.studies.names": "hssv_casadi.sweeps.names",
    "hssv_casadi.studies.npz": "hssv_casadi.sweeps.chunk_files",
    "hssv_casadi.studies.paper_scenarios": "hssv_casadi.reproduction.paper_scenarios",
    "hssv_casadi.studies.reproduction": "hssv_casadi.reproduction.compute",
    "hssv_casadi.studies.roa": "hssv_casadi.studies.roa_study",
    "hssv_casadi.studies.samplers": "hssv_casadi.sweeps.samplers",
    "hssv_casadi.studies.saturation": "hssv_casadi.studies.saturation_checks",
    "hssv_casadi.studies.shipped": "hssv_casadi.reproduction.shipped_sweeps",
    "hssv_casadi.studies.sweep": "hssv_casadi.sweeps.sweep",
    "hssv_casadi.studies.work_precision": "hssv_casadi.reproduction.work_precision",
    "hssv_casadi.validation": "hssv_casadi.base.validation",
}


class _MovedLoader(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        return None  # a placeholder module, replaced in exec_module

    def exec_module(self, module):
        warnings.warn(f"{module.__name__} has moved to {self.new}; the old path works for one "
                      f"release", DeprecationWarning, stacklevel=2)
        # importlib reads sys.modules back after exec_module: the import gets the new module
        sys.modules[module.__name__] = importlib.import_module(self.new)


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds an old module path (after the ordinary finders found nothing)."""

    def find_spec(self, name, path=None, target=None):
        """A spec whose loader imports the new module for an old module path, else None."""
        new = MOVED.get(name)
        if new is None:
            return None
        return importlib.util.spec_from_loader(name, _MovedLoader(new))


def install() -> None:
    """Put :class:`MovedFinder` last on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedFinder())
