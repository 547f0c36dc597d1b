"""PPO with CAPS's smoothness regularisation (config key ``smoothness``).

CAPS (Mysore, Mabsout, Mancuso and Saenko, "Regularizing Action Policies for Smooth Control with
Reinforcement Learning", ICRA 2021) adds to the policy's loss

    lambda_T * D(mu(s_t), mu(s_t+1)) + lambda_S * D(mu(s), mu(s~)),   s~ ~ N(s, sigma^2)

with D the Euclidean distance between the policy's mean actions (for this env's one action, the
absolute difference): the temporal term penalises a mean action that jumps from one step to the
next (the chatter of an unlucky PPO seed, issue #14), the spatial term one that jumps between
nearby observations (a high-gain policy). Both act on the
mean action directly, not through the noisy advantage estimate, and leave the exploration noise
alone (a penalty on the sampled actions' rate in the reward would also punish the noise).

Here the terms are minimised in a phase of their own after each PPO update (SB3's PPO loss has
no hook for an extra term): one pass over the rollout in PPO's minibatches, with an Adam of its
own at PPO's current learning rate and PPO's gradient clip, as phasic policy gradient runs its
auxiliary phase. PPO's own Adam would carry its update's momentum into the phase and move the
policy even at zero weights. One pass against PPO's n_epochs: the lambdas are not the weights
CAPS puts inside its loss. Only training uses this class; its saved models load with
``PPO.load`` too (the phase's optimiser is not saved: a resumed run starts it afresh).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy

from training.train import SMOOTHNESS_KEYS


def next_step_rows(episode_starts: np.ndarray, n_steps: int) -> np.ndarray:
    """Rows i of a flattened SB3 rollout (env-major, as ``RolloutBuffer.get`` leaves the
    observations: row = env * n_steps + t) whose next row i + 1 is the same env's next step of
    the same episode. ``episode_starts`` is the buffer's own (n_steps, n_envs) array, which
    ``get`` does not flatten."""
    if episode_starts.ndim != 2 or episode_starts.shape[0] != n_steps:
        raise ValueError(f"episode_starts must have shape (n_steps={n_steps}, n_envs), got {episode_starts.shape}")
    starts = episode_starts.swapaxes(0, 1).reshape(-1)  # env-major, as the observations
    rows = np.arange(starts.size - 1)
    same_env = (rows + 1) % n_steps != 0
    return rows[same_env & (starts[1:] == 0)]


def mean_action(policy: ActorCriticPolicy, observation: torch.Tensor) -> torch.Tensor:
    """The policy's mean action mu(s), differentiable (the deterministic action before clipping)."""
    distribution = policy.get_distribution(observation).distribution
    assert isinstance(distribution, torch.distributions.Normal), "CAPS here needs a Gaussian policy (a Box action)"
    return distribution.mean


def action_distance(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    """CAPS's D: the Euclidean distance between actions, per row."""
    return torch.linalg.vector_norm(first - second, dim=-1)


class SmoothPPO(PPO):
    """SB3's PPO followed, after each update, by CAPS's smoothness phase (module docstring).
    ``smoothness`` is required for a new model; ``load`` takes it from the saved model."""

    def __init__(self, *args: Any, smoothness: dict[str, float] | None = None, **kwargs: Any) -> None:
        self.smoothness = None if smoothness is None else dict(smoothness)
        self._smoothness_optimizer: torch.optim.Optimizer | None = None
        super().__init__(*args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_smoothness_optimizer"]

    def train(self) -> None:
        super().train()
        assert self.smoothness is not None, "SmoothPPO needs smoothness={'temporal', 'spatial', 'sigma'}"
        lambda_t, lambda_s, sigma = (self.smoothness[key] for key in SMOOTHNESS_KEYS)
        if lambda_t == 0.0 and lambda_s == 0.0:
            return
        if self._smoothness_optimizer is None:  # None after a load too: a resumed run starts it afresh
            self._smoothness_optimizer = torch.optim.Adam(self.policy.parameters())
        optimizer = self._smoothness_optimizer
        for group in optimizer.param_groups:
            group["lr"] = self.policy.optimizer.param_groups[0]["lr"]  # PPO's, on its schedule
        buffer = self.rollout_buffer
        assert buffer.generator_ready, "PPO's update leaves the observations env-major (RolloutBuffer.get)"
        rows = next_step_rows(buffer.episode_starts, buffer.buffer_size)
        order = rows[np.random.permutation(rows.size)]  # SB3 seeds numpy's global stream (set_random_seed)
        temporal, spatial = [], []
        for start in range(0, order.size, self.batch_size):
            batch = order[start : start + self.batch_size]
            now = torch.as_tensor(buffer.observations[batch], device=self.device)
            after = torch.as_tensor(buffer.observations[batch + 1], device=self.device)
            mean_now = mean_action(self.policy, now)
            jump_t = action_distance(mean_now, mean_action(self.policy, after)).mean()
            jump_s = action_distance(mean_now, mean_action(self.policy, now + sigma * torch.randn_like(now))).mean()
            loss = lambda_t * jump_t + lambda_s * jump_s
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            optimizer.step()
            temporal.append(jump_t.item())
            spatial.append(jump_s.item())
        self.logger.record("train/caps_temporal_jump", float(np.mean(temporal)) if temporal else float("nan"))
        self.logger.record("train/caps_spatial_jump", float(np.mean(spatial)) if spatial else float("nan"))
