"""The task written once (task.py): each function on numpy batches and, inlined, in compiled code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlaunch_env.sim import kernel, task
from flexlaunch_env.sim.config import RewardWeights

WEIGHTS = RewardWeights().cost_weights
PENALTY = RewardWeights().termination_penalty


def test_reward_is_exp_minus_cost_with_the_penalty_on_termination():
    """r = exp(-c) (RewardWeights) minus 100 on termination; non-finite (a diverged state) is -100."""
    error, action = np.radians([0.0, 1.0, 2.0, 1.0]), np.array([0.0, 0.5, -1.0, np.nan])
    cost = task.step_cost(error, action, np.zeros(4), np.zeros(4), np.zeros(4), WEIGHTS)
    np.testing.assert_allclose(cost[:3], [0.0, 1.0 + 0.01 * 0.25 + 0.1 * 0.25, 4.0 + 0.01 + 0.1], rtol=1e-12)
    terminated = np.array([False, False, True, False])
    reward = task.reward(cost, terminated, PENALTY)
    np.testing.assert_allclose(reward, [1.0, math.exp(-cost[1]), math.exp(-cost[2]) - PENALTY, -PENALTY], rtol=1e-12)
    for index in range(4):  # the compiled twins, on scalars (task.select as a branch)
        compiled_cost = kernel._step_cost(error[index], action[index], 0.0, 0.0, 0.0, WEIGHTS)
        assert np.array_equal(compiled_cost, cost[index], equal_nan=True)
        assert kernel._reward(compiled_cost, bool(terminated[index]), PENALTY) == reward[index]


@pytest.mark.parametrize(
    ("finite", "error_deg", "load", "step", "expected"),
    [
        (True, 1.0, 0.5, 10, (False, False, False)),
        (True, 31.0, 0.5, 10, (True, False, False)),  # diverged
        (False, 1.0, 0.5, 10, (True, False, False)),  # non-finite state: divergence, not break-up
        (True, 1.0, 1.2, 10, (True, False, True)),  # bending moment over the yield moment
        (True, 1.0, 0.5, 1000, (False, True, False)),  # truncated at the episode length
        (True, 40.0, 0.5, 1000, (True, False, False)),  # a termination is not also a truncation
    ],
)
def test_episode_end(finite, error_deg, load, step, expected):
    arguments = (finite, math.radians(error_deg), math.radians(30.0), load, step, 1000)
    assert tuple(bool(flag) for flag in task.episode_end(*arguments)) == expected
    assert tuple(kernel._episode_end(*arguments)) == expected
    batched = task.episode_end(
        np.array([finite]), np.array([math.radians(error_deg)]), math.radians(30.0), np.array([load]), np.array([step]), 1000
    )
    assert tuple(bool(flag[0]) for flag in batched) == expected


def test_commands():
    """Step from its onset (a step clock at the onset counts), schedule piecewise constant, zero before."""
    times = np.array([0.0, 0.49, 0.5, 2.0])
    np.testing.assert_array_equal(task.step_command_rad(times, 0.5, 0.03), [0.0, 0.0, 0.03, 0.03])
    schedule = np.array([0.5, 0.01, 1.0, -0.02])
    np.testing.assert_array_equal(task.scheduled_command_rad(times, schedule), [0.0, 0.0, 0.01, -0.02])
    for time_s, expected in zip(times, [0.0, 0.0, 0.01, -0.02], strict=True):
        assert kernel._scheduled_command(time_s, schedule) == expected
        assert kernel._step_command(time_s, 0.5, 0.03) == (0.03 if time_s >= 0.5 else 0.0)
    amplitude, onset = task.random_step(np.array([0.0, 0.5, 1.0]), np.array([0.0, 0.5, 1.0]), 4.0, 2.0)
    np.testing.assert_allclose(np.degrees(amplitude), [-4.0, 0.0, 4.0])
    np.testing.assert_allclose(onset, [0.0, 1.0, 2.0])


def test_a_random_staircase_level_stays_within_the_step_range_and_the_largest_step():
    """The next level is uniform over [max(-M, level - M), min(M, level + M)]: every level a
    single random step could have drawn, no change beyond M (M = 6 deg here)."""
    levels = np.radians([0.0, 5.0, -6.0, 2.0])
    low = task.next_random_level(np.zeros(4), levels, 6.0)
    high = task.next_random_level(np.ones(4), levels, 6.0)
    np.testing.assert_allclose(np.degrees(low), [-6.0, -1.0, -6.0, -4.0], atol=1e-12)
    np.testing.assert_allclose(np.degrees(high), [6.0, 6.0, 0.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(np.degrees(task.next_random_level(np.full(4, 0.5), levels, 6.0)), [0.0, 2.5, -3.0, 1.0])


def test_measurement_and_observation():
    exact = np.array([[0.01, 0.02]])
    measured = task.measured(exact, 0.001, 0.002, np.array([[1.5]]))
    np.testing.assert_allclose(measured, [[0.014, 0.024]])
    assert task.sensed_observation(0.03, 0.014, 0.024, 0.5) == pytest.approx((0.016, 0.024, 0.03, 0.5))
    assert kernel._sensed_observation(0.03, 0.014, 0.024, 0.5) == pytest.approx((0.016, 0.024, 0.03, 0.5))
