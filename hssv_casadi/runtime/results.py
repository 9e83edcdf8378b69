"""The result of one closed-loop run: a frozen object with named columns."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..base import vectors as layout
from .metrics import summarize
from ..model.params import Params


@dataclass(frozen=True)
class SimResult:
    """One closed-loop trajectory, sampled every ``record_every`` steps.

    Attributes
    ----------
    time : numpy.ndarray
        (n,) recorded times [s].
    states : numpy.ndarray
        (n, nx_cl) closed-loop states (SI units, radians), columns ``state_names``.
    signals : numpy.ndarray
        (n, ns) signals at the same times, columns
        :data:`~hssv_casadi.base.vectors.SIGNALS` (units
        :data:`~hssv_casadi.base.vectors.SIGNAL_UNITS`).
    state_names : tuple of str
        The closed-loop states' names: plant, servo angles, LESO states.
    params : Params
        The parameters simulated.
    dt : float
        Integration step [s].
    record_every : int
        Steps between two recorded rows.
    extra : dict
        What a run adds (e.g. the MPC's ``extra["mpc"]``).
    aux : numpy.ndarray or None
        (n_ticks, n_aux) a sampled run's extra signals at its controller ticks (docs/sensors.md):
        the measurement the controller read (``meas_<channel>``) and its state after the tick
        (``xhat_<name>``); None for a continuous run. :meth:`signal` gives them held at the
        recorded times, :meth:`samples` at the ticks.
    aux_names, aux_units : tuple of str
        Their names and units.
    aux_every : int
        RK4 steps between two ticks (tick j at ``time[0] + j aux_every dt``).
    """

    time: np.ndarray
    states: np.ndarray
    signals: np.ndarray
    state_names: tuple[str, ...]
    params: Params
    dt: float
    record_every: int
    extra: dict = field(default_factory=dict)
    aux: np.ndarray | None = None
    aux_names: tuple[str, ...] = ()
    aux_units: tuple[str, ...] = ()
    aux_every: int = 1

    def samples(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(tick times [s], values) of a sampled run's ``meas_*`` or ``xhat_*`` signal at its
        controller ticks.

        Parameters
        ----------
        name : str
            One of ``aux_names``.

        Returns
        -------
        tuple of numpy.ndarray
            The ticks' times and the signal's values there (its unit: :meth:`unit`).
        """
        j = layout.index(self.aux_names, name, "sampled signal")
        t = self.time[0] + self.dt * self.aux_every * np.arange(self.aux.shape[0])
        return t, self.aux[:, j]

    def state(self, name: str) -> np.ndarray:
        """Column of a closed-loop state by name (e.g. ``"z"``, ``"zhat1"``), in its SI unit.

        Parameters
        ----------
        name : str
            One of ``state_names``.

        Returns
        -------
        numpy.ndarray
            The state at each recorded time.

        Raises
        ------
        ParameterError
            ``name`` is not one of ``state_names``.
        """
        return self.states[:, layout.index(self.state_names, name)]

    def signal(self, name: str) -> np.ndarray:
        """Column of a signal by name, in its unit (``vectors.SIGNAL_UNITS``).

        Parameters
        ----------
        name : str
            One of :data:`~hssv_casadi.base.vectors.SIGNALS` (``"delta_c"`` [rad],
            ``"planing_force"`` [N], ...).

        Returns
        -------
        numpy.ndarray
            The signal at the start of each recorded step.

        Raises
        ------
        ParameterError
            ``name`` is not a signal.
        """
        if name in self.aux_names:   # held from tick to tick
            rows = (np.arange(self.time.size) * self.record_every) // self.aux_every
            return self.aux[rows, self.aux_names.index(name)]
        return self.signals[:, layout.index(layout.SIGNALS, name)]

    def unit(self, name: str) -> str:
        """The unit of a state or signal of this result, by name (``meas_*``, ``xhat_*``
        included)."""
        if name in self.aux_names:
            return self.aux_units[self.aux_names.index(name)]
        return layout.units(name)

    def __getattr__(self, name: str) -> np.ndarray:
        # named arrays: res.z, res.w, res.delta_c_rate, res.planing_force, ...
        if name.startswith("_"):
            raise AttributeError(name)
        if name in layout.SIGNALS or name in self.aux_names:
            return self.signal(name)
        if name in self.state_names:
            return self.state(name)
        raise AttributeError(f"SimResult has no attribute or named array {name!r}; its named "
                             f"arrays: {', '.join(self.names())} (and time, states, signals, "
                             f"params, dt, record_every, summary, extra)")

    def names(self) -> tuple[str, ...]:
        """The named arrays of this result: its closed-loop states, then the signals that
        are not states (``res.z``, ``res.delta_f_rate``, ...)."""
        return tuple(self.state_names) + tuple(s for s in layout.SIGNALS
                                               if s not in self.state_names) + self.aux_names

    def __repr__(self) -> str:
        t = self.time
        span = f"t = {t[0]:g}..{t[-1]:g} s" if t.size else "no samples"
        return (f"SimResult({t.size} samples, {span}, dt = {self.dt:g} s, record_every = "
                f"{self.record_every}, named arrays: {', '.join(self.names())})")

    @cached_property
    def summary(self) -> dict:
        """The metrics of docs/model.md §9 (see :func:`hssv_casadi.runtime.metrics.summarize`)."""
        return summarize(self)
