"""Params editing for sweeps: named fields set on a base Params (validated, as every Params)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..base import vectors as layout
from ..model.params import Params


def with_fields(base: Params, fields: dict) -> Params:
    """``base`` with each ``"group.field": value`` of ``fields`` set.

    The copy is validated, as every Params; the groups are those of
    :class:`~hssv_casadi.model.params.Params` (``vehicle``, ``actuators``, ...).

    Parameters
    ----------
    base : Params
        The parameters to start from (unchanged).
    fields : dict
        ``"group.field"`` -> value, in the field's SI unit.

    Returns
    -------
    Params
        The copy with the fields set (``base`` itself when ``fields`` is empty).

    Raises
    ------
    ParameterError
        A value the field does not allow.
    TypeError, AttributeError
        A field the group does not have, or a group Params does not have (names are
        checked first by :func:`~hssv_casadi.sweeps.names.check_name` where they come from
        a file).
    """
    groups: dict[str, dict] = {}
    for name, v in fields.items():
        g, f = name.split(".", 1)
        groups.setdefault(g, {})[f] = v
    kw = {g: dataclasses.replace(getattr(base, g), **fs) for g, fs in groups.items()}
    return dataclasses.replace(base, **kw) if kw else base


def apply_sample(base: Params, x0: np.ndarray, names, row) -> tuple[Params, np.ndarray]:
    """The Params and closed-loop initial state of one sample: ``row[i]`` set on ``names[i]``.

    Parameters
    ----------
    base : Params
        The sweep's base parameters.
    x0 : numpy.ndarray
        The base closed-loop initial state (copied, not changed).
    names : sequence of str
        The sample's names (:func:`~hssv_casadi.sweeps.names.parameter_names`): Params
        fields ``"group.field"`` or initial states ``"x0.<state>"``.
    row : sequence of float
        One value a name, in its SI unit.

    Returns
    -------
    params : Params
        ``base`` with the fields set (validated, as every Params).
    x0 : numpy.ndarray
        The initial state with the ``x0.*`` values set.

    Raises
    ------
    ParameterError
        A value a field does not allow.
    """
    fields = {}
    x = x0.copy()
    cl = layout.cl_states(base.ladrc.order)
    for name, v in zip(names, row):
        if name.startswith("x0."):
            x[cl.index(name[3:])] = v
        else:
            fields[name] = float(v)
    return with_fields(base, fields), x
