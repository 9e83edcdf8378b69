"""The sensor suite: what the vehicle measures, at which rate, with which errors (docs/sensors.md).

A :class:`SensorSuite` is a tuple of :class:`Channel` (depth, pitch, pitch rate, normal
acceleration, servo angles) sampled by a controller running at ``rate_hz``. Each channel
samples every ``decimation``-th controller tick (zero-order hold between its samples), reports
the sample taken ``delay`` of its own samples earlier, and adds, per sample

- white noise of density ``noise_density`` [unit/sqrt(Hz)]: standard deviation
  ``noise_density * sqrt(fs)`` at the channel's sample rate ``fs`` (IEEE Std 952's one-sided
  density; the "NoiseDensity" of MATLAB's ``imuSensor``, the "angular/velocity random walk"
  of a datasheet once converted to per-sqrt(Hz));
- a bias random walk of density ``random_walk`` [unit/s/sqrt(Hz)] (``imuSensor``'s
  "RandomWalk", the Allan curve's rate random walk, slope +1/2): ``b += random_walk *
  sqrt(Ts_ch) * n`` each sample, starting at zero;
- a bias instability ``bias_instability`` [unit] (``imuSensor``'s "BiasInstability", the flat
  floor of the Allan deviation), modelled as a first-order Gauss-Markov bias of stationary
  standard deviation ``bias_instability`` and correlation time ``bias_time`` [s], discretised
  exactly (``b = a b + bias_instability sqrt(1 - a^2) n``, ``a = exp(-Ts_ch / bias_time)``),
  started from its stationary distribution;
- quantisation to a step ``quantum`` [unit] (round to the nearest multiple; 0: none).

The noise-free value of each channel is a CasADi expression of the plant state, the servo
angles and x' (:func:`measurement`). ``None`` as the suite (the default everywhere) means
ideal sensors: no sensor model at all, today's continuous loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import casadi as ca
import numpy as np

from ..base import schema
from ..base.errors import ParameterError

#: The channels a suite may hold, in the order a measurement vector lists them.
CHANNELS: tuple[str, ...] = ("depth", "pitch", "q", "accel", "delta_c", "delta_f", "w")
#: SI unit of each channel's value.
CHANNEL_UNITS: dict[str, str] = {"depth": "m", "pitch": "rad", "q": "rad/s",
                                 "accel": "m/s^2", "delta_c": "rad", "delta_f": "rad",
                                 "w": "m/s"}
#: What each channel measures (docs/sensors.md §1).
CHANNEL_MEANING: dict[str, str] = {
    "depth": "z, depth of the cavitator, positive down",
    "pitch": "theta, pitch angle, positive nose-up",
    "q": "pitch rate, positive nose-up",
    "accel": "specific force along body z at the IMU, positive down: "
             "w' - V q + l_imu q' - g",
    "delta_c": "cavitator servo angle", "delta_f": "fin servo angle",
    "w": "heave velocity of the cavitator: no sensor measures it; the channel exists for the "
         "full-state reference suite (tests, the sampled loop's convergence to the continuous)",
}

#: Largest measurement vector and controller state of the compiled sampled loop.
MAX_NY = 6
#: Largest ring buffer of a channel's delay, in its samples.
MAX_DELAY = 64
#: Sample rates the compiled loops accept [Hz].
RATE_RANGE = (1.0, 1.0e6)


def _real(name: str, value, lo: float = 0.0, hi: float = math.inf, lo_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(float(value)) or value < lo or value > hi \
            or (lo_open and value == lo):
        op = ">" if lo_open else ">="
        raise ParameterError(name, value, f"a finite number {op} {lo:g}"
                             + (f" and <= {hi:g}" if math.isfinite(hi) else ""))
    return float(value)


def _integer(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not lo <= value <= hi:
        raise ParameterError(name, value, f"an integer in [{lo}, {hi}]")
    return int(value)


@dataclass(frozen=True, kw_only=True)
class Channel:
    """One measured channel: what it measures, when, and its errors (SI units of the channel).

    Every field is checked on construction (:class:`~hssv_casadi.base.errors.ParameterError`
    naming ``Channel.<field>``, its value and what is allowed).
    """

    name: str
    """One of :data:`CHANNELS`."""
    decimation: int = 1
    """Samples every ``decimation``-th controller tick (rate = controller rate / decimation);
    zero-order hold between samples."""
    delay: int = 0
    """Latency in the channel's own samples (0 .. :data:`MAX_DELAY`): the value reported at a
    sample is the one taken ``delay`` samples earlier (before the first, the first)."""
    noise_density: float = 0.0
    """White noise density [unit/sqrt(Hz)]."""
    bias_instability: float = 0.0
    """Stationary standard deviation of the Gauss-Markov bias [unit]."""
    bias_time: float = 100.0
    """Correlation time of that bias [s]."""
    random_walk: float = 0.0
    """Bias random walk density [unit/s/sqrt(Hz)]."""
    quantum: float = 0.0
    """Quantisation step [unit] (0: none)."""
    source: str = ""
    """Where the values come from (a datasheet, or "assumption: ...")."""

    def __post_init__(self) -> None:
        if self.name not in CHANNELS:
            raise ParameterError("Channel.name", self.name, f"one of {CHANNELS}")
        _integer("Channel.decimation", self.decimation, 1, 1_000_000)
        _integer("Channel.delay", self.delay, 0, MAX_DELAY)
        for f in ("noise_density", "bias_instability", "random_walk", "quantum"):
            _real(f"Channel.{f}", getattr(self, f))
        _real("Channel.bias_time", self.bias_time, 0.0, lo_open=True)
        if not isinstance(self.source, str):
            raise ParameterError("Channel.source", self.source, "a string")

    @property
    def unit(self) -> str:
        """SI unit of the channel."""
        return CHANNEL_UNITS[self.name]

    @property
    def noise_free(self) -> bool:
        """True when the channel adds no noise, bias or quantisation."""
        return self.noise_density == 0.0 and self.bias_instability == 0.0 \
            and self.random_walk == 0.0 and self.quantum == 0.0

    def white_sigma(self, Ts: float) -> float:
        """Per-sample standard deviation of the white noise at controller period ``Ts`` [s]:
        ``noise_density * sqrt(fs)``, ``fs = 1 / (decimation Ts)``."""
        return self.noise_density * math.sqrt(1.0 / (self.decimation * Ts))


@dataclass(frozen=True, kw_only=True)
class SensorSuite:
    """The channels a sampled controller reads, and the controller's rate.

    Parameters
    ----------
    channels : tuple of Channel
        Distinct channels, in :data:`CHANNELS` order (at most :data:`MAX_NY`).
    rate_hz : float
        The controller's sample rate [Hz]; each channel samples at ``rate_hz / decimation``.
    imu_arm : float
        Distance of the IMU aft of the cavitator [m] (enters the accelerometer only).
    """

    channels: tuple[Channel, ...]
    rate_hz: float = 1000.0
    imu_arm: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        chans = tuple(self.channels) if isinstance(self.channels, (tuple, list)) else None
        if not chans or not all(isinstance(c, Channel) for c in chans):
            raise ParameterError("SensorSuite.channels", self.channels,
                                 "a non-empty tuple of Channel")
        names = [c.name for c in chans]
        if len(chans) > MAX_NY or len(set(names)) != len(names) \
                or names != sorted(names, key=CHANNELS.index):
            raise ParameterError("SensorSuite.channels", names,
                                 f"at most {MAX_NY} distinct channels in the order {CHANNELS}")
        object.__setattr__(self, "channels", chans)
        _real("SensorSuite.rate_hz", self.rate_hz, *RATE_RANGE)
        _real("SensorSuite.imu_arm", self.imu_arm, -100.0, 100.0)

    @property
    def Ts(self) -> float:
        """Controller period [s]."""
        return 1.0 / self.rate_hz

    def measurement_names(self) -> tuple[str, ...]:
        """Names of the measurement vector's entries, in order."""
        return tuple(c.name for c in self.channels)

    def units(self) -> tuple[str, ...]:
        """SI units of the measurement vector's entries."""
        return tuple(c.unit for c in self.channels)

    @property
    def noise_free(self) -> bool:
        """True when no channel adds noise, bias or quantisation."""
        return all(c.noise_free for c in self.channels)

    def noise_covariance(self, Ts: float | None = None, quantisation: bool = True) -> np.ndarray:
        """The discrete white-noise covariance of one measurement (diagonal, ny x ny).

        Entry j is ``noise_density_j^2 * fs_j`` with ``fs_j = 1 / (decimation_j Ts)`` (a white
        noise of one-sided density N sampled at fs has variance N^2 fs per sample), plus
        ``quantum_j^2 / 12`` (the uniform rounding error) when ``quantisation``. The biases are
        not white and are not in it (a filter that needs them augments its state).

        Parameters
        ----------
        Ts : float, optional
            Controller period [s]; default ``1 / rate_hz``.
        quantisation : bool
            Add the rounding variance ``quantum^2 / 12``.

        Returns
        -------
        numpy.ndarray
            R [unit^2], diagonal.
        """
        Ts = self.Ts if Ts is None else _real("Ts", Ts, 0.0, lo_open=True)
        var = [c.white_sigma(Ts) ** 2 + (c.quantum ** 2 / 12.0 if quantisation else 0.0)
               for c in self.channels]
        return np.diag(var)

    def with_rate(self, rate_hz: float) -> "SensorSuite":
        """The same channels at another controller rate."""
        return replace(self, rate_hz=rate_hz)

    def ideal(self) -> "SensorSuite":
        """The same channels, rates and delays with no noise, bias or quantisation."""
        clean = tuple(replace(c, noise_density=0.0, bias_instability=0.0, random_walk=0.0,
                              quantum=0.0, source="ideal") for c in self.channels)
        return replace(self, channels=clean)


