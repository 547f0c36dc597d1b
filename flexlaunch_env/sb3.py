"""Stable-Baselines3 adapter: the native batched FlexLaunch core as an SB3 ``VecEnv``.

SB3 resets a finished sub-env inside the same ``step`` and passes the last observation as
``info["terminal_observation"]`` (with ``"TimeLimit.truncated"`` on truncation); this adapter
does exactly that on top of :class:`~flexlaunch_env.sim.core.LauncherCore`. Seeding matches the
Gymnasium vector env: sub-env i seeded with seed + i behaves as a single env seeded so.
Needs the ``rl`` extra: ``pip install 'flexlaunch[rl]'``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from flexlaunch_env.env import _child_seed, validate_actions
from flexlaunch_env.model.layout import Output
from flexlaunch_env.sim import task
from flexlaunch_env.sim.core import ControlSettings, LauncherCore, make_config
from flexlaunch_env.sim.threads import AUTO

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError("the SB3 adapter needs stable-baselines3: pip install 'flexlaunch[rl]'") from error


# The step outputs task.step_cost reads, in the order _cost unpacks them.
_COST_OUTPUTS = [Output.THETA_CMD_RAD, Output.THETA_RAD, Output.LOAD_FRACTION, Output.ENGINE_MOMENT_N_M]


class FlexLaunchSB3VecEnv(VecEnv):
    """FlexLaunch episodes stepped as batches, with SB3's autoreset semantics.

    ``FlexLaunchSB3VecEnv(num_envs, preset=None, seed=None, **options)`` runs one
    configuration; ``FlexLaunchSB3VecEnv.mixture(scenarios, envs_per_scenario, seed)`` runs
    several (e.g. sensor placements, sloshing models, turbulence levels), each as its own
    batched core, concatenated in order. All scenarios share the sensed observation space.
    """

    def __init__(self, num_envs: int, preset: str | None = None, seed: int | None = None, **options: Any) -> None:
        self._init_cores([make_config(preset, **options)], num_envs, seed)

    @classmethod
    def mixture(
        cls, scenarios: Sequence[dict[str, Any]], envs_per_scenario: int, seed: int | None = None, threads: int | str = AUTO
    ) -> FlexLaunchSB3VecEnv:
        """Each scenario as its own batch of ``envs_per_scenario`` envs; ``threads`` applies to
        every batch of 256 envs or more (smaller ones run on one thread)."""
        env = cls.__new__(cls)
        env._init_cores([make_config(**{"threads": threads, **scenario}) for scenario in scenarios], envs_per_scenario, seed)
        return env

    @property
    def control_settings(self) -> ControlSettings:
        """Action scale, rate limit and control period, which every core of a mixture must share
        (``bind_controller``); the gyro station where all share it, else None."""
        every = [core.control_settings for core in self.cores]
        actuation = {(item.action_scale_rad, item.max_rate_rad_s, item.dt_s) for item in every}
        if len(actuation) > 1:
            raise ValueError(f"the mixture's scenarios differ in action scale, rate limit or dt: {sorted(actuation)}")
        stations = {item.x_gyro_m for item in every}
        return dataclasses.replace(every[0], x_gyro_m=stations.pop() if len(stations) == 1 else None)

    def _init_cores(self, configs: list[Any], envs_per_core: int, seed: int | None) -> None:
        self.cores = [LauncherCore(config, envs_per_core) for config in configs]
        sizes = {core.observation_size for core in self.cores}
        if len(sizes) != 1:
            raise ValueError(f"scenarios have different observation sizes {sorted(sizes)}; use observation='sensed'")
        self.config = configs[0]
        self.core = self.cores[0]
        bound = self.core.observation_bounds()
        observation_space = gym.spaces.Box(-bound, bound, dtype=np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        num_envs = envs_per_core * len(self.cores)
        self._slices = [slice(k * envs_per_core, (k + 1) * envs_per_core) for k in range(len(self.cores))]
        super().__init__(num_envs, observation_space, action_space)
        self._env_generators = [np.random.default_rng(None if seed is None else seed + i) for i in range(num_envs)]
        self._actions = np.zeros(num_envs)
        self._last_cost = np.zeros(num_envs)
        self._failure_cost = np.repeat([config.task.failure_step_cost for config in configs], envs_per_core)
        # the last step's cost signals per env, filled core by core (_step_core), evaluated at once (_cost)
        self._cost_outputs = np.zeros((num_envs, len(_COST_OUTPUTS)))
        self._cost_action, self._cost_previous_action = np.zeros(num_envs), np.zeros(num_envs)
        # task.step_cost's weights per env, one column per weight (cores may weigh differently)
        self._cost_weights = tuple(np.repeat([config.task.reward.cost_weights for config in configs], envs_per_core, axis=0).T)
        self._last_terminated = np.zeros(num_envs, dtype=bool)
        self._last_remaining = np.zeros(num_envs, dtype=np.int64)  # steps an episode ended early left unflown

    @property
    def failure_costs(self) -> np.ndarray:
        """c_fail per env: the cost at its case's divergence bound (``TaskConfig.failure_step_cost``)."""
        return self._failure_cost.copy()

    @property
    def step_terminated(self) -> np.ndarray:
        """Per env, whether the last step ended its episode by divergence or break-up (not by time)."""
        return self._last_terminated.copy()

    @property
    def unflown_steps(self) -> np.ndarray:
        """Per env, the steps of its episode that the last step's termination left unflown, the
        terminating step included (0 where it did not terminate): what the benchmark's score
        counts at c_fail."""
        return np.where(self._last_terminated, self._last_remaining, 0)

    @property
    def step_costs(self) -> np.ndarray:
        """The last step's cost c of the reward r = exp(-c) per env (``task.step_cost`` on the
        step's signals, as the benchmark's score computes it), at most the cost at the divergence
        bound; a terminated step counts at that cap."""
        return np.where(self._last_terminated, self._failure_cost, self._last_cost)

    # --- SB3 VecEnv API -----------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """As a Gymnasium env's reset: envs given a seed (``seed()``), and all on the first
        reset, re-seed their streams; the others continue them."""
        options = [item for item in getattr(self, "_options", []) if item]
        if options:  # set_options: refused by name, as the Gymnasium envs do, rather than ignored
            raise ValueError(f"reset options are not supported, got {sorted(options[0])} (set_options)")
        first = not getattr(self, "_was_reset", False)
        child: list[int | None] = []
        for row, seed in enumerate(self._seeds):
            if seed is not None:
                self._env_generators[row], _ = gym.utils.seeding.np_random(seed)
            child.append(_child_seed(self._env_generators[row]) if seed is not None or first else None)
        self._reset_seeds()
        self._was_reset = True
        observations = []
        for core, rows in zip(self.cores, self._slices, strict=True):
            core.reset_rows(np.arange(core.n_envs), child[rows])
            observations.append(core.initial_observation())
        return np.concatenate(observations)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = validate_actions(actions, self.num_envs)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        parts = [self._step_core(core, rows) for core, rows in zip(self.cores, self._slices, strict=True)]
        observation = np.concatenate([part[0] for part in parts])
        reward = np.concatenate([part[1] for part in parts])
        done = np.concatenate([part[2] for part in parts])
        infos = [info for part in parts for info in part[3]]
        self._last_cost = self._cost()
        self._last_terminated = np.array([bool(info.get("termination")) for info in infos])
        self._last_remaining = np.concatenate([part[4] for part in parts])
        return observation, reward.astype(np.float32), done, infos

    def _step_core(
        self, core: LauncherCore, rows: slice
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]], np.ndarray]:
        previous = core.previous_action.copy()
        result = core.step(self._actions[rows])
        unflown = core.config.max_steps - core.step_count + 1  # read before the autoreset zeroes the count
        # the step's cost signals, read before the autoreset overwrites the finished rows
        self._cost_outputs[rows] = result.outputs[:, _COST_OUTPUTS]
        self._cost_action[rows], self._cost_previous_action[rows] = core.previous_action, previous
        observation, reward = result.observation, result.reward
        terminated, truncated = result.terminated, result.truncated
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(core.n_envs)]
        if done.any():
            finished = np.nonzero(done)[0]
            broke_up = result.broke_up  # a property computed over the batch: once, not per row
            for row in finished:
                infos[row] = {
                    "terminal_observation": observation[row].copy(),
                    "TimeLimit.truncated": bool(truncated[row] and not terminated[row]),
                    "termination": "break_up" if broke_up[row] else ("diverged" if terminated[row] else ""),
                }
            core.reset_rows(finished)  # as a single env's unseeded reset: its stream continues
            observation[finished] = core.initial_observation(finished)
        return observation, reward, done, infos, unflown

    def _cost(self) -> np.ndarray:
        """c of each env's last step (``task.step_cost``), capped at the divergence bound's cost:
        one evaluation over every core of a mixture from the signals ``_step_core`` stored (per
        core, the 24 small numpy evaluations of the training mixture took a third of its 48-env
        step: 1.9-2.4 ms against 1.2-1.5 ms, two interleaved rounds of three 2000-step runs on
        a quiet 2-core machine, the same costs bit for bit)."""
        command, theta, load, moment = self._cost_outputs.T
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged state: capped below
            cost = task.step_cost(
                command - theta, self._cost_action, self._cost_previous_action, load, moment, self._cost_weights
            )
        return np.where(np.isfinite(cost), np.minimum(cost, self._failure_cost), self._failure_cost)

    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        if attr_name == "render_mode":
            return [None] * len(self._indices(indices))
        return [getattr(self.core, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"cannot set {attr_name!r}: the batched core has no per-env attributes")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        raise AttributeError(f"env_method({method_name!r}) is not supported by the batched adapter")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)
