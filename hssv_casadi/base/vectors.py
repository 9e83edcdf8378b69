"""The one place that owns the order of states, inputs, signals and parameters.

Every other module asks this one; nothing else spells out an index.

Plant state, in the paper's order (docs/model.md §1)::

    x = [z, w, q, theta]        z depth of the cavitator, positive down [m]
                                w body-normal velocity of the cavitator, positive down [m/s]
                                q pitch rate, positive nose-up [rad/s]
                                theta pitch angle, positive nose-up [rad]
    u = [delta_c, delta_f]      cavitator and fin deflections [rad]

The benchmark literature (Dzielski & Kurdila 2003, Vanek et al. 2007) orders the same model as
``[z, theta, w, q]`` and ``[delta_f, delta_c]``: :func:`to_benchmark_order` converts.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError

PLANT_STATES: tuple[str, ...] = ("z", "w", "q", "theta")
PLANT_STATE_UNITS: tuple[str, ...] = ("m", "m/s", "rad/s", "rad")
INPUTS: tuple[str, ...] = ("delta_c", "delta_f")
INPUT_UNITS: tuple[str, ...] = ("rad", "rad")

BENCHMARK_STATES: tuple[str, ...] = ("z", "theta", "w", "q")
BENCHMARK_INPUTS: tuple[str, ...] = ("delta_f", "delta_c")

#: The state the feedback gain K acts on: plant states then actuator angles.
FEEDBACK_STATES: tuple[str, ...] = PLANT_STATES + INPUTS

#: Exogenous inputs of the closed loop (used by its Jacobian ``hssv_cl_jac``).
CL_INPUTS: tuple[str, ...] = ("d_w", "r", "r_dot")
CL_INPUT_UNITS: tuple[str, ...] = ("m/s^2", "-", "1/s")

#: Per-step signals returned by the step and the simulation, at the start of each step.
SIGNALS: tuple[str, ...] = (
    "delta_c",          # applied cavitator angle [rad]
    "delta_f",          # applied fin angle [rad]
    "delta_c_rate",     # applied cavitator rate [rad/s]
    "delta_f_rate",     # applied fin rate [rad/s]
    "delta_c_rate_demand",  # cavitator rate before the rate limit [rad/s]
    "delta_f_rate_demand",  # fin rate before the rate limit [rad/s]
    "delta_c_cmd",      # cavitator command before the angle limit [rad]
    "delta_f_cmd",      # fin command before the angle limit [rad]
    "planing_force",    # Fp [N], positive down
    "immersion",        # h' (immersion depth in body radii) [-]
    "ladrc_u",          # LADRC extra command u [rad]
    "ladrc_y",          # LESO measured output Y [-]
    "reference",        # LADRC reference r(t) [-]
    "disturbance",      # additive acceleration on w' [m/s^2]
)


#: Units of :data:`SIGNALS`, in order ("-": dimensionless, or the units of the LADRC's Y).
SIGNAL_UNITS: tuple[str, ...] = ("rad", "rad", "rad/s", "rad/s", "rad/s", "rad/s", "rad", "rad",
                                 "N", "-", "rad", "-", "-", "m/s^2")


#: Prefixes of a sampled run's extra signals (docs/sensors.md): the measurement a channel gave
#: the controller, and the controller's state.
MEASUREMENT_PREFIX = "meas_"
ESTIMATE_PREFIX = "xhat_"


def sampled_signals(channels, channel_units, states, state_units):
    """(names, units) of a sampled run's extra signals: ``meas_<channel>`` per measured
    channel, then ``xhat_<state>`` per controller state, with their units.

    >>> sampled_signals(("depth",), ("m",), ("e_w",), ("m/s",))
    (('meas_depth', 'xhat_e_w'), ('m', 'm/s'))
    """
    names = tuple(MEASUREMENT_PREFIX + c for c in channels) + \
        tuple(ESTIMATE_PREFIX + s for s in states)
    return names, tuple(channel_units) + tuple(state_units)


def leso_states(order: int) -> tuple[str, ...]:
    """Names of the LESO states for a LADRC of relative order ``order`` (p + 1 states)."""
    return tuple(f"zhat{i + 1}" for i in range(order + 1))


def cl_states(order: int) -> tuple[str, ...]:
    """Closed-loop state: plant, actuator angles, LESO states."""
    return PLANT_STATES + INPUTS + leso_states(order)


def output_unit(output_row) -> str:
    """The unit of the LESO's output Y = output_row . [x, delta]: the unit of the one state
    it weighs when it weighs one (the depth presets: Y = z, metres), else "-" (a mixture of
    states, as the paper's Y = 3 K x, has no unit of its own)."""
    nonzero = [i for i, v in enumerate(output_row or ()) if v != 0.0]
    if len(nonzero) == 1:
        return (PLANT_STATE_UNITS + INPUT_UNITS)[nonzero[0]]
    return "-"


def _per_second(unit: str, k: int) -> str:
    if unit == "-" or k == 0:
        return unit
    return f"{unit}/s" if k == 1 else f"{unit}/s^{k}"


def units(name: str, output_row=None) -> str:
    """The unit of a closed-loop state or a signal, by name.

    Parameters
    ----------
    name : str
        A closed-loop state or a signal (:data:`SIGNALS`).
    output_row : sequence of float, optional
        The LADRC's output row: the LESO states z_hat_i, Y, the reference and u then carry
        the units of Y and its derivatives (:func:`output_unit`); without it "-".

    Returns
    -------
    str
        The unit ("-": dimensionless, or the LADRC's Y of no unit of its own).
    """
    y = output_unit(output_row)
    if name.startswith("zhat") and name[4:].isdigit():
        return _per_second(y, int(name[4:]) - 1)
    if name in ("ladrc_y", "reference"):
        return y
    table = dict(zip(PLANT_STATES + INPUTS, PLANT_STATE_UNITS + INPUT_UNITS))
    table.update(zip(SIGNALS, SIGNAL_UNITS))
    if name in table:
        return table[name]
    raise KeyError(f"{name!r} is not a closed-loop state or a signal")


# Raw parameter vector ``p`` of the generated functions. Each entry: (name, unit).
VEHICLE_FIELDS: tuple[tuple[str, str], ...] = (
    ("g", "m/s^2"), ("m", "-"), ("L", "m"), ("n", "-"), ("Rn", "m"), ("R", "m"),
    ("V", "m/s"), ("sigma", "-"), ("Cx0", "-"), ("rho", "kg/m^3"), ("s", "-"),
)
ACTUATOR_FIELDS: tuple[tuple[str, str], ...] = (
    ("omega_a", "rad/s"), ("delta_max", "rad"), ("rate_max", "rad/s"),
    ("limits_on", "-"), ("lag_on", "-"),
)
LADRC_SCALAR_FIELDS: tuple[tuple[str, str], ...] = (
    ("ladrc_on", "-"), ("b", "-"), ("omega_c", "rad/s"), ("omega_o", "rad/s"),
)
EXOGENOUS_FIELDS: tuple[tuple[str, str], ...] = (
    ("r_step", "-"), ("r_step_time", "s"), ("r_sin_amp", "-"), ("r_sin_omega", "rad/s"),
    ("d_amp", "m/s^2"), ("d_start", "s"), ("d_width", "s"),
)


#: Static anti-windup of the LESO (docs/saturation.md §6): rows = the LESO state it enters (the
#: input row z_hat_p, where b u enters, and the disturbance estimate z_hat_{p+1}), columns = the
#: dead-zone it feeds back (angle: delta_cmd - sat(delta_cmd); rate: demand - sat(demand)).
AW_ROWS: tuple[str, ...] = ("input", "disturbance")
AW_COLUMNS: tuple[str, ...] = ("angle_delta_c", "angle_delta_f", "rate_delta_c", "rate_delta_f")


def param_names() -> tuple[str, ...]:
    """Names of the raw runtime parameter vector, in order."""
    names = [n for n, _ in VEHICLE_FIELDS] + [n for n, _ in ACTUATOR_FIELDS]
    names += [f"K[{i},{j}]" for i in range(len(INPUTS)) for j in range(len(FEEDBACK_STATES))]
    names += [n for n, _ in LADRC_SCALAR_FIELDS]
    names += [f"c_y[{s}]" for s in FEEDBACK_STATES]
    names += [f"g_u[{u}]" for u in INPUTS]
    names += [f"delta_ff[{u}]" for u in INPUTS]
    names += [f"x_ref[{s}]" for s in FEEDBACK_STATES]
    names += [f"aw[{r},{c}]" for r in AW_ROWS for c in AW_COLUMNS]
    names += [n for n, _ in EXOGENOUS_FIELDS]
    return tuple(names)


N_PARAMS: int = len(param_names())


def index(names: tuple[str, ...], name: str, what: str = "name") -> int:
    """Index of ``name`` in ``names``; a :class:`~hssv_casadi.base.errors.ParameterError` naming
    ``what`` and the allowed names otherwise.

    >>> index(PLANT_STATES, "w")
    1
    """
    try:
        return names.index(name)
    except ValueError:
        raise ParameterError(what, name, f"one of {names}") from None


_STATE_PERM = [PLANT_STATES.index(s) for s in BENCHMARK_STATES]
_INPUT_PERM = [INPUTS.index(u) for u in BENCHMARK_INPUTS]


def to_benchmark_order(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Permute (A, B) from ``[z, w, q, theta]``/``[delta_c, delta_f]`` to the benchmark's
    ``[z, theta, w, q]``/``[delta_f, delta_c]``."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    return A[np.ix_(_STATE_PERM, _STATE_PERM)], B[np.ix_(_STATE_PERM, _INPUT_PERM)]


def from_benchmark_order(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`to_benchmark_order`."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    inv_s = np.argsort(_STATE_PERM)
    inv_u = np.argsort(_INPUT_PERM)
    return A[np.ix_(inv_s, inv_s)], B[np.ix_(inv_s, inv_u)]
