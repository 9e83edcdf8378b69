"""The sampled controller of a run, and the configuration the compiled loops read (docs/sensors.md).

:class:`SampledController` is the controller-only Function ``hssv_ctrl_<kind>`` (today
``linear``, :mod:`hssv_casadi.model.sampled_law`) with its flat parameters ``pc``, its rate
and its initial state. :func:`sampler_config` packs a sensor suite and a controller into the
vector ``sc`` of ``codegen/hssv_sampled.h``; :func:`measure` is the Python twin of the C
sensor model (the same operations in the same order, so the same bits), for the tests and
for Python-hosted loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model import noise, sampled_law
from ..model.sensors import CHANNELS, SensorSuite

#: Controller kinds the compiled loops fly (``hssv_ctrl_<kind>``).
KINDS: tuple[str, ...] = ("linear",)
#: Layout of sc (codegen/hssv_sampled.h).
SC_HEAD = 4 + sampled_law.NXH_MAX
SC_CH = 10
SC_LEN = SC_HEAD + sampled_law.NY_MAX * SC_CH
#: Relative tolerance of "the controller period is a whole number of RK4 steps": the
#: rounding of 1 / rate and of the division (a few ulps), far below one step.
PERIOD_RTOL = 1e-9


@dataclass(frozen=True, kw_only=True)
class SampledController:
    """A controller run at its sample instants from the measurements (docs/sensors.md §4).

    Parameters
    ----------
    pc : array_like
        The law's flat parameters (:func:`hssv_casadi.model.sampled_law.pack`).
    rate_hz : float
        The controller's sample rate [Hz] (the sensor suite's ``rate_hz``).
    nxh : int
        Entries of the controller state that are used (0 .. NXH_MAX), for the records.
    kind : str
        ``hssv_ctrl_<kind>``; one of :data:`KINDS`.
    xhat0 : sequence of float
        The controller's initial state (nxh entries; default zeros).
    state_names : sequence of str
        Names of the controller's state entries (default ``xhat0 .. xhat<nxh-1>``).
    state_units : sequence of str
        Their units (default "-").
    """

    pc: np.ndarray
    rate_hz: float
    nxh: int = 0
    kind: str = "linear"
    xhat0: tuple = ()
    state_names: tuple = ()
    state_units: tuple = ()
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError("controller.kind", self.kind, f"one of {KINDS} (the "
                                 f"controller-only Functions the compiled loops fly)")
        pc = np.array(self.pc, dtype=float).ravel()
        if pc.shape != (sampled_law.N_PC,) or not np.all(np.isfinite(pc)):
            raise ParameterError("controller.pc", np.shape(self.pc),
                                 f"{sampled_law.N_PC} finite numbers (sampled_law.pack)")
        pc.setflags(write=False)
        object.__setattr__(self, "pc", pc)
        if isinstance(self.nxh, bool) or not isinstance(self.nxh, int) \
                or not 0 <= self.nxh <= sampled_law.NXH_MAX:
            raise ParameterError("controller.nxh", self.nxh,
                                 f"an integer in [0, {sampled_law.NXH_MAX}]")
        r = self.rate_hz
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) \
                or not 1.0 <= r <= 1e6:
            raise ParameterError("controller.rate_hz", r, "a number in [1, 1e6] [Hz]")
        x0 = tuple(float(v) for v in self.xhat0) if len(self.xhat0) else (0.0,) * self.nxh
        if len(x0) != self.nxh or not all(math.isfinite(v) for v in x0):
            raise ParameterError("controller.xhat0", self.xhat0, f"{self.nxh} finite numbers")
        object.__setattr__(self, "xhat0", x0)
        names = tuple(self.state_names) or tuple(f"xhat{i}" for i in range(self.nxh))
        units = tuple(self.state_units) or ("-",) * self.nxh
        if len(names) != self.nxh or len(units) != self.nxh:
            raise ParameterError("controller.state_names", self.state_names,
                                 f"{self.nxh} names (and units)")
        object.__setattr__(self, "state_names", names)
        object.__setattr__(self, "state_units", units)


def controller_steps(rate_hz: float, dt: float) -> int:
    """RK4 steps of one controller period; refused unless 1 / rate_hz is a whole number (>= 1)
    of steps ``dt``."""
    ratio = 1.0 / (rate_hz * dt)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > PERIOD_RTOL * ratio:
        raise ParameterError("sample rate", rate_hz,
                             f"a rate whose period is a whole number of RK4 steps dt = {dt:g} s "
                             f"(1 / (rate dt) = {ratio:.6g})")
    return int(n)


def channel_constants(suite: SensorSuite, Ts: float) -> np.ndarray:
    """Per measurement the 10 constants of sc (codegen/hssv_sampled.h) at controller period
    ``Ts`` [s] (the whole steps' period): channel id, decimation, delay, white sigma, random
    walk step, Gauss-Markov a and b, initial bias sigma, quantum, noisy."""
    rows = []
    for c in suite.channels:
        tc = c.decimation * Ts
        sigma = c.noise_density * math.sqrt(1.0 / tc)
        rw = c.random_walk * math.sqrt(tc)
        if c.bias_instability > 0.0:
            a = math.exp(-tc / c.bias_time)
            b = c.bias_instability * math.sqrt(1.0 - a * a)
        else:
            a = b = 0.0
        noisy = float(c.noise_density > 0.0 or c.random_walk > 0.0 or c.bias_instability > 0.0)
        rows.append([CHANNELS.index(c.name), c.decimation, c.delay, sigma, rw, a, b,
                     c.bias_instability, c.quantum, noisy])
    return np.array(rows, dtype=float)


def sampler_config(suite: SensorSuite, controller: SampledController, dt: float) -> np.ndarray:
    """The vector sc of codegen/hssv_sampled.h for ``suite`` and ``controller`` at RK4 step
    ``dt`` (their rates equal, the period a whole number of steps: refused by name)."""
    if not isinstance(suite, SensorSuite):
        raise ParameterError("sensors", suite, "a SensorSuite")
    if not isinstance(controller, SampledController):
        raise ParameterError("controller", controller, "a SampledController")
    if controller.rate_hz != suite.rate_hz:
        raise ParameterError("controller.rate_hz", controller.rate_hz,
                             f"the sensor suite's rate {suite.rate_hz:g} Hz")
    nsub = controller_steps(suite.rate_hz, dt)
    sc = np.zeros(SC_LEN)
    ny = len(suite.channels)
    sc[0], sc[1], sc[2], sc[3] = ny, nsub, suite.imu_arm, controller.nxh
    sc[4:4 + controller.nxh] = controller.xhat0
    sc[SC_HEAD:SC_HEAD + ny * SC_CH] = channel_constants(suite, nsub * dt).ravel()
    return sc


def measure(consts: np.ndarray, seed: int, run: int, y_true: np.ndarray) -> np.ndarray:
    """The held measurements at the controller ticks 0 .. n-1: the Python twin of
    hssv_smp_channel (same operations, same order, same bits).

    Parameters
    ----------
    consts : numpy.ndarray
        (ny, 10) :func:`channel_constants`.
    seed, run : int
        The noise key.
    y_true : numpy.ndarray
        (n, NCH) the noise-free value of every channel (:data:`CHANNELS` order) at each tick.

    Returns
    -------
    numpy.ndarray
        (n, ny) the measurement the controller reads at each tick.
    """
    y_true = np.asarray(y_true, dtype=float)
    n = y_true.shape[0]
    out = np.zeros((n, consts.shape[0]))
    for i, c in enumerate(consts):
        cid, dec, delay = int(c[0]), int(c[1]), int(c[2])
        sigma, rw, a, b, s0, q, noisy = (float(v) for v in c[3:])
        brw = 0.0
        bgm = 0.0
        if noisy != 0.0 and s0 != 0.0:
            bgm = s0 * float(noise.normals(seed, run, 0, cid, noise.STREAM_INITIAL)[0])
        m_count = (n - 1) // dec + 1
        nrm = noise.normals(seed, run, np.arange(m_count), cid) if noisy != 0.0 else None
        ring: list[float] = []
        held = 0.0
        for k in range(n):
            if k % dec == 0:
                m = k // dec
                v = float(y_true[k, cid])
                if noisy != 0.0:   # n0 white, n1 Gauss-Markov, n2 random walk
                    n0, n1, n2 = float(nrm[m, 0]), float(nrm[m, 1]), float(nrm[m, 2])
                    v = v + brw + bgm + sigma * n0
                    if rw != 0.0:
                        brw = brw + rw * n2
                    if b != 0.0:
                        bgm = a * bgm + b * n1
                if q > 0.0:
                    v = q * float(np.rint(v / q))
                ring.append(v)
                held = ring[max(m - delay, 0)]
            out[k, i] = held
    return out


def sampled_signal_names(suite: SensorSuite, controller: SampledController):
    """(names, units) of a sampled run's extra signals: ``meas_<channel>`` per measurement,
    then ``xhat_<name>`` per controller state."""
    return layout.sampled_signals(suite.measurement_names(), suite.units(),
                                  controller.state_names, controller.state_units)
