"""The task, written once: pitch command, measurements, reward, episode end and observation.

Each function is plain arithmetic on floats or on numpy arrays (one entry per env), so the numpy
step (``core.LauncherCore.step_reference``) calls it on a whole batch and the compiled step
(``kernel.py``) inlines it per env. The one branch, ``select``, is ``np.where`` here and an
if-else in compiled code (``kernel.py`` overloads it). No gymnasium, no numba.

Changing the task means changing this file: both backends follow, and the compiled step's
cache fingerprint covers its source (``kernel.baked_constants``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

STEP_CLOCK_SLACK_S = 1e-12  # the step clock is k * dt: an onset at t = k dt must not miss it


def select(condition: Any, if_true: Any, if_false: Any) -> Any:
    """``if_true`` where ``condition`` holds, else ``if_false`` (np.where, a scalar for scalar
    arguments; compiled, a branch for a scalar bool condition, the only kind the kernel passes)."""
    return np.where(condition, if_true, if_false)[()]


def step_command_rad(time_s: Any, onset_s: Any, amplitude_rad: Any) -> Any:
    """A step of ``amplitude_rad`` from ``onset_s`` on, zero before."""
    return select(time_s >= onset_s - STEP_CLOCK_SLACK_S, amplitude_rad, 0.0)


def scheduled_command_rad(time_s: Any, schedule: Any) -> Any:
    """A piecewise-constant command: ``schedule`` flat (t_0, theta_0, t_1, theta_1, ...) in s
    and rad with increasing times; zero before t_0."""
    command = 0.0 * time_s
    for i in range(0, schedule.shape[0], 2):
        command = select(time_s >= schedule[i], schedule[i + 1], command)
    return command


def random_step(amplitude_draw: Any, onset_draw: Any, max_deg: float, onset_max_s: float) -> tuple[Any, Any]:
    """(amplitude rad, onset s) of a random step from two uniform draws in [0, 1): amplitude
    uniform in +/- ``max_deg``, onset uniform in [0, ``onset_max_s``)."""
    amplitude_deg = max_deg * (2.0 * amplitude_draw - 1.0)
    return amplitude_deg * (np.pi / 180.0), onset_max_s * onset_draw


def next_random_level(draw: Any, level_rad: Any, max_deg: float) -> Any:
    """The next level of a random staircase (``random_step_every_s`` > 0) from a uniform draw in
    [0, 1): uniform over the levels within ``max_deg`` of both zero and the current level, so
    every level lies in the single step's range and no change is larger than its largest step."""
    max_rad = max_deg * (np.pi / 180.0)
    low = np.maximum(-max_rad, level_rad - max_rad)
    high = np.minimum(max_rad, level_rad + max_rad)
    return low + (high - low) * draw


def measured(exact: Any, bias: Any, noise: Any, draw: Any) -> Any:
    """A sensor reading: the exact output plus its ``bias`` and ``noise`` times a standard normal
    ``draw``, channel by channel (the angle: ``sensor_angle_bias_rad``, ``sensor_angle_noise_rad``;
    the rate: ``sensor_rate_bias_rad_s``, ``sensor_rate_noise_rad_s``; each its own draw)."""
    return exact + (bias + noise * draw)


def step_cost(error_rad: Any, action: Any, previous_action: Any, load_fraction: Any, engine_moment_n_m: Any, weights: Any) -> Any:
    """The dimensionless cost c of ``config.RewardWeights``; ``weights`` is its ``cost_weights``
    (a tuple, or the packed block in compiled code):
    (w_track, w_effort, w_rate, w_load, w_actuator, e_ref rad, f_ref, M_ref N m)."""
    w_tracking, w_effort, w_rate, w_load, w_actuator, error_reference, load_reference, moment_reference = weights
    return (
        w_tracking * (error_rad / error_reference) ** 2
        + w_effort * action**2
        + w_rate * (action - previous_action) ** 2
        + w_load * (load_fraction / load_reference) ** 2
        + w_actuator * (engine_moment_n_m / moment_reference) ** 2
    )


def reward(cost: Any, terminated: Any, termination_penalty: float) -> Any:
    """exp(-c), minus the penalty on termination; a non-finite value (a diverged state) is the
    penalty alone."""
    value = np.exp(-cost) - select(terminated, termination_penalty, 0.0)
    return select(np.isfinite(value), value, -termination_penalty)


def episode_end(
    states_finite: Any, error_rad: Any, divergence_rad: float, load_fraction: Any, step_count: Any, max_steps: float
) -> tuple[Any, Any, Any]:
    """(terminated, truncated, broke_up): divergence (|error| beyond the bound, or a state not
    finite) or break-up (bending moment beyond the yield moment anywhere) terminates; the
    episode length truncates an episode that did not terminate."""
    diverged = np.logical_or(np.logical_not(states_finite), np.abs(error_rad) > divergence_rad)
    broke_up = np.logical_and(states_finite, load_fraction > 1.0)
    terminated = np.logical_or(diverged, broke_up)
    truncated = np.logical_and(np.logical_not(terminated), step_count >= max_steps)
    return terminated, truncated, broke_up


def sensed_observation(command_rad: Any, theta_meas_rad: Any, q_meas_rad_s: Any, previous_action: Any) -> tuple[Any, ...]:
    """The ``observation="sensed"`` entries: pitch error as sensed, sensed rate, command, action."""
    return command_rad - theta_meas_rad, q_meas_rad_s, command_rad, previous_action