# --------------------------------------------------------------------------------------------
# Default channels, from named sensors (docs/sensors.md §2)

_DEG = math.pi / 180.0
_G0 = 9.80665

#: Default channel of each kind. Depth: Keller Series 33X (PAA-33X, 10 bar range, about
#: 100 m of water): resolution 0.002 % FS = 0.2 mbar = 2.0 mm of water. Gyro and accelerometer:
#: Analog Devices ADIS16495-1 (tactical MEMS IMU, +-125 deg/s): angular random walk
#: 0.12 deg/sqrt(h) = 0.002 deg/s/sqrt(Hz), in-run bias stability 0.8 deg/h, 16-bit LSB
#: 0.00625 deg/s; velocity random walk 0.008 m/s/sqrt(h), in-run bias stability 3.2 micro-g,
#: 16-bit LSB 0.25 mg. Servo angles: ams AS5048A 14-bit magnetic encoder (2 pi / 16384).
DEFAULT_CHANNELS: dict[str, Channel] = {
    # the depth quantum: 0.2 mbar = 20 Pa of sea water (1025 kg/m^3) [m]
    "depth": Channel(name="depth", noise_density=3.0e-4, quantum=20.0 / (1025.0 * 9.81),
                     source="Keller 33X (10 bar): 0.002 % FS resolution = 2.0 mm quantum; "
                            "assumption: white noise 0.3 mm/sqrt(Hz) (9.5 mm rms at 1 kHz, "
                            "the issue's 1 cm; flow noise at 75 m/s dominates the transducer's)"),
    "pitch": Channel(name="pitch", noise_density=0.1 * _DEG / math.sqrt(1000.0),
                     source="assumption: an attitude solution of 0.1 deg rms at 1 kHz (the "
                            "issue's study value; no HSSV source gives it)"),
    "q": Channel(name="q", noise_density=0.002 * _DEG, bias_instability=0.8 * _DEG / 3600.0,
                 quantum=0.00625 * _DEG,
                 source="ADIS16495-1 gyro: ARW 0.12 deg/sqrt(h), bias stability 0.8 deg/h, "
                        "16-bit LSB 0.00625 deg/s; rate random walk not on the datasheet (0)"),
    "accel": Channel(name="accel", noise_density=0.008 / 60.0,
                     bias_instability=3.2e-6 * _G0, quantum=0.25e-3 * _G0,
                     source="ADIS16495 accelerometer: VRW 0.008 m/s/sqrt(h), bias stability "
                            "3.2 micro-g, 16-bit LSB 0.25 mg; random walk not on the datasheet"),
    "delta_c": Channel(name="delta_c", quantum=2.0 * math.pi / 16384.0,
                       source="ams AS5048A 14-bit encoder: quantisation only (assumption)"),
    "delta_f": Channel(name="delta_f", quantum=2.0 * math.pi / 16384.0,
                       source="ams AS5048A 14-bit encoder: quantisation only (assumption)"),
    "w": Channel(name="w", source="not a sensor: the full-state reference suite only"),
}


