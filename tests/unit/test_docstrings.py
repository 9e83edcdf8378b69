"""Every public name has a docstring, and the public API's functions document each parameter
in numpydoc form (python-control's ``docstrings_test.py`` is the model): a test walks the
package and fails on a missing one."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

import hssv_casadi as hc

PKG = Path(hc.__file__).resolve().parent


def _public_defs():
    """(file, qualified name, node) of every public module-level function and class and
    every public method or property of a public class."""
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                yield path, node.name, node
                if isinstance(node, ast.ClassDef):
                    for sub in node.body:
                        if isinstance(sub, ast.FunctionDef) and not sub.name.startswith("_"):
                            yield path, f"{node.name}.{sub.name}", sub


def test_every_public_name_has_a_docstring():
    missing = [f"{p.relative_to(PKG.parent)}: {name}" for p, name, node in _public_defs()
               if not (ast.get_docstring(node) or "").strip()]
    assert not missing, f"{len(missing)} public names without a docstring:\n" + "\n".join(missing)


def _api_functions():
    for name in hc.__all__:
        obj = getattr(hc, name)
        if inspect.isfunction(obj):
            yield name, obj


@pytest.mark.parametrize("name,fn", list(_api_functions()), ids=lambda v: v if isinstance(v, str) else "")
def test_the_api_documents_every_parameter(name, fn):
    """numpydoc: a ``Parameters`` section naming each parameter (``a, b : type`` covers both),
    and ``Returns`` unless the function returns nothing."""
    doc = inspect.getdoc(fn) or ""
    assert re.search(r"^Parameters\n-{10}", doc, re.M), f"{name}: no numpydoc Parameters section"
    section = doc.split("Parameters\n----------", 1)[1]
    section = re.split(r"\n(?:Returns|Raises|Yields|See Also|Notes|Examples)\n-+", section)[0]
    documented = {n.strip().lstrip("*") for line in re.findall(r"^(\S[^:\n]*?)\s*(?::|$)", section, re.M)
                  for n in line.split(",")}
    params = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
    missing = [p for p in params if p not in documented]
    assert not missing, f"{name}: parameters not in its docstring: {missing}"
    if inspect.signature(fn).return_annotation not in (None, "None"):
        assert re.search(r"^Returns\n-{7}", doc, re.M), f"{name}: no Returns section"
