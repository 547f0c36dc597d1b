"""The env's options in their parts (config.py): each option in one part with one default, the
flat options round-trip, bad values name themselves, and every reward weight reaches both backends."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexlaunch_env.sim.config import (
    OPTIONS,
    PLANT_OPTIONS,
    RUN_OPTIONS,
    TASK_OPTIONS,
    EnvConfig,
    PlantConfig,
    RewardWeights,
    TaskConfig,
    make_config,
)
from flexlaunch_env.sim.core import LauncherCore


def test_every_option_lives_in_exactly_one_part():
    """A flat option sorts into the plant, the task or the run settings, never two of them, and
    those are all the fields there are (one default per option)."""
    assert len(OPTIONS) == len(set(OPTIONS))
    assert set(PLANT_OPTIONS) == {item.name for item in dataclasses.fields(PlantConfig)}
    assert set(TASK_OPTIONS) == {item.name for item in dataclasses.fields(TaskConfig)}
    assert set(RUN_OPTIONS) == {item.name for item in dataclasses.fields(EnvConfig)} - {"plant", "task"}


@pytest.mark.parametrize("preset", [None, "fig13", "fig15_paper_sloshing"])
def test_flat_options_round_trip(preset):
    """``make_config(**config.options())`` rebuilds the same config, preset included; an option
    given beside a preset overrides the preset's value in its part."""
    config = make_config(preset, episode_length_s=60.0, max_rate_deg_s=30.0)
    assert make_config(**config.options()) == config
    assert config.task.episode_length_s == 60.0 and config.plant.max_rate_deg_s == 30.0
    assert config.max_steps == 6000


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"max_deflection_deg": -3.0}, r"max_deflection_deg must be a positive number"),
        ({"max_rate_deg_s": 0.0}, r"max_rate_deg_s must be a positive number"),
        ({"episode_length_s": 0.001}, r"shorter than one control step"),
        ({"dispersion_seed": True}, r"dispersion_seed must be an integer"),
        ({"x_gyro_m": float("nan")}, r"x_gyro_m must be a finite number"),
        ({"sensors": "gyro"}, r"unknown option\(s\) \['sensors'\]"),
    ],
)
def test_bad_options_raise_naming_the_option(options, message):
    with pytest.raises(ValueError, match=message):
        make_config(**options)


def test_bad_reward_weights_raise_naming_the_weight():
    with pytest.raises(ValueError, match=r"reward.tracking must be a finite non-negative number"):
        RewardWeights(tracking=-1.0)
    with pytest.raises(ValueError, match=r"reward.error_reference_rad must be positive"):
        RewardWeights(error_reference_rad=0.0)


def _first_rewards(backend: str, weights: RewardWeights) -> np.ndarray:
    core = LauncherCore(make_config(backend=backend, reward=weights, turbulence="severe"), 3)
    core.reset_rows(np.arange(3), [1, 2, 3])
    rewards = [core.step(np.array([0.9, -0.4, 0.2])).reward for _ in range(40)]
    return np.array(rewards)


@pytest.mark.parametrize("name", RewardWeights.cost_fields())
def test_every_cost_weight_reaches_both_backends(name):
    """Changing any one cost weight or reference changes the reward, by the same amount in the
    compiled step as in the numpy reference: the packed block is read in ``cost_fields`` order."""
    nominal = RewardWeights()
    changed = dataclasses.replace(nominal, **{name: 1.7 * getattr(nominal, name)})
    compiled = _first_rewards("compiled", changed) - _first_rewards("compiled", nominal)
    reference = _first_rewards("numpy", changed) - _first_rewards("numpy", nominal)
    assert np.abs(compiled).max() > 1e-6, f"{name} does not change the reward"
    np.testing.assert_allclose(compiled, reference, rtol=1e-9, atol=1e-12)


def test_the_cost_weights_are_in_step_costs_order():
    """task.step_cost unpacks the weights by position: RewardWeights' field order is part of the
    contract (a reorder would swap weights in both backends alike, unseen by their comparison)."""
    import inspect

    from flexlaunch_env.sim import task

    assert RewardWeights.cost_fields() == (
        "tracking", "effort", "rate", "load", "actuator",
        "error_reference_rad", "load_fraction_reference", "actuator_moment_reference_n_m",
    )  # fmt: skip
    unpacked = "w_tracking, w_effort, w_rate, w_load, w_actuator, error_reference, load_reference, moment_reference = weights"
    assert unpacked in inspect.getsource(task.step_cost)


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_the_angle_and_the_rate_channel_have_their_own_errors(backend):
    """Ideal sensors: an angle bias and angle noise leave the rate reading exact, a rate bias
    and rate noise leave the angle exact; the two noises are independent draws."""
    import gymnasium as gym

    import flexlaunch_env  # noqa: F401 - registers the env

    angle = gym.make("FlexLaunch-v2", backend=backend, sensor="ideal", sensor_angle_noise_rad=1e-3, sensor_angle_bias_rad=2e-3)
    rate = gym.make("FlexLaunch-v2", backend=backend, sensor="ideal", sensor_rate_noise_rad_s=1e-3, sensor_rate_bias_rad_s=2e-3)
    both = gym.make("FlexLaunch-v2", backend=backend, sensor="ideal", sensor_angle_noise_rad=1e-3, sensor_rate_noise_rad_s=1e-3)
    errors = {}
    for name, env in (("angle", angle), ("rate", rate), ("both", both)):
        env.reset(seed=4)
        rows = []
        for _ in range(200):
            _, _, _, _, info = env.step(np.array([0.1], dtype=np.float32))
            rows.append((info["theta_meas_rad"] - info["theta_rad"], info["q_meas_rad_s"] - info["q_rad_s"]))
        errors[name] = np.array(rows)
    assert np.all(errors["angle"][:, 1] == 0.0) and errors["angle"][:, 0].mean() == pytest.approx(2e-3, abs=3e-4)
    assert np.all(errors["rate"][:, 0] == 0.0) and errors["rate"][:, 1].mean() == pytest.approx(2e-3, abs=3e-4)
    assert abs(np.corrcoef(errors["both"].T)[0, 1]) < 0.3  # independent draws, not one shared


