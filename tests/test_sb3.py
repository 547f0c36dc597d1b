"""Stable-Baselines3: check_env on every preset, and the batched VecEnv adapter."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from flexlaunch_env.sim.scenarios import presets

sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")


@pytest.mark.parametrize("preset", [None, *sorted(presets())])
def test_sb3_check_env_every_preset(preset):
    env = gym.make("FlexLaunch-v2", preset=preset).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_env_checker.check_env(env, warn=True)


def test_sb3_adapter_matches_single_envs_and_autoresets_in_step():
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    n, seed = 3, 11
    options = {"episode_length_s": 0.5}
    vec = FlexLaunchSB3VecEnv(n, seed=seed, **options)
    vec.seed(seed)
    observation = vec.reset()
    singles = [gym.make("FlexLaunch-v2", **options) for _ in range(n)]
    expected = np.array([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(observation, expected)
    actions = np.full((n, 1), 0.1, dtype=np.float32)
    for step in range(60):
        observation, reward, done, infos = vec.step(actions)
        for i, env in enumerate(singles):
            single_obs, single_reward, terminated, truncated, _ = env.step(actions[i])
            if terminated or truncated:
                np.testing.assert_allclose(infos[i]["terminal_observation"], single_obs, rtol=1e-6, atol=1e-9)
                assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
                single_obs, _ = env.reset()
            assert done[i] == (terminated or truncated)
            np.testing.assert_allclose(observation[i], single_obs, rtol=1e-6, atol=1e-9)
            assert reward[i] == pytest.approx(single_reward, rel=1e-5)
        if step == 49:
            assert done.all()  # 0.5 s at 100 Hz


def test_sb3_adapter_second_reset_continues_the_streams():
    """A second, unseeded reset continues each env's stream, as a single env's reset() does."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    n, seed = 2, 5
    vec = FlexLaunchSB3VecEnv(n, seed=seed)
    vec.seed(seed)
    vec.reset()
    singles = [gym.make("FlexLaunch-v2") for _ in range(n)]
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    actions = np.full((n, 1), -0.2, dtype=np.float32)
    for _ in range(5):
        vec.step(actions)
        for i, env in enumerate(singles):
            env.step(actions[i])
    observation = vec.reset()
    np.testing.assert_array_equal(observation, np.array([env.reset()[0] for env in singles]))


def test_ppo_learns_on_the_adapter_smoke():
    """Two PPO updates on the batched adapter run end to end (training machinery, not quality)."""
    from stable_baselines3 import PPO

    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    vec = FlexLaunchSB3VecEnv(4, seed=0, episode_length_s=1.0)
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=512)
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (4, 1)


def test_pd_binds_to_the_sb3_adapter_and_its_mixture():
    """bind_controller works on the SB3 adapter: a mixture shares the action scale and dt (the
    gyro station, which its scenarios differ in, is then None); differing limits raise."""
    from baselines.pd import PDController
    from flexlaunch_env.env import bind_controller
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    mixture = FlexLaunchSB3VecEnv.mixture([{"sensor": "ideal"}, {"sensor": "gyro"}], 1)
    bound = bind_controller(PDController(), mixture)
    assert bound.max_deflection_rad == pytest.approx(np.radians(6.0))
    assert mixture.control_settings.x_gyro_m is None
    mixed = FlexLaunchSB3VecEnv.mixture([{}, {"max_deflection_deg": 3.0}], 1)
    with pytest.raises(ValueError, match="differ in action scale, rate limit or dt"):
        bind_controller(PDController(), mixed)


def test_mixture_step_costs_are_each_cores_own_cost():
    """Protects the adapter's one cost evaluation over a mixture (``step_costs``, which the
    training rewards and the validation score read): each env's cost is its own core's c, with
    its own weights, the one whose exp(-c) the compiled step paid as the reward, capped at its
    own case's divergence-bound cost, at which a terminated step counts."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv
    from flexlaunch_env.sim.config import RewardWeights

    cases = [
        {"episode_length_s": 2.0},
        {"episode_length_s": 2.0, "reward": RewardWeights(tracking=2.0, rate=5.0, actuator=1.0), "sensor": "ideal"},
        {"episode_length_s": 2.0, "n_bending_modes": 0, "divergence_deg": 3.0},
    ]
    env = FlexLaunchSB3VecEnv.mixture(cases, 4, seed=3)
    env.reset()
    failure = env.failure_costs
    assert len(set(failure)) == 3  # the cases' bounds differ, so a mix-up of rows would show
    rng = np.random.default_rng(0)
    terminated_seen = 0
    for _ in range(300):
        _, reward, _, _ = env.step(rng.uniform(-1.0, 1.0, (env.num_envs, 1)))
        costs, ended = env.step_costs, env.step_terminated
        np.testing.assert_array_equal(costs[ended], failure[ended])
        flying = ~ended & (reward > 1e-30)
        paid = np.maximum(reward[flying], np.exp(-failure[flying]))  # c is capped at the bound's cost
        np.testing.assert_allclose(np.exp(-costs[flying]), paid, rtol=1e-6)  # the reward is float32
        terminated_seen += int(ended.sum())
    assert terminated_seen > 0
