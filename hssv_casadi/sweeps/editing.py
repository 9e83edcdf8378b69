"""Params editing for sweeps: named fields set on a base Params (validated, as every Params)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..base import vectors as layout
from ..model.params import Params


def with_fields(base: Params, fields: dict) -> Params:
    """``base`` with each ``"group.field": value`` of ``fields`` set (validated, as every
    Params; the groups are those of :class:`~hssv_casadi.model.params.Params`)."""
    groups: dict[str, dict] = {}
    for name, v in fields.items():
        g, f = name.split(".", 1)
        groups.setdefault(g, {})[f] = v
    kw = {g: dataclasses.replace(getattr(base, g), **fs) for g, fs in groups.items()}
    return dataclasses.replace(base, **kw) if kw else base


def apply_sample(base: Params, x0: np.ndarray, names, row) -> tuple[Params, np.ndarray]:
    """The Params and closed-loop initial state of one sample: ``row[i]`` set on ``names[i]``
    of ``base`` and ``x0`` (validated, as every Params)."""
    fields = {}
    x = x0.copy()
    cl = layout.cl_states(base.ladrc.order)
    for name, v in zip(names, row):
        if name.startswith("x0."):
            x[cl.index(name[3:])] = v
        else:
            fields[name] = float(v)
    return with_fields(base, fields), x
