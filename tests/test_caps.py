"""CAPS smoothness for PPO (training/caps.py): the pairs it compares, that its phase smooths the
policy, and the config's checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import gymnasium as gym
import torch
from stable_baselines3 import PPO

from training.caps import SmoothPPO, mean_action, next_step_rows
from training.train import load_config, shipped_config


def test_temporal_pairs_stay_inside_one_env_and_one_episode():
    """Protects the temporal term from comparing two envs, or the last step of an episode with
    the first of the next: rows are env-major (row = env * n_steps + t)."""
    n_steps = 4
    starts = np.zeros((n_steps, 2))  # SB3's (n_steps, n_envs) layout before flattening
    starts[2, 0] = 1.0  # env 0's episode restarts at t = 2
    flat = starts.swapaxes(0, 1).reshape(-1)  # SB3's swap_and_flatten
    assert next_step_rows(flat, n_steps).tolist() == [0, 2, 4, 5, 6]


def _mean_jump(model: PPO) -> float:
    buffer = model.rollout_buffer
    rows = next_step_rows(buffer.episode_starts, buffer.buffer_size)
    with torch.no_grad():
        mean = mean_action(model.policy, torch.as_tensor(buffer.observations))
    return float((mean[rows + 1] - mean[rows]).abs().mean())


def test_the_smoothness_phase_smooths_the_policy():
    """Protects the phase from doing nothing: from the same seed and rollout, PPO with the temporal
    term ends its update with a mean action that jumps less between steps than plain PPO's."""
    jumps = []
    for model_class, extra in ((PPO, {}), (SmoothPPO, {"smoothness": {"temporal": 10.0, "spatial": 0.0, "sigma": 0.0}})):
        env = gym.make("Pendulum-v1")
        model = model_class("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu", **extra)
        model.learn(256)
        jumps.append(_mean_jump(model))
    plain, smooth = jumps
    assert smooth < 0.5 * plain, (plain, smooth)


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
