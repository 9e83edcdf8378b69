"""Code generation's Python side: what identifies a generated library (``identity``: the
exported Functions and the manifest). ``make codegen`` runs the top-level ``codegen/generate.py``,
which writes the C of ``model.functions`` and of the MPC into ``generated/``."""
