"""PPO with CAPS's smoothness regularisation (config key ``smoothness``).

CAPS (Mysore, Mabsout, Mancuso and Saenko, "Regularizing Action Policies for Smooth Control with
Reinforcement Learning", ICRA 2021) adds to the policy's loss

    lambda_T * D(mu(s_t), mu(s_t+1)) + lambda_S * D(mu(s), mu(s~)),   s~ ~ N(s, sigma^2)

with D the Euclidean distance between the policy's mean actions (for this env's one action, the
absolute difference): the temporal term penalises a
mean action that jumps from one step to the next (the chatter of an unlucky PPO seed, issue #14),
the spatial term one that jumps between nearby observations (a high-gain policy). Both act on the
mean action directly, not through the noisy advantage estimate, and leave the exploration noise
alone (a penalty on the sampled actions' rate in the reward would also punish the noise).

Here the terms are minimised in a phase of their own after each PPO update, one pass over the
rollout in PPO's minibatches with PPO's optimiser and gradient clip (the auxiliary phase of
phasic policy gradient), rather than inside SB3's PPO loss, which has no hook for an extra term.
Only training uses this class: its saved models load with ``PPO.load``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy

from training.train import SMOOTHNESS_KEYS


def next_step_rows(episode_starts: np.ndarray, n_steps: int) -> np.ndarray:
    """Rows i of a flattened SB3 rollout (env-major: row = env * n_steps + t) whose next row i + 1
    is the same env's next step of the same episode."""
    starts = episode_starts.reshape(-1)
    rows = np.arange(starts.size - 1)
    same_env = (rows + 1) % n_steps != 0
    return rows[same_env & (starts[1:] == 0)]


def mean_action(policy: ActorCriticPolicy, observation: torch.Tensor) -> torch.Tensor:
    """The policy's mean action mu(s), differentiable (the deterministic action before clipping)."""
    distribution = policy.get_distribution(observation).distribution
    assert isinstance(distribution, torch.distributions.Normal), "CAPS here needs a Gaussian policy (a Box action)"
    return distribution.mean


class SmoothPPO(PPO):
    """SB3's PPO followed, after each update, by CAPS's smoothness phase (module docstring)."""

    def __init__(self, *args: Any, smoothness: dict[str, float], **kwargs: Any) -> None:
        self.smoothness = dict(smoothness)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        super().train()
        buffer = self.rollout_buffer
        assert buffer.generator_ready, "PPO's update flattens the rollout (env-major) before this phase"
        lambda_t, lambda_s, sigma = (self.smoothness[key] for key in SMOOTHNESS_KEYS)
        rows = next_step_rows(buffer.episode_starts, buffer.buffer_size)
        order = rows[np.random.permutation(rows.size)]  # SB3 seeds numpy's global stream (set_random_seed)
        temporal, spatial = [], []
        for start in range(0, order.size, self.batch_size):
            batch = order[start : start + self.batch_size]
            now = torch.as_tensor(buffer.observations[batch], device=self.device)
            after = torch.as_tensor(buffer.observations[batch + 1], device=self.device)
            mean_now = mean_action(self.policy, now)
            jump_t = (mean_now - mean_action(self.policy, after)).abs().sum(dim=-1).mean()
            jump_s = (mean_now - mean_action(self.policy, now + sigma * torch.randn_like(now))).abs().sum(dim=-1).mean()
            loss = lambda_t * jump_t + lambda_s * jump_s
            self.policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            temporal.append(jump_t.item())
            spatial.append(jump_s.item())
        self.logger.record("train/caps_temporal_jump", float(np.mean(temporal)) if temporal else float("nan"))
        self.logger.record("train/caps_spatial_jump", float(np.mean(spatial)) if spatial else float("nan"))
