"""The names a sweep varies: ``"group.field"`` of :class:`~hssv_casadi.model.params.Params` or
``"x0.<state>"`` of the closed-loop initial state, checked by name; their base values."""

from __future__ import annotations

import dataclasses

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params

_GROUPS = ("vehicle", "actuators", "ladrc", "reference", "disturbance")


def parameter_names(ladrc_order: int = 2) -> tuple[str, ...]:
    """Every name a sample set may use: the numeric Params fields and the initial states.

    Parameters
    ----------
    ladrc_order : int, optional
        The LADRC order (the number of LESO states among the ``x0.*`` names).

    Returns
    -------
    tuple of str
        ``"group.field"`` for every numeric field of the Params groups, then ``"x0.<state>"``
        for every closed-loop state.
    """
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
    """The value of parameter ``name`` (``"group.field"``) in ``base``.

    Parameters
    ----------
    base : Params
        The parameters to read.
    name : str
        A Params field of :func:`parameter_names` (not an initial state ``x0.*``).

    Returns
    -------
    float
        The value, in the field's SI unit.

    Raises
    ------
    ParameterError
        An unknown name, or an initial state.
    """
    g, f = check_name(name).split(".", 1)
    if g == "x0":
        raise ParameterError(name, "an initial state", "a Params field (group.field)")
    return float(getattr(getattr(base, g), f))


def relative_range(base: Params, name: str, rel: float) -> tuple[float, float]:
    """(low, high): the value of ``name`` in ``base`` times 1 -+ ``rel``, ordered.

    Ordered, so a negative value works too.

    Parameters
    ----------
    base : Params
        The parameters to read.
    name : str
        A Params field (``"group.field"``).
    rel : float
        The relative half-width (0.1 for +-10 %).

    Returns
    -------
    tuple of float
        (low, high), in the field's SI unit.

    Raises
    ------
    ParameterError
        An unknown name, or an initial state.
    """
    v = base_value(base, name)
    lo, hi = sorted((v * (1.0 - rel), v * (1.0 + rel)))
    return lo, hi
