"""The sensor suite, the counter-based generator and the sampled law's packer (docs/sensors.md),
in process (no compiled library)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.linear.trim import trim
from hssv_casadi.base.errors import FileFormatError, ParameterError
from hssv_casadi.model import noise, sampled_law, sensors
from hssv_casadi.model.functions import build
from hssv_casadi.runtime import sampled

pytestmark = pytest.mark.unit


def test_philox_is_numpys_philox(rng):
    """philox_block(c, k) is the first block numpy's Philox gives from counter c - 1 (it
    increments before it encrypts), for random 64-bit counters and keys."""
    for _ in range(50):
        c = [int(v) for v in rng.integers(0, 2**63, 4, dtype=np.int64)]
        c[0] = c[0] * 2 + 1       # the full 64-bit range, and c[0] >= 1 (no borrow below)
        k = [int(v) * 2 + 1 for v in rng.integers(0, 2**63, 2, dtype=np.int64)]
        g = np.random.Philox(key=np.array(k, dtype=np.uint64))
        st = g.state
        st["state"]["counter"] = np.array([c[0] - 1] + c[1:], dtype=np.uint64)
        g.state = st
        np.testing.assert_array_equal(noise.philox_block(c, k), g.random_raw(4))


def test_normals_are_box_muller_of_the_blocks():
    """The transform: u = (x >> 11) 2^-53, r = sqrt(-2 log(1 - u_a)), (r cos 2 pi u_b,
    r sin 2 pi u_b), written here once more from the words; and the stream is standard
    normal (mean and variance of 40 000 draws within 5 standard errors)."""
    w = noise.philox_block([[s, 3, 0, 0] for s in range(10_000)], [11, 2])
    n = noise.normals(11, 2, np.arange(10_000), 3)
    u = [(int(v) >> 11) * 2.0**-53 for v in w[17]]
    r1, r2 = math.sqrt(-2 * math.log(1 - u[0])), math.sqrt(-2 * math.log(1 - u[2]))
    ref = [r1 * math.cos(2 * math.pi * u[1]), r1 * math.sin(2 * math.pi * u[1]),
           r2 * math.cos(2 * math.pi * u[3]), r2 * math.sin(2 * math.pi * u[3])]
    assert n[17].tolist() == ref
    flat = n.ravel()
    se = 1 / math.sqrt(flat.size)
    assert abs(flat.mean()) < 5 * se and abs(flat.var() - 1) < 5 * math.sqrt(2) * se


def test_a_channels_stream_depends_on_its_counter_only():
    a = noise.normals(5, 9, np.arange(20), 2)
    assert np.array_equal(a[7:], noise.normals(5, 9, np.arange(7, 20), 2))
    assert not np.array_equal(a, noise.normals(5, 10, np.arange(20), 2))   # run index
    assert not np.array_equal(a, noise.normals(5, 9, np.arange(20), 3))    # channel


def test_channel_and_suite_validation_names_the_field():
    with pytest.raises(ParameterError, match="Channel.delay"):
        sensors.Channel(name="q", delay=65)
    with pytest.raises(ParameterError, match="Channel.noise_density"):
        sensors.Channel(name="q", noise_density=-1.0)
    with pytest.raises(ParameterError, match="Channel.name"):
        sensors.Channel(name="gps")
    with pytest.raises(ParameterError, match="SensorSuite.rate_hz"):
        sensors.suite("depth", rate_hz=0.0)
    with pytest.raises(ParameterError, match="SensorSuite.channels"):
        sensors.SensorSuite(channels=(sensors.DEFAULT_CHANNELS["q"],
                                      sensors.DEFAULT_CHANNELS["depth"]))
    assert set(sensors.SUITES) == {"depth", "depth+pitch", "depth+pitch+q",
                                   "depth+pitch+q+accel"}
    assert sensors.MAX_NY == sampled_law.NY_MAX


def test_noise_covariance_is_density_squared_times_rate():
    s = sensors.suite("depth,q", rate_hz=500.0, q={"decimation": 2})
    R = s.noise_covariance()
    d, q = s.channels
    assert R[0, 0] == pytest.approx(d.noise_density**2 * 500.0 + d.quantum**2 / 12, rel=1e-14)
    assert R[1, 1] == pytest.approx(q.noise_density**2 * 250.0 + q.quantum**2 / 12, rel=1e-14)
    assert s.ideal().noise_covariance().sum() == 0.0


def test_sensors_table_is_checked_by_schema():
    s = sensors.parse_sensors_table({"channels": "depth,pitch,q", "rate_hz": 200,
                                     "q": {"delay": 2}}, "f.toml")
    assert s.measurement_names() == ("depth", "pitch", "q") and s.channels[2].delay == 2
    with pytest.raises(FileFormatError, match="f.toml: sensors.rate_hz"):
        sensors.parse_sensors_table({"channels": "depth", "rate_hz": "fast"}, "f.toml")
    with pytest.raises(FileFormatError, match="sensors.q.dely"):
        sensors.parse_sensors_table({"channels": "q", "q": {"dely": 1}}, "f.toml")
    with pytest.raises(FileFormatError, match="sensors.channels"):
        sensors.parse_sensors_table({"channels": "depth,gps"}, "f.toml")


def test_accelerometer_reads_specific_force():
    """At rest with zero deflections the body falls: it reads 0; at level-flight trim the
    flow carries it: it reads -g (specific force along body z, positive down)."""
    f = build()
    P = hc.Params()
    pd = f["hssv_derive"](P.to_vector())
    y0, _ = f["hssv_meas"](np.zeros(9), 0.0, [0.0, 0.0], pd, 0.0)
    accel = sensors.CHANNELS.index("accel")
    assert abs(float(y0[accel])) < 1e-12
    tr = trim(P)
    x = np.zeros(9)
    x[4:6] = tr.delta_c, tr.delta_f
    y1, _ = f["hssv_meas"](x, 0.0, [tr.delta_c, tr.delta_f], pd, 0.0)
    assert float(y1[accel]) == pytest.approx(-P.vehicle.g, abs=1e-9)


def test_law_and_packer():
    rng = np.random.default_rng(3)
    ny, nxh = 3, 4
    blocks = dict(u0=rng.normal(size=2), y0=rng.normal(size=ny),
                  Ac=rng.normal(size=(nxh, nxh)), By=rng.normal(size=(nxh, ny)),
                  Br=rng.normal(size=(nxh, 2)), Bu=rng.normal(size=(nxh, 2)),
                  Cu=rng.normal(size=(2, nxh)), Dy=rng.normal(size=(2, ny)),
                  Dr=rng.normal(size=(2, 2)), cx=rng.normal(size=nxh))
    pc = sampled_law.pack(ny=ny, nxh=nxh, **blocks)
    y, r, xh = rng.normal(size=ny), rng.normal(size=2), rng.normal(size=nxh)
    dy = y - blocks["y0"]
    u = blocks["u0"] + blocks["Cu"] @ xh + blocks["Dy"] @ dy + blocks["Dr"] @ r
    xn = blocks["Ac"] @ xh + blocks["By"] @ dy + blocks["Br"] @ r + blocks["Bu"] @ (
        u - blocks["u0"]) + blocks["cx"]
    f = build()["hssv_ctrl_linear"]
    ypad = np.r_[y, np.zeros(sampled_law.NY_MAX - ny)]
    xpad = np.r_[xh, np.zeros(sampled_law.NXH_MAX - nxh)]
    uc, xc = f(ypad, r, xpad, pc)
    # tolerance: the same sums in another order, about 10 ulps of numbers of order 10
    np.testing.assert_allclose(np.array(uc).ravel(), u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(xc).ravel(), np.r_[xn, np.zeros(4)], rtol=0, atol=1e-12)
    assert isinstance(f, ca.Function) and f.name_in() == ["y", "r", "xhat", "pc"]
    with pytest.raises(ParameterError, match="pc.Ac"):
        sampled_law.pack(ny=ny, nxh=nxh, Ac=np.eye(3))


def test_controller_period_must_be_whole_steps():
    assert sampled.controller_steps(500.0, 1e-4) == 20
    with pytest.raises(ParameterError, match="sample rate"):
        sampled.controller_steps(3000.0, 1e-4)