def suite(names, rate_hz: float = 1000.0, imu_arm: float = 0.0, **overrides) -> SensorSuite:
    """A suite of the default channels ``names`` (a sequence or "a,b,c" / "a+b+c") at
    ``rate_hz``; ``overrides``: ``{channel: {field: value}}`` replacing default fields."""
    if isinstance(names, str):
        names = [n.strip() for n in names.replace("+", ",").split(",") if n.strip()]
    names = list(names)
    for n in names:
        if n not in CHANNELS:
            raise ParameterError("channels", n, f"channels among {CHANNELS}")
    for n in overrides:
        if n not in names:
            raise ParameterError(n, "overrides",
                                 f"overrides only of the suite's channels {names}")
    ordered = sorted(set(names), key=CHANNELS.index)
    chans = tuple(replace(DEFAULT_CHANNELS[n], **overrides.get(n, {})) for n in ordered)
    return SensorSuite(channels=chans, rate_hz=rate_hz, imu_arm=imu_arm, name="+".join(ordered))


#: The named suites of the sensor study (default channels, 1 kHz).
SUITES: dict[str, SensorSuite] = {
    key: suite(key) for key in ("depth", "depth+pitch", "depth+pitch+q", "depth+pitch+q+accel")
}


# --------------------------------------------------------------------------------------------
# The noise-free measurement


