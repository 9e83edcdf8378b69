"""The names a sweep varies: ``"group.field"`` of :class:`~hssv_casadi.model.params.Params` or
``"x0.<state>"`` of the closed-loop initial state, checked by name; their base values."""

from __future__ import annotations

import dataclasses

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params

_GROUPS = ("vehicle", "actuators", "ladrc", "reference", "disturbance")


def parameter_names(ladrc_order: int = 2) -> tuple[str, ...]:
    """Every name a sample set may use."""
    base = Params()
    names = []
    for g in _GROUPS:
        obj = getattr(base, g)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                names.append(f"{g}.{f.name}")
    names += [f"x0.{s}" for s in layout.cl_states(ladrc_order)]
    return tuple(names)


def check_name(name: str, where: str = "parameter") -> str:
    """``name`` if it is a parameter a sweep can vary, else a ParameterError.

    Parameters
    ----------
    name : str
        A dotted name of :func:`parameter_names` (``"vehicle.V"``, ``"x0.z"``, ...).
    where : str, optional
        What names it, for the message.

    Returns
    -------
    str
        ``name``.

    Raises
    ------
    ParameterError
        ``name`` is not one of :func:`parameter_names`.
    """
    allowed = parameter_names()
    if name not in allowed:
        raise ParameterError(f"{where} {name!r}", name, f"one of {allowed}")
    return name


def base_value(base: Params, name: str) -> float:
    """The value of parameter ``name`` ("group.field") in ``base`` (not an initial state)."""
    g, f = check_name(name).split(".", 1)
    if g == "x0":
        raise ParameterError(name, "an initial state", "a Params field (group.field)")
    return float(getattr(getattr(base, g), f))


def relative_range(base: Params, name: str, rel: float) -> tuple[float, float]:
    """(low, high): the value of ``name`` in ``base`` times 1 -+ ``rel``, ordered (so a
    negative value works too)."""
    v = base_value(base, name)
    lo, hi = sorted((v * (1.0 - rel), v * (1.0 + rel)))
    return lo, hi