@pytest.mark.parametrize("retired", ["sensor_noise_rad", "sensor_bias_rad"])
def test_the_shared_sensor_options_are_retired_with_their_replacements(retired):
    with pytest.raises(ValueError, match=rf"option '{retired}' is retired; use sensor_angle_.* and sensor_rate_.*FlexLaunch-v2"):
        make_config(**{retired: 1e-3})


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"pitch_command_deg": 200.0}, r"pitch_command_deg = 200 deg lies at or beyond divergence_deg = 30 deg"),
        ({"pitch_command_deg": 40.0}, r"keep commands in \(-30, 30\) deg"),
        ({"pitch_command_deg": -30.0}, "pitch_command_deg = -30 deg"),
        ({"command": "random_step", "random_step_max_deg": 35.0}, "random_step_max_deg = 35 deg"),
        ({"command": "schedule", "command_schedule": ((0.0, 2.0), (1.0, 31.0))}, "command_schedule = 31 deg"),
        ({"command": "step", "command_schedule": ((0.0, 2.0),)}, "command_schedule is read only with command = 'schedule'"),
        ({"random_step_every_s": 10.0}, "random_step_every_s = 10 s is read only with command = 'random_step'"),
        ({"command": "random_step", "random_step_every_s": -1.0}, "random_step_every_s must be a non-negative"),
        ({"command": "random_step", "random_step_every_s": 0.001}, r"must be 0 \(one step\) or at least one control step"),
        ({"divergence_deg": 120.0}, r"divergence_deg = 120 must lie in \(0, 90\]"),
        ({"turbulence": 1e6}, r"sigma_w in \[0, 30\] m/s"),
    ],
)
def test_option_values_outside_their_range_are_refused(options, message):
    """Protects against options the env used to accept silently (issue #16): a command beyond
    the divergence bound ends every episode at its first step; a schedule with command='step'
    was ignored; sigma_w = 1e6 m/s is no turbulence the linear model can mean."""
    with pytest.raises(ValueError, match=message):
        make_config(**options)


def test_a_command_within_a_wider_divergence_bound_is_accepted():
    assert make_config(pitch_command_deg=40.0, divergence_deg=60.0).task.pitch_command_deg == 40.0


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (None, "action is None"),
        (np.array([0.1 + 0.2j]), "action of dtype complex128"),
        ("0.5", "action of dtype <U3"),
        (np.array([object()]), "action of dtype object"),
    ],
)
def test_actions_that_are_not_real_numbers_are_refused(action, message):
    """Protects step's input check: None, complex, string and object actions name the problem
    instead of failing as 'NaN or inf' or being cast silently."""
    import gymnasium as gym

    env = gym.make("FlexLaunch-v2")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.unwrapped.step(action)


def test_every_draw_at_the_largest_dispersion_builds_a_model(vehicle):
    """Protects the dispersion option's range (issue #16: dispersion=2 raised from the aerodynamic
    fit): each factor enters monotonically, so the extreme draws are the corners of the ranges;
    all 2^7 corners at MAX_DISPERSION build, and the option refuses more."""
    import itertools

    from flexlaunch_env.sim.config import MAX_DISPERSION
    from flexlaunch_env.sim.plant import DISPERSION_RANGES, actuator_limits, build_member, dispersed_vehicle

    class Corner:
        """An rng whose uniform draws are the given ends of their ranges."""

        def __init__(self, ends):
            self.ends = list(ends)

        def uniform(self, low, high):
            return high if self.ends.pop(0) > 0 else low

    config = make_config(dispersion=MAX_DISPERSION)
    limits = actuator_limits(vehicle, config.plant)
    model_config = config.plant.model_config(vehicle.gyro_x_m)
    from flexlaunch_env.sim.threads import one_blas_thread

    with one_blas_thread():
        for ends in itertools.product((-1, 1), repeat=len(DISPERSION_RANGES)):
            draw = dispersed_vehicle(vehicle, MAX_DISPERSION, Corner(ends))
            build_member(draw, model_config, config.plant.dt_s, limits, config.plant.substeps)
    with pytest.raises(ValueError, match=r"dispersion = 2 must lie in \[0, 1.5\]"):
        make_config(dispersion=2.0)
