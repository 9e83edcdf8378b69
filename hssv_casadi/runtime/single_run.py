"""Closed-loop simulation with the compiled library: inputs checked, results as frozen objects.

>>> import hssv_casadi as hc
>>> res = hc.simulate(hc.Params(K=hc.pole_placement_gain()), t_final=0.1)
>>> res.state("z").shape
(1001,)
"""

from __future__ import annotations

from ..model.params import Params
from .library import load_compiled
from .results import SimResult
from .run_config import RunConfig


def simulate(params: Params, config: RunConfig | None = None, *, model=None,
             **options) -> SimResult:
    """Simulate the closed loop with fixed-step RK4 in the compiled library (one C call).

    Parameters
    ----------
    params : Params
        Vehicle, actuators, controller, reference and disturbance of the run.
    config : RunConfig, optional
        What the run does (:class:`~hssv_casadi.runtime.run_config.RunConfig`, the one run
        configuration of every path); its defaults when None.
    model : CompiledModel, optional
        The library to run on; default :func:`hssv_casadi.load_compiled` of ``generated/``.
    **options
        Fields of :class:`~hssv_casadi.runtime.run_config.RunConfig` that override
        ``config``'s (an unknown name is refused):
        x0 : sequence of float, optional
            The 4 plant states [z [m], w [m/s], q [rad/s], theta [rad]] (actuators and observer
            start at zero) or the full closed-loop state (``CompiledModel.cl_states`` order).
        t_final : float, optional
            End time [s], > ``t0``.
        dt : float, optional
            RK4 step [s], > 0; must divide ``t_final - t0`` and resolve the fastest mode.
        t0 : float, optional
            Start time [s] (the reference and disturbance are functions of absolute time).
        record_every : int, optional
            Keep every k-th step (k divides the number of steps).
        bounds : dict, optional
            Per-state sane bound on ``|x|`` (state name -> bound, in the state's SI unit),
            overriding :data:`~hssv_casadi.runtime.DEFAULT_BOUNDS`.
        profile : Profile, dict or KnotTable, optional
            None, a :class:`hssv_casadi.model.profiles.Profile` (V, sigma, depth set point
            along the run, the controller of ``params`` flown unchanged), a dict of its tables,
            or a :class:`hssv_casadi.model.profiles.KnotTable` (e.g. a scheduled controller from
            :mod:`hssv_casadi.control.scheduling`); docs/envelope.md. A constant one runs the
            constant-parameter loop (bit for bit the run without a profile).
        locate_switches : bool, optional
            Split a step where the right-hand side has a jump (reference step, pulse edges) or
            a corner (planing onset, angle and rate clips), so that RK4 keeps its order across
            them (docs/envelope.md §4); constant parameters only, with or without
            ``cavity_memory`` (then the memory's own immersion corner, §5). Off by default.
        cavity_memory : bool, optional
            The immersion uses the cavity centreline the cavitator laid down one delay L/V
            earlier (docs/envelope.md §5); constant parameters, ``dt`` below the delay. Off by
            default (the memoryless immersion of docs/model.md §4).
        servos : str or None, optional
            Override of the servo mode (``Params.actuators.mode``); None keeps it.
        sensors : SensorSuite or None, optional
            What a sampled ``controller`` measures (docs/sensors.md); None (the default):
            ideal sensors, today's continuous loop bit for bit.
        controller : SampledController or None, optional
            The sampled controller flown on ``sensors`` (its command held between its
            samples); constant parameters only (no varying profile, memory or located steps).
        noise_seed, noise_run : int, optional
            The sensor noise's key (seed, run index).

    Returns
    -------
    SimResult
        The recorded trajectory (time [s], states, signals in SI units and radians) with
        its metrics (``summary``).

    Raises
    ------
    ParameterError
        Bad input, before any work.
    SimulationDiverged
        A state left its bound or became NaN/Inf: names the time and the state.
    """
    cfg = RunConfig.of(config, **options)   # refused before the library is loaded
    if model is None:
        model = load_compiled()
    return model.simulate(params, cfg)
