"""Sphinx configuration of the API reference (``make docs``; docs/api/index.rst).

The reference is built from the docstrings (numpydoc) of the public faces: ``hssv_casadi``
and each sub-package's ``__init__``, each name of their ``__all__`` on its own page.
Warnings fail the build (``make docs`` runs ``sphinx-build -W --keep-going``).
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# The package of this checkout, whatever the environment's installed copy points at.
sys.path.insert(0, str(ROOT))

_project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
project = _project["name"]
author = "hssv_casadi developers"
copyright = "hssv_casadi developers"
version = release = _project["version"]

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
]

templates_path = ["_templates"]
exclude_patterns = ["_build"]
root_doc = "index"

# autosummary: a page for each name of a face's __all__ (the templates in _templates/).
autosummary_generate = True
autosummary_ignore_module_all = False
autosummary_imported_members = True
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # the types are in the numpydoc sections

# numpydoc: the class templates list the members themselves.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = f"{project} {version} API reference"
html_static_path: list[str] = []
