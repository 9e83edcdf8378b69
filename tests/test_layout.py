"""The package's layout (docs/architecture.md): no import circles, no import from a lower layer
to a higher one, imports at module top unless a dependency is optional (said on the line),
and no reference to specification files outside the repository.

The imports are read from the source (ast), so the test sees every import, run or not.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "hssv_casadi"

#: The layers, lowest first (docs/architecture.md, "Layers"). A module may import modules of
#: its own layer or of a lower one, never of a higher one. Keys are the first name under
#: hssv_casadi (a module or a subpackage); "hssv_casadi" itself is the public API on top.
LAYERS: list[tuple[str, ...]] = [
    ("errors",),
    ("layout", "files", "paper"),
    ("model",),
    ("params", "metrics", "reference_python"),
    ("functions",),
    ("runtime",),
    ("analysis",),
    ("controllers", "gains"),
    ("scenarios", "scenario_files"),
    ("plots", "run_plots"),
    ("studies",),
    ("report",),
    ("cli",),
    ("__main__", "hssv_casadi"),
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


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
    key = parts[1] if len(parts) > 1 else parts[0]
    if key not in LAYER:
        raise AssertionError(f"{mod}: not in any layer of tests/test_layout.py (add it there "
                             f"and in docs/architecture.md)")
    return LAYER[key]


GRAPH = {mod: sorted({t for _, ts, _, _ in _imports(mod) for t in ts if t != mod})
         for mod in MODULES}


def test_every_module_has_a_layer():
    for mod in MODULES:
        _layer(mod)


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


def test_imports_at_module_top_unless_optional_with_a_reason():
    bad = [f"{MODULES[mod].relative_to(ROOT)}:{line}: {text.strip()}"
           for mod in MODULES for line, _, in_function, text in _imports(mod)
           if in_function and not re.search(r"#\s*optional:\s*\S", text)]
    assert not bad, ("imports inside functions without a '# optional: <reason>' comment:\n"
                     + "\n".join(bad))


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
