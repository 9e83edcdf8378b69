"""The package's layout (docs/architecture.md): no import circles, no import from a lower layer
to a higher one, imports at module top unless a dependency is optional or deferred for the
start-up time (said on the line), and no reference to specification files outside the repository.

The imports are read from the source (ast), so the test sees every import, run or not.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "hssv_casadi"

#: The layers, lowest first, read from the table of docs/architecture.md ("Layers"): each row
#: names one folder of the package (a sub-package). A module may import modules of its own
#: layer or of a lower one, never of a higher one. The top-level modules (``__init__``,
#: ``__main__``) are the public API, above every layer.
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def _layers_from_docs() -> list[str]:
    text = ARCHITECTURE.read_text()
    table = text[text.index("## Layers"):]
    return re.findall(r"^\| *\d+ *\| *`([a-z_]+)/`", table, flags=re.M)


LAYERS: list[str] = _layers_from_docs()
LAYER = {name: i for i, name in enumerate(LAYERS)}
TOP = len(LAYERS)  # hssv_casadi/__init__.py and __main__.py

def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _is_package(mod: str) -> bool:
    return MODULES.get(mod) is not None and MODULES[mod].name == "__init__.py"


def _resolve(mod: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The hssv_casadi modules an import statement in module ``mod`` loads by name."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "hssv_casadi"]
    if node.level:
        base = mod.split(".") if _is_package(mod) else mod.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "hssv_casadi":
        return []
    out = []
    for a in node.names:
        sub = f"{target}.{a.name}"
        out.append(sub if sub in MODULES else target)
    return out


def _imports(mod: str):
    """(line, imported module, inside a function?, source line) for each import of ``mod``."""
    path = MODULES[mod]
    lines = path.read_text().splitlines()
    tree = ast.parse(path.read_text())
    in_function = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                in_function.add(id(sub))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            text = lines[node.lineno - 1]
            targets = _resolve(mod, node)
            yield node.lineno, targets, id(node) in in_function, text


def _layer(mod: str) -> int:
    parts = mod.split(".")
    if mod in ("hssv_casadi", "hssv_casadi.__main__", "hssv_casadi.moved"):
        return TOP
    key = parts[1]
    if key not in LAYER:
        raise AssertionError(f"{mod}: its folder is not a row of the layer table of "
                             f"docs/architecture.md (add hssv_casadi/{key}/ there)")
    return LAYER[key]


GRAPH = {mod: sorted({t for _, ts, _, _ in _imports(mod) for t in ts if t != mod})
         for mod in MODULES}


def test_every_module_has_a_layer():
    for mod in MODULES:
        _layer(mod)


def test_the_layer_table_and_the_folders_agree():
    """Every folder of the package is a row of the table, every row a folder, each once; no
    module sits at the top level but the public API."""
    folders = sorted(p.name for p in PKG.iterdir()
                     if p.is_dir() and (p / "__init__.py").exists())
    assert len(LAYERS) == len(set(LAYERS)), LAYERS
    assert sorted(LAYERS) == folders, (LAYERS, folders)
    loose = sorted(p.name for p in PKG.glob("*.py"))
    assert loose == ["__init__.py", "__main__.py", "moved.py"], loose


def test_no_import_points_up_the_layers():
    bad = [f"{mod} (layer {_layer(mod)}) imports {t} (layer {_layer(t)})"
           for mod, targets in GRAPH.items() for t in targets
           if t in MODULES and _layer(t) > _layer(mod)]
    assert not bad, "\n".join(bad)


def _cycles(graph: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, []):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circles():
    assert _cycles(GRAPH) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c"]]


def test_imports_at_module_top_unless_optional_or_deferred_with_a_reason():
    # deferred: a heavy dependency (python-control, scipy.signal, cvxpy, matplotlib) imported
    # where it is used, so that the commands that do not use it start at once
    # (benchmarks/bench_cli_start.py)
    bad = [f"{MODULES[mod].relative_to(ROOT)}:{line}: {text.strip()}"
           for mod in MODULES for line, _, in_function, text in _imports(mod)
           if in_function and not re.search(r"#\s*(optional|deferred):\s*\S", text)]
    assert not bad, ("imports inside functions without a '# optional: <reason>' or "
                     "'# deferred: <reason>' comment:\n" + "\n".join(bad))


def test_no_private_name_imported_across_modules():
    bad = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "")
                                                     .startswith("hssv_casadi")):
                bad += [f"{mod}: {a.name}" for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, bad


@pytest.mark.parametrize("folder", ["hssv_casadi", "codegen"])
def test_the_code_cites_only_the_repository(folder):
    """Comments cite docs/ (docs/model.md §N, docs/performance.md), never a file that a clone
    of this repository does not contain."""
    bad = []
    for path in sorted((ROOT / folder).rglob("*")):
        if not path.is_file() or path.suffix not in (".py", ".c", ".h", ".toml", ".md"):
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"MODEL\.md|PERFORMANCE\.md|\.\./shared|/work/shared", line):
                bad.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_codegen_imports_the_installed_package():
    src = (ROOT / "codegen" / "generate.py").read_text()
    assert "sys.path" not in src


# --- reports render from data ----------------------------------------------------------------
#: The layers that run the compiled model. A report module imports nothing from runtime/ and,
#: from scenarios and studies/, only result types and constants: never a function that runs.
RUNNING_LAYERS = ("runtime", "scenarios", "sweeps", "studies", "reproduction")
#: The functions of those layers a report may still call, each with why it runs nothing.
REPORT_MAY_CALL = {
    ("hssv_casadi.studies.roa_maps", "attracted"):
        "classifies the final states of finished runs (arrays in, booleans out)",
    ("hssv_casadi.studies.roa_maps", "attracted_interval"):
        "the contiguous attracted samples of a finished one-axis sweep (arrays in, a dict out)",
    ("hssv_casadi.studies.roa_maps", "interval_text"):
        "formats attracted_interval's dict (a dict in, a line out)",
    ("hssv_casadi.studies.roa_maps", "varying_names"):
        "the names of a finished sweep that take more than one value (arrays in, names out)",
    ("hssv_casadi.reproduction.compute", "compute_all"):
        "report.reproduce's one compute step, before any section renders (see the next test)",
}


def _report_imports_that_run(mod: str, source: str) -> list[str]:
    """The imports of report module ``mod`` (its ``source``) that reach code which runs the
    compiled model: any name of runtime/, a whole module of scenarios or studies/, or a
    function of theirs not in REPORT_MAY_CALL."""

    def running(target: str) -> str | None:
        parts = target.split(".")
        return parts[1] if len(parts) > 1 and parts[1] in RUNNING_LAYERS else None

    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad += [f"{mod}: imports the module {t}" for t in _resolve(mod, node) if running(t)]
            continue
        if not isinstance(node, ast.ImportFrom):
            continue
        for alias in node.names:
            one = ast.ImportFrom(module=node.module, names=[alias], level=node.level)
            for target in _resolve(mod, one):
                # _resolve names the module itself when the alias is one (`from .. import x`)
                if running(target) == "runtime":
                    bad.append(f"{mod}: imports {target} (runtime/: the compiled library)")
                elif running(target) and target in MODULES \
                        and target.endswith(f".{alias.name}"):
                    bad.append(f"{mod}: imports the module {target}")
                elif running(target):
                    full = f"{target}.{alias.name}"
                    obj = getattr(importlib.import_module(target), alias.name)
                    if callable(obj) and not isinstance(obj, type) \
                            and (target, alias.name) not in REPORT_MAY_CALL:
                        bad.append(f"{mod}: imports the function {full}")
    return bad


def test_reports_render_from_data_and_run_nothing():
    """docs/architecture.md: studies compute, reports render from the result objects."""
    bad = [b for mod, path in MODULES.items() if mod.startswith("hssv_casadi.report")
           for b in _report_imports_that_run(mod, path.read_text())]
    assert not bad, "\n".join(bad)


def test_the_report_rule_catches_a_renderer_that_runs():
    mod = "hssv_casadi.report.markdown_report"
    assert _report_imports_that_run(mod, "from ..runtime import load_compiled\n")
    assert _report_imports_that_run(mod, "from ..reproduction.shipped_sweeps import run_shipped_studies\n")
    assert _report_imports_that_run(mod, "from .. import scenarios\n")
    assert _report_imports_that_run(mod, "from ..scenarios.paper_runs import run\n")
    assert _report_imports_that_run(mod, "import hssv_casadi.studies.roa_study\n")
    assert _report_imports_that_run(mod, "from ..studies import roa_study, saturation_checks\n")
    assert _report_imports_that_run(mod, "from ..studies.roa_study import RoaStudy, study\n")
    assert not _report_imports_that_run(
        mod, "from ..scenarios.paper_runs import DISTURBANCE\nfrom ..studies.roa_study import RoaStudy\n")


def test_reproduce_computes_once_before_it_renders():
    """The one compute step of the report is called once, in reproduce, before the first
    section renders; no other report function calls it."""
    src = MODULES["hssv_casadi.report.markdown_report"].read_text()
    calls = [(fn.name, node.lineno) for fn in ast.walk(ast.parse(src))
             if isinstance(fn, ast.FunctionDef)
             for node in ast.walk(fn) if isinstance(node, ast.Call)
             and isinstance(node.func, ast.Name) and node.func.id == "compute_all"]
    assert [name for name, _ in calls] == ["reproduce"]
    first_render = src.index('headline_section(studies["headline"]')
    assert calls[0][1] < src[:first_render].count("\n") + 1


# --- old import paths ------------------------------------------------------------------------
def test_every_moved_module_exists_under_its_new_name():
    from hssv_casadi.moved import MOVED
    assert MOVED, "the table of moved modules is empty"
    for old, new in MOVED.items():
        assert new in MODULES, f"{old} -> {new}: no such module"
        assert old not in MODULES or _is_package(old), f"{old}: still a module of its own"


def test_an_old_import_path_gives_the_new_module_with_a_warning():
    import subprocess
    import sys
    code = ("import warnings, hssv_casadi\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    from hssv_casadi import controllers\n"
            "    import hssv_casadi.studies.shipped as shipped\n"
            "    from hssv_casadi.mpc.loop import MpcOptions\n"
            "import hssv_casadi.control.controllers as new\n"
            "assert controllers is new, controllers\n"
            "assert shipped.__name__ == 'hssv_casadi.reproduction.shipped_sweeps'\n"
            "assert MpcOptions.__module__ == 'hssv_casadi.control.mpc.mpc_loop'\n"
            "msgs = [str(x.message) for x in w if x.category is DeprecationWarning]\n"
            "assert any('hssv_casadi.controllers has moved to hssv_casadi.control.controllers'"
            " in m for m in msgs), msgs\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
