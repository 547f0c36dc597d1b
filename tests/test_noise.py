"""Per-env random streams (noise.py, and their compiled twins in kernel.py): the published
generator, compiled = numpy, normal draws."""

from __future__ import annotations

import numba
import numpy as np
import pytest
import scipy.stats

from flexlaunch_env import kernel, noise


@numba.njit
def _compiled_words(state: np.ndarray, n: int) -> np.ndarray:
    words = np.empty(n, dtype=np.uint64)
    for k in range(n):
        words[k] = kernel.next_uint64(state, 0)
    return words


@numba.njit
def _compiled_pairs(state: np.ndarray, n: int) -> np.ndarray:
    pairs = np.empty((n, state.shape[0], 2))
    for k in range(n):
        for row in range(state.shape[0]):
            pairs[k, row, 0], pairs[k, row, 1] = kernel.normal_pair(state, row)
    return pairs


def test_xoshiro256plusplus_known_answers():
    """Seeded (1, 2, 3, 4), xoshiro256++ gives 41943041, 58720359, 3588806011781223 (the
    reference C code; the later words depend on the state update), and the numpy version the
    same words."""
    compiled_state = np.array([[1, 2, 3, 4]], dtype=np.uint64)
    words = _compiled_words(compiled_state, 3)
    assert [int(w) for w in words] == [41943041, 58720359, 3588806011781223]
    numpy_state = np.array([[1, 2, 3, 4]], dtype=np.uint64)
    numpy_words = [int(noise._next_uint64_rows(numpy_state)[0]) for _ in range(3)]
    assert numpy_words == [int(w) for w in words]


def test_compiled_and_numpy_streams_agree():
    """The same seeds give the same normals (to libm round-off) and leave the same states."""
    rng = np.random.default_rng(0)
    state = np.stack([noise.seed_state(rng) for _ in range(6)])
    numpy_state = state.copy()
    pairs = _compiled_pairs(state, 500)
    numpy_pairs = np.stack([noise.normal_pairs(numpy_state) for _ in range(500)])
    np.testing.assert_allclose(pairs, numpy_pairs, rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(state, numpy_state)


def test_normals_are_standard():
    """819,200 draws: mean 0, variance 1, no skew or excess kurtosis (5-sigma bands), and a
    Kolmogorov-Smirnov test against N(0, 1) does not reject at 1e-3."""
    rng = np.random.default_rng(1)
    state = np.stack([noise.seed_state(rng) for _ in range(4096)])
    pairs = _compiled_pairs(state, 100)
    z = pairs.ravel()
    n = z.size
    assert abs(z.mean()) < 5 / np.sqrt(n)
    assert z.var() == pytest.approx(1.0, abs=5 * np.sqrt(2 / n))
    assert abs(scipy.stats.skew(z)) < 5 * np.sqrt(6 / n)
    assert abs(scipy.stats.kurtosis(z)) < 5 * np.sqrt(24 / n)
    assert scipy.stats.kstest(z, "norm").pvalue > 1e-3
    assert abs(np.corrcoef(pairs[:, :, 0].ravel(), pairs[:, :, 1].ravel())[0, 1]) < 5 / np.sqrt(n / 2)


def test_seed_state_is_never_zero():
    state = noise.seed_state(np.random.default_rng(2))
    assert state.dtype == np.uint64 and state.shape == (noise.STATE_WORDS,) and state.any()
