"""A trained SB3 policy behind the controllers' ``predict`` interface, on raw env observations.

The wrapper re-applies what training wrapped around the env (observation scale, frame stack
with VecFrameStack's reset semantics), so the benchmark feeds every controller the same
sensed observations.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numba
import numpy as np

FRAME_TAIL_KEYS = ("frames", "every")


def history_frames(frame_stack: int, frame_tail: dict[str, int] | None = None) -> tuple[int, np.ndarray | None]:
    """What a policy's history holds and reads: (frames held, indices of the frames read in
    VecFrameStack's layout, oldest first; None: all). Without a tail, the last ``frame_stack``
    frames. With ``frame_tail`` {frames: m, every: k}: the last ``frame_stack`` frames and m
    older ones, k steps apart, back from the oldest of those, so the network reads
    frame_stack + m frames of a history frame_stack + m k long (16 + 8 x 4: 24 frames, 0.48 s)."""
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, int) or frame_stack < 1:
        raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
    if frame_tail is None:
        return frame_stack, None
    if not isinstance(frame_tail, dict) or set(frame_tail) != set(FRAME_TAIL_KEYS):
        raise ValueError(f"frame_tail must be null or a mapping with exactly the keys {FRAME_TAIL_KEYS}, got {frame_tail!r}")
    frames, every = frame_tail["frames"], frame_tail["every"]
    for key, value, least in (("frames", frames, 1), ("every", every, 2)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"frame_tail.{key} must be an integer >= {least}, got {value!r}")
    held = frame_stack + frames * every
    lags = [*range(frame_stack), *(frame_stack - 1 + every * n for n in range(1, frames + 1))]  # 0: the newest
    return held, np.array(sorted(held - 1 - lag for lag in lags), dtype=np.intp)


def history_columns(kept: np.ndarray | None, width: int) -> np.ndarray | None:
    """The columns of a stacked observation (frames of ``width``) that hold the kept frames."""
    return None if kept is None else (kept[:, None] * width + np.arange(width)).ravel()


class SB3Policy:
    def __init__(
        self,
        model: Any,
        frame_stack: int,
        observation_scale: np.ndarray,
        name: str,
        frame_tail: dict[str, int] | None = None,
    ) -> None:
        self.model = model
        self.frame_stack, self.frame_tail = frame_stack, frame_tail  # the run's config's
        self.frames_held, kept = history_frames(frame_stack, frame_tail)
        self.observation_scale = np.asarray(observation_scale, dtype=np.float32)
        self._columns = history_columns(kept, self.observation_scale.size)
        self.name = name
        self.observes = f"the last {frame_stack} sensed observations (error, rate, command, previous action)"
        if frame_tail is not None:
            frames, every = frame_tail["frames"], frame_tail["every"]
            self.observes += f" and {frames} older ones, {every} steps apart ({self.frames_held} steps)"

    @classmethod
    def load(cls, path: str | Path, name: str | None = None) -> SB3Policy:
        """Load ``model.zip`` with the ``metadata.json`` written beside it by ``flexlaunch train``."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"policy file {str(path)!r} does not exist")
        metadata_path = path.parent / "metadata.json"
        if not metadata_path.is_file():
            raise ValueError(f"{metadata_path} (history: frame stack and tail; observation scale) is missing beside {path.name}")
        metadata = json.loads(metadata_path.read_text())
        from stable_baselines3 import PPO, SAC

        algorithms: dict[str, Any] = {"ppo": PPO, "sac": SAC}
        model = algorithms[metadata["algo"]].load(path, device="cpu")
        return cls(
            model,
            int(metadata["frame_stack"]),
            np.array(metadata["observation_scale"]),
            name or f"RL ({metadata['algo'].upper()})",
            metadata.get("frame_tail"),  # absent in runs from before the key: no tail
        )

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions for observations (n, 4) or (4,); ``state`` is the history held (n, frames held * 4),
        of which the network reads the kept frames (``history_frames``)."""
        obs = np.asarray(observation, dtype=np.float32)
        batch = obs.reshape(-1, obs.shape[-1]) / self.observation_scale
        width = batch.shape[1]
        if state is None:
            state = np.zeros((batch.shape[0], width * self.frames_held), dtype=np.float32)
            starts = np.ones(batch.shape[0], dtype=bool)
        else:
            starts = np.zeros(batch.shape[0], dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
        if state.shape != (batch.shape[0], width * self.frames_held):
            tail = (
                ""
                if self.frame_tail is None
                else f" ({self.frame_stack} + {self.frame_tail['frames']} every {self.frame_tail['every']})"
            )
            raise ValueError(
                f"state has shape {state.shape}; this policy holds {self.frames_held} frames of {width}{tail}:"
                f" give ({batch.shape[0]}, {width * self.frames_held}), the state its last predict returned, or None"
            )
        state = np.concatenate([state[:, width:], batch], axis=1, dtype=np.float32)  # the oldest frame out, the newest in
        if starts.any():
            state[starts, :-width] = 0.0  # a new episode's history is zeros, as VecFrameStack's
        read = state if self._columns is None else state[:, self._columns]
        if self._layers is not None and deterministic:
            action = self._numpy_action(read)
        else:
            action, _ = self.model.predict(read, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(-1, 1)
        return (action[0] if obs.ndim == 1 else action), state

    _layers: list[tuple[np.ndarray, np.ndarray, str]] | None = None

    def batch_invariant(self) -> SB3Policy:
        """The same policy whose deterministic action is computed in float32 by ``_dense_rows``
        and numpy, row by row the same whatever the batch (torch's float32 products differ with
        the batch size in the last bits: a Monte Carlo flight must not depend on its chunk).
        Actions agree with ``model.predict``'s to float32 round-off. MLP policies of PPO (tanh
        or ReLU, clipped to [-1, 1]) and SAC (tanh-squashed mean) only."""
        import torch

        policy = self.model.policy
        if hasattr(policy, "actor") and hasattr(policy.actor, "mu"):  # SAC
            hidden, head, output = policy.actor.latent_pi, policy.actor.mu, "tanh"
        elif hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # PPO
            hidden, head, output = policy.mlp_extractor.policy_net, policy.action_net, "clip"
        else:
            raise ValueError(f"batch_invariant supports SB3 PPO and SAC MLP policies, not {type(policy).__name__}")
        layers: list[tuple[np.ndarray, np.ndarray, str]] = []
        modules = list(hidden)
        for index, module in enumerate(modules):
            if isinstance(module, torch.nn.Linear):
                following = modules[index + 1] if index + 1 < len(modules) else None
                activation = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}.get(type(following), "")
                if following is not None and not activation:
                    raise ValueError(f"batch_invariant: unsupported activation {type(following).__name__}")
                layers.append((_weights(module), _bias(module), activation))
        layers.append((_weights(head), _bias(head), output))
        exact = copy.copy(self)
        exact._layers = layers
        return exact

    def _numpy_action(self, stacked: np.ndarray) -> np.ndarray:
        assert self._layers is not None
        values = np.ascontiguousarray(stacked, dtype=np.float32)
        for weights, bias, activation in self._layers:
            values = _dense_rows(values, weights, bias)  # row by row the same whatever the batch (not BLAS)
            if activation == "tanh":
                values = np.tanh(values)  # elementwise: numpy's float32 tanh is vectorised (4x its float64 one here)
            elif activation == "relu":
                values = np.maximum(values, 0.0)
            elif activation == "clip":
                values = np.clip(values, -1.0, 1.0)
        return values


@numba.njit(cache=True)
def _dense_rows(rows: np.ndarray, weights: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """rows @ weights + bias in float32, each output summed over the inputs in index order, row
    by row, so a row's result does not depend on the batch (BLAS's blocking changes its last
    bits with the batch size; numpy's float64 einsum, with float64 tanh, was 3x slower for the
    benchmark's policies). The loop over outputs is innermost: it vectorises without
    reordering any sum."""
    n_rows, n_inputs = rows.shape
    n_outputs = weights.shape[1]
    if weights.shape[0] != n_inputs or bias.shape[0] != n_outputs:  # numba reads past an array's end unchecked
        raise ValueError("_dense_rows: rows (n, m), weights (m, k) and bias (k,) disagree in m or k")
    out = np.empty((n_rows, n_outputs), dtype=np.float32)
    sums = np.empty(n_outputs, dtype=np.float32)
    for row in range(n_rows):
        sums[:] = 0.0
        for column in range(n_inputs):
            value = rows[row, column]
            weight_row = weights[column]
            for output in range(n_outputs):
                sums[output] += value * weight_row[output]
        for output in range(n_outputs):
            out[row, output] = sums[output] + bias[output]
    return out


def _weights(module: Any) -> np.ndarray:
    return module.weight.detach().cpu().numpy().astype(np.float32).T.copy()


def _bias(module: Any) -> np.ndarray:
    return module.bias.detach().cpu().numpy().astype(np.float32)
