"""Per-env random streams for turbulence and sensor noise (no gymnasium).

Each env owns a xoshiro256++ generator (Blackman & Vigna, "Scrambled linear pseudorandom
number generators", ACM TOMS 2021): 256 bits of state, seeded at every seeded reset from the
env's seed. Standard normals come in pairs from the Box-Muller transform
(Box & Muller 1958). The compiled step draws from the streams in place, in parallel and
without Python calls; ``normal_pairs`` is the same generator in numpy, for the numpy step.
Both give identical uniforms, and normals equal to libm round-off.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from flexlaunch_env.beam import FloatArray

STATE_WORDS = 4
_TWO_PI = 2.0 * math.pi
_INV_2_53 = 2.0**-53


def seed_state(rng: np.random.Generator) -> np.ndarray:
    """A fresh 256-bit state (4,) uint64 drawn from ``rng`` (all-zero, the one bad state, is redrawn)."""
    while True:
        state = rng.integers(0, 2**64, size=STATE_WORDS, dtype=np.uint64)
        if state.any():
            return state


@numba.njit(cache=True, inline="always")
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@numba.njit(cache=True, inline="always")
def next_uint64(state: np.ndarray, row: int) -> np.uint64:
    """xoshiro256++: the next 64-bit output of env ``row``'s stream, advancing it in place."""
    s0, s1, s2, s3 = state[row, 0], state[row, 1], state[row, 2], state[row, 3]
    result = _rotl(s0 + s3, 23) + s0
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[row, 0], state[row, 1], state[row, 2], state[row, 3] = s0, s1, s2, s3
    return result


@numba.njit(cache=True, inline="always")
def uniform(state: np.ndarray, row: int) -> float:
    """A uniform in [0, 1) (53 random bits) from env ``row``'s stream."""
    return float(next_uint64(state, row) >> np.uint64(11)) * _INV_2_53


@numba.njit(cache=True, inline="always")
def normal_pair(state: np.ndarray, row: int) -> tuple[float, float]:
    """Two independent standard normals (Box-Muller) from two draws of env ``row``'s stream."""
    u1 = (float(next_uint64(state, row) >> np.uint64(11)) + 1.0) * _INV_2_53  # (0, 1]: log is finite
    u2 = float(next_uint64(state, row) >> np.uint64(11)) * _INV_2_53
    radius = math.sqrt(-2.0 * math.log(u1))
    angle = _TWO_PI * u2
    return radius * math.cos(angle), radius * math.sin(angle)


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
    return (_next_uint64_rows(state) >> np.uint64(11)).astype(np.float64) * _INV_2_53


def normal_pairs(state: np.ndarray) -> FloatArray:
    """``normal_pair`` for every row of state (n, 4): standard normals (n, 2)."""
    u1 = ((_next_uint64_rows(state) >> np.uint64(11)).astype(np.float64) + 1.0) * _INV_2_53
    u2 = (_next_uint64_rows(state) >> np.uint64(11)).astype(np.float64) * _INV_2_53
    radius = np.sqrt(-2.0 * np.log(u1))
    angle = _TWO_PI * u2
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
