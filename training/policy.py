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

from flexlaunch_env.model.layout import SensedObservation

FRAME_TAIL_KEYS = ("frames", "every")
ERROR_INTEGRAL_KEYS = ("time_s", "limit")
# What a run's policy reads besides the current observation, as its metadata records it; a key
# absent from a run written before it takes its default (no tail, no integral).
HISTORY_DEFAULTS: dict[str, Any] = {"frame_tail": None, "error_integral": None}
HISTORY_KEYS = ("frame_stack", *HISTORY_DEFAULTS)
THETA_ERROR_COLUMN = int(SensedObservation.THETA_ERROR_RAD)  # the sensed pitch error, integrated


def history_of(metadata: dict[str, Any]) -> dict[str, Any]:
    """A run's history settings (frame_stack, frame_tail, error_integral) from its metadata."""
    return {
        "frame_stack": int(metadata["frame_stack"]),
        **{key: metadata.get(key, value) for key, value in HISTORY_DEFAULTS.items()},
    }


def policy_reads(metadata: dict[str, Any]) -> dict[str, Any]:
    """All a run's metadata tells its policy to read: the history, the observation scale and the
    control period (``SB3Policy.load`` builds the policy from these beside the weights)."""
    return {
        **history_of(metadata),
        "observation_scale": metadata["observation_scale"],
        "control_dt_s": metadata.get("control_dt_s"),
    }