def measurement(names, x, delta, x_dot=None, *, V=None, g=None, imu_arm=0.0):
    """The noise-free measurement of channels ``names`` as a CasADi expression.

    Parameters
    ----------
    names : sequence of str or SensorSuite
        Channels (:data:`CHANNELS`), in the order of the vector returned.
    x : casadi.SX
        Plant state [z, w, q, theta].
    delta : casadi.SX
        Servo angles [delta_c, delta_f] [rad].
    x_dot : casadi.SX, optional
        x' of the plant (needed by "accel").
    V, g : casadi.SX or float, optional
        Forward speed [m/s] and the gravity acceleration on w' [m/s^2] (needed by "accel";
        the model's ``gravity[0]``, so that a body in free fall reads 0).
    imu_arm : float or casadi.SX
        IMU position aft of the cavitator [m].

    Returns
    -------
    casadi.SX
        The measurement vector; "accel" is the specific force along body z, positive down,
        ``w' - V q + imu_arm q' - g`` (docs/sensors.md §1).
    """
    if isinstance(names, SensorSuite):
        imu_arm = names.imu_arm
        names = names.measurement_names()
    rows = []
    for n in names:
        if n == "depth":
            rows.append(x[0])
        elif n == "pitch":
            rows.append(x[3])
        elif n == "q":
            rows.append(x[2])
        elif n == "accel":
            if x_dot is None or V is None or g is None:
                raise ParameterError("measurement(accel)", None, "x_dot, V and g given")
            rows.append(x_dot[1] - V * x[2] + imu_arm * x_dot[2] - g)
        elif n == "delta_c":
            rows.append(delta[0])
        elif n == "delta_f":
            rows.append(delta[1])
        elif n == "w":
            rows.append(x[1])
        else:
            raise ParameterError("measurement", n, f"one of {CHANNELS}")
    return ca.vertcat(*rows)


# --------------------------------------------------------------------------------------------
# The [sensors] TOML table

_CHANNEL_TABLE = schema.Table({
    "decimation": schema.Integer(1, 1_000_000), "delay": schema.Integer(0, MAX_DELAY),
    "noise_density": schema.Real(0.0), "bias_instability": schema.Real(0.0),
    "bias_time": schema.POSITIVE, "random_walk": schema.Real(0.0),
    "quantum": schema.Real(0.0), "source": schema.Text(max_chars=500),
})

#: The ``[sensors]`` table of a scenario file: ``channels`` ("depth,pitch,q" or a list, or a
#: key of :data:`SUITES`), ``rate_hz``, ``imu_arm``, ``ideal`` (drop every error),
#: ``noise_seed`` (read by the scenario, :func:`noise_seed_of`), and one sub-table per channel
#: overriding its default fields (``[sensors.q] noise_density = ...``).
SENSORS_TABLE = schema.Table(
    {"channels": schema.OneOf((schema.Text(max_chars=200),
                               schema.ListOf(schema.Text(CHANNELS), 1, MAX_NY)),
                              "a string \"depth,pitch,q\" or a list of channel names"),
     "rate_hz": schema.Real(*RATE_RANGE), "imu_arm": schema.Real(-100.0, 100.0),
     "ideal": schema.Flag(), "noise_seed": schema.Integer(0, 2**63 - 1),
     **{n: _CHANNEL_TABLE for n in CHANNELS}},
    required=("channels",))


def parse_sensors_table(data, file: str = "<sensors>", field_name: str = "sensors") \
        -> SensorSuite:
    """The :class:`SensorSuite` of a parsed ``[sensors]`` table, checked against
    :data:`SENSORS_TABLE` (a FileFormatError naming the file, the field, the value and what
    is allowed)."""
    d = schema.check(SENSORS_TABLE, data, file, field_name)
    with schema.in_file(file, field_name):
        overrides = {n: d[n] for n in CHANNELS if n in d}
        s = suite(d["channels"], rate_hz=d.get("rate_hz", 1000.0),
                  imu_arm=d.get("imu_arm", 0.0), **overrides)
    return s.ideal() if d.get("ideal", False) else s


def noise_seed_of(data, file: str = "<sensors>", field_name: str = "sensors") -> int:
    """The ``noise_seed`` of a ``[sensors]`` table (0 when absent), checked."""
    return schema.check(SENSORS_TABLE, data, file, field_name).get("noise_seed", 0)


def channel_fields() -> tuple[str, ...]:
    """The fields of :class:`Channel` a table may override."""
    return tuple(f.name for f in fields(Channel) if f.name != "name")

