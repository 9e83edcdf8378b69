"""Every ``>>>`` example in the package's docstrings runs, and must print what it shows."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "hssv_casadi"
MODULES = sorted(
    ".".join(p.relative_to(PKG.parent).with_suffix("").parts).removesuffix(".__init__")
    for p in PKG.rglob("*.py") if p.name != "__main__.py")  # __main__ runs the CLI on import


def test_the_examples_are_collected():
    finder = doctest.DocTestFinder()
    n = sum(len(t.examples) for m in MODULES for t in finder.find(importlib.import_module(m)))
    assert n >= 30, n


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
