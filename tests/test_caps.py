"""CAPS smoothness for PPO (training/caps.py): the pairs it compares, that its phase smooths the
policy, and the config's checks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.env_util import make_vec_env

from training.caps import SmoothPPO, mean_action, next_step_rows
from training.train import load_config, shipped_config


def test_temporal_pairs_stay_inside_one_env_and_one_episode():
    """Protects the temporal term from comparing two envs, or the last step of an episode with
    the first of the next, on SB3's own buffer: after ``get`` its observations are env-major
    (row = env * n_steps + t) while ``episode_starts`` keeps its (n_steps, n_envs) layout."""
    n_steps, n_envs = 4, 2
    space = gym.spaces.Box(-1.0, 1.0, (2,))
    buffer = RolloutBuffer(n_steps, space, space, device="cpu", n_envs=n_envs)
    for t in range(n_steps):
        observation = np.array([[t, 0.0], [t, 1.0]], dtype=np.float32)  # (time, env) in each row
        starts = np.array([t == 2, False], dtype=np.float32)  # env 0's episode restarts at t = 2
        buffer.add(observation, np.zeros((n_envs, 2)), np.zeros(n_envs), starts, torch.zeros(n_envs), torch.zeros(n_envs))
    buffer.compute_returns_and_advantage(torch.zeros(n_envs), np.zeros(n_envs))
    next(buffer.get(batch_size=None))  # flattens the observations as PPO's update does
    rows = next_step_rows(buffer.episode_starts, n_steps)
    pairs = [tuple(buffer.observations[row].tolist()) + tuple(buffer.observations[row + 1].tolist()) for row in rows]
    # (t, env, t + 1, env): env 0 from t = 0 to 1 and 2 to 3 (not 1 to 2, across its reset), env 1 throughout
    assert pairs == [(0, 0, 1, 0), (2, 0, 3, 0), (0, 1, 1, 1), (1, 1, 2, 1), (2, 1, 3, 1)]
    with pytest.raises(ValueError, match=r"episode_starts must have shape \(n_steps=4, n_envs\)"):
        next_step_rows(buffer.episode_starts.reshape(-1), n_steps)


def _mean_jump(model: PPO) -> float:
    buffer = model.rollout_buffer
    rows = next_step_rows(buffer.episode_starts, buffer.buffer_size)
    with torch.no_grad():
        mean = mean_action(model.policy, torch.as_tensor(buffer.observations))
    return float((mean[rows + 1] - mean[rows]).abs().mean())


def _after_one_update(smoothness: dict[str, float] | None) -> PPO:
    env = make_vec_env("Pendulum-v1", n_envs=3, seed=0)
    settings: dict[str, Any] = {"n_steps": 128, "batch_size": 64, "n_epochs": 2, "seed": 0, "device": "cpu"}
    model = (
        PPO("MlpPolicy", env, **settings)
        if smoothness is None
        else SmoothPPO("MlpPolicy", env, smoothness=smoothness, **settings)
    )
    model.learn(3 * 128)
    return model


def test_zero_weights_are_plain_ppo():
    """Protects the weights' meaning: at zero, the phase leaves PPO's update as it is."""
    plain = _after_one_update(None)
    zero = _after_one_update({"temporal": 0.0, "spatial": 0.0, "sigma": 0.05})
    for a, b in zip(plain.policy.parameters(), zero.policy.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize("term", ["temporal", "spatial"])
def test_the_smoothness_phase_smooths_the_policy(term):
    """Protects each term from doing nothing: from the same seed and rollout (3 envs, so the
    buffer's layout matters), PPO with the term ends its update with a mean action that jumps
    less between steps than PPO's with zero weights."""
    weights = {"temporal": 0.0, "spatial": 0.0, "sigma": 0.3}
    baseline = _mean_jump(_after_one_update(weights))
    smooth = _mean_jump(_after_one_update({**weights, term: 10.0}))
    assert smooth < 0.7 * baseline, (baseline, smooth)


def _config_with(tmp_path: Path, algo: str, smoothness: object) -> Path:
    document = yaml.safe_load(shipped_config(algo).read_text())
    document["FlexLaunch-v2"]["smoothness"] = smoothness
    path = tmp_path / f"{algo}.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize(
    "smoothness, message",
    [
        ({"temporal": 1.0, "spatial": 0.5}, "exactly the keys"),
        ({"temporal": -1.0, "spatial": 0.5, "sigma": 0.05}, "smoothness.temporal must be a finite number >= 0"),
        ({"temporal": 1.0, "spatial": True, "sigma": 0.05}, "smoothness.spatial"),
        ({"temporal": 1.0, "spatial": 0.5, "sigma": float("nan")}, "smoothness.sigma"),
        ("strong", "must be null or a mapping"),
    ],
)
def test_bad_smoothness_is_refused_by_name(tmp_path, smoothness, message):
    with pytest.raises(ValueError, match=message):
        load_config(_config_with(tmp_path, "ppo", smoothness), "ppo")


def test_smoothness_is_refused_for_sac(tmp_path):
    """SAC has no smoothness phase here: a config asking for one must not train without it."""
    with pytest.raises(ValueError, match="ppo only"):
        load_config(_config_with(tmp_path, "sac", {"temporal": 1.0, "spatial": 0.5, "sigma": 0.05}), "sac")
    assert load_config(_config_with(tmp_path, "ppo", {"temporal": 1, "spatial": 0, "sigma": 0.05}), "ppo")["smoothness"] == {
        "temporal": 1.0,
        "spatial": 0.0,
        "sigma": 0.05,
    }
