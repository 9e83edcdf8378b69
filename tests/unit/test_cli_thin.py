"""The command line is thin (docs/architecture.md, "cli/ and jobs/"): a ``cmd_*`` function
parses its options, makes ONE call into ``jobs/`` (or ``report.reproduce``) that does the work
and returns a result object, and prints what that object says.

Two rules, read from the source (ast):

1. ``cli/`` imports from the rest of the package only the entry points of ``jobs/`` and what
   parsing options needs (``ALLOWED``, each with its reason): the input dataclasses, the
   errors, the readers of the input files, the names the parser offers as choices, the check
   of the trim that warns before any work, ``files.jsonable`` to print JSON. Anything that
   runs, renders or writes a file is therefore reachable from ``cli/`` only through a job.
2. Each ``cmd_*`` calls exactly one work entry point (a function of ``jobs/`` or
   ``report.reproduce``), directly or through the helpers of its own module, and no more.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "hssv_casadi" / "cli"

#: (module under hssv_casadi, names cli/ may import from it; "*" any) and why.
ALLOWED: dict[str, tuple[set[str] | str, str]] = {
    "base.errors": ("*", "the exceptions a command raises or catches"),
    "model.params": ("*", "the input dataclasses and their choices"),
    "base.vectors": ("*", "vector names for parsing a gain"),
    "base.validation": ("*", "the one check of numbers and arrays, for the options"),
    "control.controllers": ("*", "the named controllers --controller builds"),
    "control.gain_files": ({"read_gain_file", "parse_gain", "GAIN_FORM", "operating_point",
                            "limits_actuators", "servo_limits"},
                           "reading --gain-file and --gain (one reader); its point and the "
                           "servo limits it records"),
    "base.schema": ({"parse_json"}, "parsing --gain's JSON text as a gain file is parsed"),
    "scenarios.scenario_files": ({"load_scenario"}, "reading --scenario FILE"),
    "scenarios.paper_runs": ({"Scenario"}, "the scenario the options describe"),
    "sweeps.sweep_files": ({"CONTROLLER_KINDS", "load_config"}, "reading the sweep TOML"),
    "control.mpc.mpc_loop": ({"MpcOptions"}, "the MPC's options"),
    "control.mpc.mpc_solvers": ({"QP_SOLVERS", "SOLVERS"}, "choices of --mpc-solver, --mpc-qp"),
    "analysis.design.placement": ({"PLACEMENT_METHODS"}, "choices of --method"),
    "analysis.linear.trim": ({"trim"}, "the trim warning printed before any work"),
    "analysis.saturation.saturation_lmi": ({"OBJECTIVES", "PLANING_MODES", "display_intercepts"},
                            "choices of --objective, --planing; intercepts in degrees"),
    "base.paper": ({"PAPER_POLES"}, "the default of --poles"),
    "base.files": ({"jsonable"}, "printing a result as JSON"),
    "report": ({"reproduce"}, "hssv reproduce: the report's one entry point"),
    "reproduction.sizes": ({"SIZES"}, "choices of hssv reproduce --size"),
    "jobs": ("*", "the work of each command"),
}
#: A work entry point: a function from one of these (module prefix, names).
WORK = (("jobs", "*"), ("report", {"reproduce"}))


def _target(node: ast.ImportFrom, path: Path) -> str | None:
    """The imported module relative to hssv_casadi ("" for the package), None outside."""
    if node.level == 0:
        mod = node.module or ""
        if not mod.startswith("hssv_casadi"):
            return None
        return mod.removeprefix("hssv_casadi").lstrip(".")
    assert node.level == 2 or (node.level == 1), node.lineno
    if node.level == 1:
        return "cli" + ("." + node.module if node.module else "")
    return node.module or ""


def _imports(src: str, path: Path):
    """(module, name, bound name) of each hssv_casadi import of a cli module, ``from .. import
    x`` as (x, "*", x)."""
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Import):
            for a in node.names:
                assert not a.name.startswith("hssv_casadi"), f"{path.name}: use from-imports"
        elif isinstance(node, ast.ImportFrom):
            mod = _target(node, path)
            if mod is None:
                continue
            for a in node.names:
                sub = ROOT.joinpath("hssv_casadi", *filter(None, mod.split(".")), a.name)
                if mod == "":
                    yield a.name, "*", a.asname or a.name
                elif sub.with_suffix(".py").exists() or (sub / "__init__.py").exists():
                    yield f"{mod}.{a.name}", "*", a.asname or a.name  # a module by name
                else:
                    yield mod, a.name, a.asname or a.name


def _allowed(mod: str, name: str) -> bool:
    if mod == "cli" or mod.startswith("cli."):
        return True
    for key, (names, _) in ALLOWED.items():
        if mod == key or mod.startswith(key + "."):
            return names == "*" or name in names
    return False


def _is_work(mod: str, name: str) -> bool:
    return any((mod == key or mod.startswith(key + ".")) and (names == "*" or name in names)
               for key, names in WORK) and name[:1].islower()


def bad_imports(src: str, path: Path) -> list[str]:
    return [f"{path.name}: imports {name} from hssv_casadi.{mod} (not in ALLOWED of "
            f"tests/unit/test_cli_thin.py: work goes through jobs/)"
            for mod, name, _ in _imports(src, path) if not _allowed(mod, name)]


def work_calls(src: str, path: Path) -> dict[str, set[str]]:
    """cmd_* name -> the work entry points it calls, following the module's own helpers (a
    call of another cmd_*, a dispatch such as ``hssv design --saturation``, is that command's
    own count)."""
    tree = ast.parse(src)
    work = {bound for mod, name, bound in _imports(src, path) if _is_work(mod, name)}
    functions = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}

    def called(fn, seen):
        out = set()
        for node in ast.walk(fn):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                name = node.func.id
                if name in work:
                    out.add(name)
                elif name in functions and name not in seen and not name.startswith("cmd_"):
                    out |= called(functions[name], seen | {name})
        return out

    return {name: called(f, {name}) for name, f in functions.items()
            if name.startswith("cmd_")}


FILES = sorted(CLI.glob("*.py"))


def test_cli_imports_only_jobs_and_what_parsing_needs():
    bad = [b for p in FILES for b in bad_imports(p.read_text(), p)]
    assert not bad, "\n".join(bad)


def test_each_command_makes_one_library_call():
    calls = {f"{p.name}:{cmd}": sorted(c) for p in FILES
             for cmd, c in work_calls(p.read_text(), p).items()}
    assert {k.split(":")[1] for k in calls} == {
        "cmd_simulate", "cmd_linearize", "cmd_reproduce", "cmd_roa", "cmd_roa_limits",
        "cmd_design", "cmd_design_saturation", "cmd_sweep", "cmd_plot", "cmd_export_fmu",
        "cmd_export", "cmd_falsify", "cmd_roa_robust"}, calls  # every command of hssv is seen
    bad = {k: v for k, v in calls.items() if len(v) != 1}
    assert not bad, f"commands that do not make exactly one work call: {bad}"


def test_the_rules_catch_a_fat_command():
    p = CLI / "example.py"
    assert bad_imports("from ..plotting.figures import save\n", p)
    assert bad_imports("from ..base.files import atomic_write_json\n", p)
    assert bad_imports("from ..sweeps import run_sweep\n", p)
    assert bad_imports("from .. import plotting\n", p)
    assert not bad_imports("from ..model.params import Params\nfrom .common import note\n", p)
    two = ("from ..jobs.roa_job import roa_study_and_write\nfrom ..jobs.plot_job import plot_saved_runs\n"
           "def _helper():\n    plot_saved_runs([], 'x')\n"
           "def cmd_x(args):\n    roa_study_and_write(None, None)\n    _helper()\n")
    assert work_calls(two, p) == {"cmd_x": {"roa_study_and_write", "plot_saved_runs"}}
    none = "from ..model.params import Params\ndef cmd_y(args):\n    Params()\n"
    assert work_calls(none, p) == {"cmd_y": set()}