def check_error_integral(spec: Any) -> dict[str, float] | None:
    """The config's ``error_integral``: null, or {time_s: T, limit: L}. With it the policy also
    reads z_k = clip(z_(k-1) + e_k dt / T, -L, L), z_(-1) = 0 at each episode's start: the
    running integral of the scaled pitch error e (error / its observation scale) over T,
    clipped at L (anti-windup), the integral action that gives the LQG its zero steady-state
    error. The clip keeps the input bounded, as a network needs."""
    if spec is None:
        return None
    if not isinstance(spec, dict) or set(spec) != set(ERROR_INTEGRAL_KEYS):
        raise ValueError(f"error_integral must be null or a mapping with exactly the keys {ERROR_INTEGRAL_KEYS}, got {spec!r}")
    for key in ERROR_INTEGRAL_KEYS:
        value = spec[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
            raise ValueError(f"error_integral.{key} must be a finite number > 0, got {value!r}")
    return {key: float(spec[key]) for key in ERROR_INTEGRAL_KEYS}


def integral_gain(dt_s: Any, spec: dict[str, float]) -> float:
    """The integral's gain per step, dt / T, for a control period ``dt_s``; T must be at least dt
    (a gain above 1 would integrate faster than the error is sampled; a vanishing T, inf)."""
    if isinstance(dt_s, bool) or not isinstance(dt_s, int | float) or not np.isfinite(dt_s) or dt_s <= 0:
        raise ValueError(f"the error integral needs the control period dt_s (> 0 s; metadata control_dt_s), got {dt_s!r}")
    if spec["time_s"] < dt_s:
        raise ValueError(f"error_integral.time_s = {spec['time_s']} s must be at least the control period {dt_s} s")
    return float(dt_s) / spec["time_s"]


def check_control_period(name: str, spec: dict[str, float] | None, trained_dt_s: Any, dt_s: float) -> None:
    """Refuse to fly ``name``, whose error integral (``spec``; None: none, nothing to check) was
    trained at ``trained_dt_s``, at another control period ``dt_s`` (its gain per step is dt / T)."""
    if spec is not None and not (trained_dt_s is not None and np.isclose(dt_s, trained_dt_s, rtol=1e-12, atol=0.0)):
        raise ValueError(f"{name} integrates its error at dt = {trained_dt_s} s; this env steps at {dt_s} s")


def integrate_error(previous: np.ndarray, scaled_error: np.ndarray, gain: float, limit: float) -> np.ndarray:
    """One step of ``check_error_integral``'s z: clip(previous + e gain, -limit, limit), gain = dt / T,
    in float32 (training's wrapper and ``SB3Policy`` both call this, so they agree to the bit)."""
    step = np.asarray(scaled_error, dtype=np.float32) * np.float32(gain)
    return np.clip(np.asarray(previous, dtype=np.float32) + step, np.float32(-limit), np.float32(limit)).astype(np.float32)


def history_frames(frame_stack: int, frame_tail: dict[str, int] | None = None) -> tuple[int, np.ndarray | None]:
    """What a policy's history holds and reads: (frames held, indices of the frames read in
    VecFrameStack's layout, oldest first; None: all). Without a tail, the last ``frame_stack``
    frames. With ``frame_tail`` {frames: m, every: k}: the last ``frame_stack`` frames and m
    older ones, k steps apart, back from the oldest of those, so the network reads
    frame_stack + m frames of a history frame_stack + m k long (16 + 16 x 10: 32 frames of 1.76 s, the shipped PPO's)."""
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
        error_integral: dict[str, float] | None = None,
        dt_s: float | None = None,
    ) -> None:
        self.model = model
        self.frame_stack, self.frame_tail = frame_stack, frame_tail  # the run's config's
        self.frames_held, kept = history_frames(frame_stack, frame_tail)
        self.error_integral = check_error_integral(error_integral)
        self._gain = None if self.error_integral is None else integral_gain(dt_s, self.error_integral)
        self.dt_s = dt_s
        self.observation_scale = np.asarray(observation_scale, dtype=np.float32)
        self.frame_width = self.observation_scale.size + (self.error_integral is not None)  # a frame: observation [, z]
        self._columns = history_columns(kept, self.frame_width)
        self.name = name
        self.observes = f"the last {frame_stack} sensed observations (error, rate, command, previous action)"
        if frame_tail is not None:
            frames, every = frame_tail["frames"], frame_tail["every"]
            self.observes += f" and {frames} older ones, {every} steps apart ({self.frames_held} steps)"
        if self.error_integral is not None:
            self.observes += ", each with the error's running integral (clipped, anti-windup)"

    def for_env(self, env: Any) -> SB3Policy:
        """This policy for ``env``: refused where the env's control period is not the one its
        error integral was trained at (the integral's gain per step is dt / T)."""
        check_control_period(self.name, self.error_integral, self.dt_s, float(env.unwrapped.control_settings.dt_s))
        return self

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
        from training.algorithms import algorithm_class

        model = algorithm_class(metadata["algo"]).load(path, device="cpu")
        history = history_of(metadata)  # keys absent in runs from before them: their defaults
        policy = cls(
            model,
            history["frame_stack"],
            np.array(metadata["observation_scale"]),
            name or f"RL ({metadata['algo'].upper()})",
            history["frame_tail"],
            history["error_integral"],
            metadata.get("control_dt_s"),
        )
        frames_read = policy.frames_held if policy._columns is None else policy._columns.size // policy.frame_width
        inputs = policy.frame_width * frames_read
        if model.observation_space.shape != (inputs,):
            raise ValueError(
                f"{path.name} reads {model.observation_space.shape[0]} inputs; {metadata_path} describes {inputs}"
                f" ({history}): the metadata is not this model's"
            )
        return policy

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions for observations (n, 4) or (4,); ``state`` is the history held (n, frames held *
        frame width), of which the network reads the kept frames (``history_frames``). A frame is
        the scaled observation, and with an error integral its z after it (``check_error_integral``)."""
        obs = np.asarray(observation, dtype=np.float32)
        batch = obs.reshape(-1, obs.shape[-1]) / self.observation_scale
        width = self.frame_width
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
        if self.error_integral is not None:
            assert self._gain is not None
            previous = np.where(starts, np.float32(0.0), state[:, -1])  # the newest frame's z; 0 at a start
            z = integrate_error(previous, batch[:, THETA_ERROR_COLUMN], self._gain, self.error_integral["limit"])
            batch = np.concatenate([batch, z[:, None]], axis=1, dtype=np.float32)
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
        Actions agree with ``model.predict``'s to float32 round-off. MLP policies of PPO and
        TRPO (tanh or ReLU, clipped to [-1, 1]) and SAC and TQC (tanh-squashed mean) only."""
        import torch

        policy = self.model.policy
        if hasattr(policy, "actor") and hasattr(policy.actor, "mu"):  # SAC, TQC
            hidden, head, output = policy.actor.latent_pi, policy.actor.mu, "tanh"
        elif hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # PPO, TRPO
            hidden, head, output = policy.mlp_extractor.policy_net, policy.action_net, "clip"
        else:
            raise ValueError(f"batch_invariant supports PPO, TRPO, SAC and TQC MLP policies, not {type(policy).__name__}")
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
