"""Per-env random streams for turbulence and sensor noise (no gymnasium).

Each env owns a xoshiro256++ generator (Blackman & Vigna, "Scrambled linear pseudorandom
number generators", ACM TOMS 2021): 256 bits of state, seeded at every seeded reset from the
env's seed. Standard normals come in pairs from Marsaglia's polar method (no trigonometric
functions). The compiled step draws from the streams in place, in parallel and without
Python calls, with ``kernel.next_uint64`` / ``uniform`` / ``normal_pair``; the functions here
are the same generator in numpy, for the numpy step and for resets. Both give identical
uniforms, and normals equal to libm round-off. (The compiled versions live in kernel.py
because numba refreshes a cached function only when its own file changes.)
"""

from __future__ import annotations

import numpy as np

from flexlaunch_env.beam import FloatArray

STATE_WORDS = 4
INV_2_53 = 2.0**-53


def seed_state(rng: np.random.Generator) -> np.ndarray:
    """A fresh 256-bit state (4,) uint64 drawn from ``rng`` (all-zero, the one bad state, is redrawn)."""
    while True:
        state = rng.integers(0, 2**64, size=STATE_WORDS, dtype=np.uint64)
        if state.any():
            return state


def _next_uint64_rows(state: np.ndarray) -> np.ndarray:
    """``next_uint64`` for every row of state (n, 4) at once (uint64 arithmetic wraps, as in C)."""
    s0, s1, s2, s3 = (state[:, i].copy() for i in range(STATE_WORDS))
    result = _rotl_rows(s0 + s3, 23) + s0
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl_rows(s3, 45)
    state[:, 0], state[:, 1], state[:, 2], state[:, 3] = s0, s1, s2, s3
    return result


def _rotl_rows(x: np.ndarray, k: int) -> np.ndarray:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


def uniforms(state: np.ndarray) -> FloatArray:
    """One uniform in [0, 1) per row of state (n, 4), 53 random bits each."""
    return (_next_uint64_rows(state) >> np.uint64(11)).astype(np.float64) * INV_2_53


def normal_pairs(state: np.ndarray) -> FloatArray:
    """``normal_pair`` for every row of state (n, 4): standard normals (n, 2). Rows whose point
    falls outside the disc draw again, alone, as ``normal_pair`` does."""
    pairs = np.empty((state.shape[0], 2))
    pending = np.arange(state.shape[0])
    while pending.size:
        streams = state[pending]
        u = 2.0 * uniforms(streams) - 1.0
        v = 2.0 * uniforms(streams) - 1.0
        state[pending] = streams
        s = u * u + v * v
        inside = (s > 0.0) & (s < 1.0)
        factor = np.sqrt(-2.0 * np.log(s[inside]) / s[inside])
        pairs[pending[inside]] = np.column_stack([u[inside] * factor, v[inside] * factor])
        pending = pending[~inside]
    return pairs
