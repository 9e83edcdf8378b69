"""Counter-based sensor noise: Philox4x64-10 and a fixed transform to normals (docs/sensors.md §3).

The generator is the Philox4x64-10 block cipher of Salmon et al. (2011) exactly as numpy's
:class:`numpy.random.Philox` defines it (``philox_block(c, k)`` is the first block numpy's
Philox gives with ``key = k`` and counter ``c - 1``: numpy increments its counter before it
encrypts). The key is ``(seed, run index)``; the counter ``(sample, channel, stream, 0)``: so
the noise of a sample depends on nothing but these four integers, and a single run, the scalar
batch, the SIMD batch, a chunk of a sweep on any worker give the same numbers bit for bit. The
C twin is ``codegen/hssv_philox.h``.

Normals: each block's four 64-bit words become four uniforms ``u = (x >> 11) 2^-53`` and two
Box-Muller pairs ``r = sqrt(-2 log(1 - u_a))``, ``(r cos(2 pi u_b), r sin(2 pi u_b))``;
``1 - u_a`` is exact and in (0, 1]. ``log``, ``cos``, ``sin`` are the C library's (Python's
:mod:`math` calls them; numpy's vectorised ones may differ in the last bit), ``sqrt`` is IEEE.
"""

from __future__ import annotations

import math

import numpy as np

from ..base.errors import ParameterError

#: Philox4x64 multipliers and Weyl key increments (Random123, numpy).
M0, M1 = 0xD2E7470EE14C6C93, 0xCA5A826395121157
W0, W1 = 0x9E3779B97F4A7C15, 0xBB67AE8584CAA73B
ROUNDS = 10
_MASK = (1 << 64) - 1
_TWO_PI = 2.0 * math.pi
_INV53 = 2.0 ** -53

#: Counter word 2 ("stream") of the draws: the per-sample errors, and the initial biases.
STREAM_SAMPLE, STREAM_INITIAL = 0, 1


def _mulhilo(a: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(hi, lo) 64-bit words of a * m (a uint64 array, m a 64-bit constant), exactly."""
    a = a.astype(np.uint64)
    mask32 = np.uint64(0xFFFFFFFF)
    s32 = np.uint64(32)
    a_lo, a_hi = a & mask32, a >> s32
    m_lo, m_hi = np.uint64(m & 0xFFFFFFFF), np.uint64(m >> 32)
    ll = a_lo * m_lo
    lh = a_lo * m_hi
    hl = a_hi * m_lo
    hh = a_hi * m_hi
    mid = (ll >> s32) + (lh & mask32) + (hl & mask32)
    lo = (ll & mask32) | ((mid & mask32) << s32)
    hi = hh + (lh >> s32) + (hl >> s32) + (mid >> s32)
    return hi, lo


def philox_block(counter, key) -> np.ndarray:
    """Philox4x64-10 of ``counter`` (..., 4) under ``key`` (..., 2): uint64 (..., 4).

    Parameters
    ----------
    counter : array_like of int
        Counter words, last axis 4 (broadcast against ``key``).
    key : array_like of int
        Key words, last axis 2.

    Returns
    -------
    numpy.ndarray
        The four output words of each block (uint64).
    """
    ctr = np.array(counter, dtype=np.uint64)
    k = np.array(key, dtype=np.uint64)
    if ctr.shape[-1:] != (4,) or k.shape[-1:] != (2,):
        raise ParameterError("philox_block", (ctr.shape, k.shape),
                             "a counter of 4 words and a key of 2 words (last axis)")
    c0, c1, c2, c3 = (ctr[..., i] for i in range(4))
    k0, k1 = k[..., 0], k[..., 1]
    with np.errstate(over="ignore"):
        for r in range(ROUNDS):
            if r:
                k0 = k0 + np.uint64(W0)
                k1 = k1 + np.uint64(W1)
            hi0, lo0 = _mulhilo(c0, M0)
            hi1, lo1 = _mulhilo(c2, M1)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return np.stack(np.broadcast_arrays(c0, c1, c2, c3), axis=-1)


def key_of(seed: int, run: int) -> tuple[int, int]:
    """The Philox key of run ``run`` of noise seed ``seed`` (both 0 .. 2^64 - 1)."""
    for name, v in (("noise_seed", seed), ("run index", run)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= _MASK:
            raise ParameterError(name, v, "an integer in [0, 2^64 - 1]")
    return int(seed), int(run)


def normals_of_words(words) -> np.ndarray:
    """The four normals of each block of four words (..., 4) -> float (..., 4): Box-Muller on
    53-bit uniforms, with the C library's log, cos and sin (bitwise the C twin's)."""
    w = np.asarray(words, dtype=np.uint64)
    u = (w >> np.uint64(11)).astype(np.float64) * _INV53     # exact: 53-bit integers
    flat = u.reshape(-1, 4)
    out = np.empty_like(flat)
    log, sqrt, cos, sin = math.log, math.sqrt, math.cos, math.sin
    for i, (ua, ub, uc, ud) in enumerate(flat.tolist()):
        r1 = sqrt(-2.0 * log(1.0 - ua))
        r2 = sqrt(-2.0 * log(1.0 - uc))
        a1, a2 = _TWO_PI * ub, _TWO_PI * ud
        out[i] = (r1 * cos(a1), r1 * sin(a1), r2 * cos(a2), r2 * sin(a2))
    return out.reshape(u.shape)


def normals(seed: int, run: int, sample, channel, stream: int = STREAM_SAMPLE) -> np.ndarray:
    """The four normals of (seed, run) at counter (sample, channel, stream, 0).

    Parameters
    ----------
    seed, run : int
        The key: the noise seed and the run's index in its batch or sweep.
    sample : int or array_like of int
        The channel's sample index (>= 0).
    channel : int
        The channel's index in :data:`hssv_casadi.model.sensors.CHANNELS`.
    stream : int
        :data:`STREAM_SAMPLE` (per-sample errors) or :data:`STREAM_INITIAL` (initial bias).

    Returns
    -------
    numpy.ndarray
        float (..., 4): white noise, Gauss-Markov bias, bias random walk, spare (the
        compiled loop computes the second Box-Muller pair only for a random walk).
    """
    key = key_of(seed, run)
    s = np.asarray(sample, dtype=np.uint64)
    ctr = np.stack(np.broadcast_arrays(s, np.uint64(channel), np.uint64(stream),
                                       np.uint64(0)), axis=-1)
    return normals_of_words(philox_block(ctr, np.array(key, dtype=np.uint64)))
