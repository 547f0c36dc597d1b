"""``flexlaunch train``: Stable-Baselines3 (PPO, SAC; sb3-contrib's TRPO, TQC) on the randomised FlexLaunch mixture.

Configs are YAML in the rl-baselines3-zoo style (``training/configs``). Training runs on the
batched SB3 adapter over the benchmark's train split (24 cases, random steps, model
dispersions); a separate evaluation env flies the same split on seeds of its own (the
validation part: the test split is never seen) and keeps the best. Outputs in ``--out``: ``final_model.zip``,
``best_model.zip``, ``checkpoints/``, ``progress.csv`` (SB3 logger), ``evaluations.npz``,
``metadata.json`` (command, seed, wall time, versions, frame stack and tail, observation scale) and
``learning_curve.png``.
"""

from __future__ import annotations

import functools
import json
import math
import pickle
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexlaunch_env.model.layout import SensedObservation
from training.algorithms import ON_POLICY, REPLAY, algorithm_class, check_algorithm
from training.policy import (
    HISTORY_KEYS,
    THETA_ERROR_COLUMN,
    check_error_integral,
    history_columns,
    history_frames,
    integral_gain,
    integrate_error,
)

# The sensed observation (theta error, q_meas, theta_cmd, previous action) scaled to order 1.
_SCALES = {  # per sensed entry (layout.SensedObservation): a typical magnitude
    SensedObservation.THETA_ERROR_RAD: math.radians(2.0),
    SensedObservation.Q_MEAS_RAD_S: 0.1,
    SensedObservation.THETA_CMD_RAD: math.radians(2.0),
    SensedObservation.PREVIOUS_ACTION: 1.0,
}
OBSERVATION_SCALE = np.array([_SCALES[entry] for entry in SensedObservation], dtype=np.float32)
CONFIG_KEYS = {
    "algo",
    "reward",
    "normalize_reward",
    "n_timesteps",
    "envs_per_scenario",
    "frame_stack",
    "dispersion",
    "env_kwargs",
    "policy",
    "policy_kwargs",
    "hyperparams",
    "eval_freq_steps",
    "eval_episodes_per_scenario",
    "checkpoint_freq_steps",
    "smoothness",
}
OPTIONAL_CONFIG_KEYS: dict[str, Any] = {
    "frame_tail": None,
    "error_integral": None,
    "training_reward_weights": None,
}  # absent from configs written before them: their defaults
SMOOTHNESS_KEYS = ("temporal", "spatial", "sigma")  # CAPS's lambda_T, lambda_S and sigma (training/caps.py)


# What the agent is trained on (config key ``reward``), from the env's per-step cost c
# (``config.RewardWeights``; ``FlexLaunchSB3VecEnv.step_costs``, capped at the divergence bound's
# c_fail, as the benchmark's score caps it).
# - "env": the env's own reward, exp(-c), minus 100 on termination. It saturates: a 3 deg and a
#   6 deg error both earn about 0, so overshoot after a large step costs the agent nothing.
# - "tolerance": (exp(-c) + exp(-c / TOLERANCE_WIDTH)) / 2; a termination earns the env's reward: dm_control's
#   idea of a bounded reward with a wide margin (``rewards.tolerance``). The second term still
#   tells a 3 deg error from a 6 deg one; every step earns more than 0, so flying on always pays.
# - "cost": -c / COST_REWARD_SCALE, the benchmark's score as a reward; on termination
#   -c_fail / COST_REWARD_SCALE / (1 - gamma), the discounted cost of staying at the bound for
#   ever, so ending an episode never pays (an absorbing state).
# - "log_cost": -log(1 + c), termination -log(1 + c_fail) / (1 - gamma): the same ordering per step,
#   compressed.
# Validation (the EvalCallback that keeps the best model) always scores VALIDATION_REWARD, "score":
# -c per step and -c_fail for each step a termination leaves unflown, so a validation return is
# minus the steps times the benchmark's score of the episode, whatever the training reward.
TRAINING_REWARDS = ("env", "tolerance", "cost", "log_cost")
VALIDATION_REWARD = "score"
COST_REWARD_SCALE = 16.0  # c of a 4 deg error (training's largest step when the variants ran) -> reward -1
TOLERANCE_WIDTH = 25.0  # c of a 5 deg error -> exp(-1)


def shaped_reward(
    kind: str,
    reward: np.ndarray,
    cost: np.ndarray,
    terminated: np.ndarray,
    gamma: float,
    failure_cost: np.ndarray,
    unflown: np.ndarray | None = None,
) -> np.ndarray:
    """The reward ``kind`` (TRAINING_REWARDS or VALIDATION_REWARD) of one vector step, from the
    env's reward, its cost c, whether the step terminated, c_fail per env and (for "score") the
    steps a termination left unflown."""
    if kind == "env":
        return reward
    if kind == "tolerance":
        flying = 0.5 * (np.exp(-cost) + np.exp(-cost / TOLERANCE_WIDTH))
        return np.where(terminated, reward, flying).astype(np.float32)  # a termination: the env's reward (penalty)
    if kind == "score":
        if unflown is None:
            raise ValueError("the 'score' reward needs the unflown steps of each termination")
        return np.where(terminated, -failure_cost * unflown, -cost).astype(np.float32)

    def per_step(c: np.ndarray) -> np.ndarray:
        return np.log1p(c) if kind == "log_cost" else c / COST_REWARD_SCALE

    return np.where(terminated, -per_step(failure_cost) / (1.0 - gamma), -per_step(cost)).astype(np.float32)


SHIPPED_CONFIGS = Path(__file__).resolve().parent / "configs"  # installed with the package


def shipped_config(algo: str) -> Path:
    """The config that ships for ``algo`` (``training/configs/ALGO.yaml``), wherever the command
    runs; an algorithm tried without shipping has none, and is refused with its variant's path."""
    check_algorithm(algo)
    path = SHIPPED_CONFIGS / f"{algo}.yaml"
    if not path.is_file():
        variant = SHIPPED_CONFIGS / "variants" / f"{algo}.yaml"
        raise ValueError(f"{algo} ships no config (it was tried, not shipped): give --config {variant}")
    return path


def load_config(path: Path, algo: str) -> dict[str, Any]:
    import yaml

    check_algorithm(algo)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    document = yaml.safe_load(path.read_text())
    if not isinstance(document, dict) or "FlexLaunch-v2" not in document:
        raise ValueError(f"{path}: expected a top-level 'FlexLaunch-v2' block")
    config: dict[str, Any] = {**OPTIONAL_CONFIG_KEYS, **document["FlexLaunch-v2"]}
    unknown = sorted(set(config) - CONFIG_KEYS - set(OPTIONAL_CONFIG_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; known: {sorted(CONFIG_KEYS | set(OPTIONAL_CONFIG_KEYS))}")
    missing = sorted(CONFIG_KEYS - set(config))
    if missing:
        raise ValueError(f"{path}: missing key(s) {missing}")
    if config["algo"] != algo:
        raise ValueError(f"{path} is a {config['algo']!r} config, not {algo!r}")
    if not isinstance(config["hyperparams"], dict) or "gamma" not in config["hyperparams"]:
        raise ValueError(f"{path}: hyperparams.gamma is required (the training reward and its scaling read it)")
    hyperparameters(config["hyperparams"])  # a bad schedule fails here, before any env is built
    if not isinstance(config["normalize_reward"], bool):
        raise ValueError(f"{path}: normalize_reward must be true or false, got {config['normalize_reward']!r}")
    if config["reward"] not in TRAINING_REWARDS:
        raise ValueError(f"{path}: reward = {config['reward']!r}; choose one of {TRAINING_REWARDS}")
    config["smoothness"] = _smoothness(config["smoothness"], algo, path)
    try:
        history_frames(config["frame_stack"], config["frame_tail"])
        config["error_integral"] = check_error_integral(config["error_integral"])
        config["training_reward_weights"] = check_training_reward_weights(config["training_reward_weights"])
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    return config


def check_training_reward_weights(value: Any) -> dict[str, float] | None:
    """The config's ``training_reward_weights``: null, or a mapping of ``RewardWeights`` fields to
    the values the training envs use in place of the env's (say {actuator: 10.0}); validation, and
    so every choice between runs, keeps scoring the env's own cost (``validation_env``). Each
    value is checked as ``RewardWeights`` checks its fields."""
    import dataclasses

    from flexlaunch_env.sim.config import RewardWeights

    if value is None:
        return None
    fields = [item.name for item in dataclasses.fields(RewardWeights)]
    if not isinstance(value, dict) or not value or not set(value) <= set(fields):
        raise ValueError(f"training_reward_weights must be null or a mapping of some of {fields}, got {value!r}")
    RewardWeights(**value)  # each value: finite and non-negative, references positive
    return {key: float(value[key]) for key in fields if key in value}


def training_scenarios(config: dict[str, Any]) -> list[dict[str, Any]]:
    """What training flies: ``training_cases``, with the config's ``training_reward_weights`` (if
    any) in place of the env's reward weights. Validation flies ``training_cases`` as they are."""
    from flexlaunch_env.sim.config import RewardWeights

    cases = training_cases(config)
    if config["training_reward_weights"] is None:
        return cases
    weights = RewardWeights(**config["training_reward_weights"])  # the others at the env's defaults
    return [{**case, "reward": weights} for case in cases]


def _smoothness(value: Any, algo: str, path: Path) -> dict[str, float] | None:
    """The config's ``smoothness``: null (none), or CAPS's weights for PPO (training/caps.py)."""
    if value is None:
        return None
    if algo != "ppo":
        raise ValueError(f"{path}: smoothness (CAPS) is implemented for ppo only; set it to null for {algo}")
    if not isinstance(value, dict) or set(value) != set(SMOOTHNESS_KEYS):
        raise ValueError(f"{path}: smoothness must be null or a mapping with exactly the keys {SMOOTHNESS_KEYS}, got {value!r}")
    for key in SMOOTHNESS_KEYS:
        entry = value[key]
        if isinstance(entry, bool) or not isinstance(entry, int | float) or not math.isfinite(entry) or entry < 0:
            raise ValueError(f"{path}: smoothness.{key} must be a finite number >= 0, got {entry!r}")
    return {key: float(value[key]) for key in SMOOTHNESS_KEYS}


def _vec_wrappers():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ScaledObservation(VecEnvWrapper):
        """Divide observations by OBSERVATION_SCALE (terminal observations too)."""

        def reset(self) -> np.ndarray:
            observation = self.venv.reset()
            assert isinstance(observation, np.ndarray)
            return observation / OBSERVATION_SCALE

        def step_wait(self):
            observation, reward, done, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = info["terminal_observation"] / OBSERVATION_SCALE
            return observation / OBSERVATION_SCALE, reward, done, infos

    class TrainingReward(VecEnvWrapper):
        """The env's reward replaced by ``shaped_reward(kind, ...)``."""

        def __init__(self, venv: Any, kind: str, gamma: float) -> None:
            super().__init__(venv)
            self.kind, self.gamma = kind, gamma

        def reset(self) -> np.ndarray:
            observation = self.venv.reset()
            assert isinstance(observation, np.ndarray)
            return observation

        def step_wait(self):
            observation, reward, done, infos = self.venv.step_wait()
            shaped = shaped_reward(
                self.kind,
                reward,
                self.venv.step_costs,
                self.venv.step_terminated,
                self.gamma,
                self.venv.failure_costs,
                self.venv.unflown_steps,
            )
            return observation, shaped, done, infos

    return ScaledObservation, TrainingReward


def error_integral(venv: Any, spec: dict[str, float] | None) -> Any:
    """``venv`` (scaled observations) with the error integral z appended to each observation
    (``policy.check_error_integral``; terminal observations too), or ``venv`` where ``spec`` is None."""
    if spec is None:
        return venv
    import gymnasium as gym

    space = venv.observation_space
    low = np.append(space.low, -spec["limit"]).astype(space.dtype)
    high = np.append(space.high, spec["limit"]).astype(space.dtype)
    dt_s = float(venv.unwrapped.control_settings.dt_s)
    gain = integral_gain(dt_s, spec)  # dt / T, as SB3Policy computes it
    return _error_integral_class()(venv, gym.spaces.Box(low, high, dtype=space.dtype), gain, spec["limit"])


@functools.cache
def _error_integral_class() -> Any:
    """One class for every such env (EvalCallback warns when training and eval envs' types differ)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ErrorIntegral(VecEnvWrapper):
        """Each observation with z after it: z_k = clip(z_(k-1) + e_k gain, -limit, limit), 0 before an episode."""

        def __init__(self, venv: Any, observation_space: Any, gain: float, limit: float) -> None:
            super().__init__(venv, observation_space=observation_space)
            self.gain, self.limit = gain, limit
            self.z = np.zeros(venv.num_envs, dtype=np.float32)

        def _with(self, observation: np.ndarray, z: np.ndarray) -> np.ndarray:
            return np.concatenate([observation, z[..., None]], axis=-1, dtype=np.float32)

        def reset(self) -> np.ndarray:
            observation = np.asarray(self.venv.reset(), dtype=np.float32)
            self.z = integrate_error(
                np.zeros(len(observation), dtype=np.float32), observation[:, THETA_ERROR_COLUMN], self.gain, self.limit
            )
            return self._with(observation, self.z)

        def step_wait(self):
            observation, reward, done, infos = self.venv.step_wait()
            observation = np.asarray(observation, dtype=np.float32)
            for index, info in enumerate(infos):
                if "terminal_observation" in info:
                    last = np.asarray(info["terminal_observation"], dtype=np.float32)
                    z_last = integrate_error(self.z[index], last[THETA_ERROR_COLUMN], self.gain, self.limit)
                    info["terminal_observation"] = self._with(last, z_last)
            previous = np.where(np.asarray(done, dtype=bool), np.float32(0.0), self.z)  # a done env has reset
            self.z = integrate_error(previous, observation[:, THETA_ERROR_COLUMN], self.gain, self.limit)
            return self._with(observation, self.z), reward, done, infos

    return ErrorIntegral


def kept_frames(stack: Any, kept: Any, width: int) -> Any:
    """``stack`` (a VecFrameStack of frames ``width`` wide) seen through the frames ``history_frames``
    keeps (``kept``, indices oldest first; None: all of them), terminal observations too."""
    if kept is None:
        return stack
    import gymnasium as gym

    columns = history_columns(kept, width)
    space = stack.observation_space
    kept_space = gym.spaces.Box(space.low[columns], space.high[columns], dtype=space.dtype)
    return _kept_frames_class()(stack, kept_space, columns)


@functools.cache
def _kept_frames_class() -> Any:
    """One class for every such env (EvalCallback warns when training and eval envs' types differ)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class KeptFrames(VecEnvWrapper):
        """The ``columns`` of VecFrameStack's history (terminal observations too): the frames kept."""

        def __init__(self, venv: Any, observation_space: Any, columns: np.ndarray) -> None:
            super().__init__(venv, observation_space=observation_space)
            self.columns = columns

        def reset(self) -> np.ndarray:
            return np.asarray(self.venv.reset())[:, self.columns]

        def step_wait(self):
            observation, reward, done, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = info["terminal_observation"][self.columns]
            return observation[:, self.columns], reward, done, infos

    return KeptFrames


SCHEDULED = ("learning_rate", "clip_range")  # rl-baselines3-zoo's "lin_<value>": linear from value to 0


def hyperparameters(given: dict[str, Any]) -> dict[str, Any]:
    """The config's hyperparams for SB3, a "lin_<value>" learning rate or clip range as the
    linear schedule from value to 0 over training (rl-baselines3-zoo's notation); any other
    string there is an error naming the two forms."""
    chosen = dict(given)
    for name in SCHEDULED:
        value = chosen.get(name)
        if isinstance(value, str):
            start = value.removeprefix("lin_")
            try:
                initial = float(start) if value.startswith("lin_") else math.nan
            except ValueError:
                initial = math.nan
            if not math.isfinite(initial) or initial <= 0:
                raise ValueError(f"hyperparams.{name} = {value!r}: give a positive number or 'lin_<positive number>'")
            chosen[name] = lambda progress_remaining, initial=initial: progress_remaining * initial  # SB3: 1 -> 0
    return chosen


def validation_episode_steps(config: dict[str, Any]) -> int:
    """The steps of one validation episode under a training config: its episode length over dt."""
    from flexlaunch_env.sim.core import make_config

    return int(make_config(**training_cases(config)[0]).max_steps)  # a train case: env_kwargs may need its random command


def training_cases(config: dict[str, Any]) -> list[dict[str, Any]]:
    """The train split's cases under a training config (its dispersion and env options): what
    training flies, and what validation flies on seeds of its own."""
    from flexlaunch_env.sim.scenarios import training_mixture

    return training_mixture(config["dispersion"], **config["env_kwargs"])


# Task options added after runs recorded their digest: at the default they fly the episodes of before,
# so there they stay out of the digest, and the older runs still rank against new ones (select.choose).
DIGESTED_OFF_DEFAULT = ("random_step_every_s",)


def validation_cases_digest(config: dict[str, Any]) -> str:
    """A fingerprint of what a run under ``config`` validates on: each train case's resolved
    plant and task (``make_config``: every option with its default filled in, so 60 and 60.0 or
    an option given at its default digest alike; how the batch runs and renders left out) and
    the episodes per case (sha256 of their JSON, 16 hex digits). The vehicle file enters by its
    name (None: the shipped one), not by its contents. Runs of different digests validated on different cases, and their
    validation returns do not rank them (``select.choose``; ``select.revalidated_scores`` flies
    them on today's)."""
    import dataclasses
    import hashlib

    from flexlaunch_env.sim.config import TaskConfig
    from flexlaunch_env.sim.core import make_config

    def as_floats(value: Any) -> Any:  # 60 and 60.0 alike (a config may hold either); bools stay
        if isinstance(value, dict):
            return {key: as_floats(item) for key, item in value.items()}
        if isinstance(value, list | tuple):
            return [as_floats(item) for item in value]
        if isinstance(value, np.generic):
            value = value.item()
        return float(value) if isinstance(value, int) and not isinstance(value, bool) else value

    def task_fields(task: Any) -> dict[str, Any]:  # options added since runs were digested count off their default
        fields = dataclasses.asdict(task)
        defaults = TaskConfig()
        return {key: value for key, value in fields.items() if key not in DIGESTED_OFF_DEFAULT or value != getattr(defaults, key)}

    resolved = [
        as_floats({"plant": dataclasses.asdict(env.plant), "task": task_fields(env.task)})
        for env in (make_config(**case) for case in training_cases(config))
    ]
    text = json.dumps({"cases": resolved, "episodes_per_case": config["eval_episodes_per_scenario"]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_env(
    scenarios: list[dict[str, Any]],
    envs_per_scenario: int,
    frame_stack: int,
    seed: int,
    reward: str = "env",
    gamma: float = 0.99,
    normalize_reward: bool = False,
    evaluation: bool = False,
    frame_tail: dict[str, int] | None = None,
    integral: dict[str, float] | None = None,
):
    """The SB3 VecEnv stack used for training and evaluation: mixture -> training reward
    (``reward``, TRAINING_REWARDS; ``gamma`` the algorithm's) -> monitor -> observation scale
    [-> error integral (``integral``: ``policy.check_error_integral``)] -> frame stack
    (``frame_stack`` frames, or with ``frame_tail`` the frames ``history_frames`` keeps) [-> reward
    scaling]. ``normalize_reward``: SB3's VecNormalize divides the reward by the running
    standard deviation of the discounted return (rewards only; the observation scale stays the
    fixed OBSERVATION_SCALE, so a policy needs nothing saved beside it); ``evaluation``: the
    stack of an evaluation env, which scores VALIDATION_REWARD, unscaled. Why: SB3's PPO clips
    one gradient norm over actor and critic, so returns of order 10^3
    let the critic's gradient crowd out the actor's (seen: the "cost" reward learnt nothing)."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    if reward not in TRAINING_REWARDS:
        raise ValueError(f"reward = {reward!r}; choose one of {TRAINING_REWARDS}")
    venv = FlexLaunchSB3VecEnv.mixture(scenarios, envs_per_scenario, seed=seed)
    venv.seed(seed)
    scaled, training_reward = _vec_wrappers()
    # the monitor logs the unscaled training reward
    kind = VALIDATION_REWARD if evaluation else reward
    held, kept = history_frames(frame_stack, frame_tail)
    frames = error_integral(scaled(VecMonitor(training_reward(venv, kind, gamma))), check_error_integral(integral))
    stack: Any = kept_frames(VecFrameStack(frames, held), kept, frames.observation_space.shape[0])
    if normalize_reward:  # outermost: SB3's off-policy buffer stores VecNormalize's original observations.
        # An evaluation env holds one too, unused (EvalCallback syncs the pair), so it scores raw rewards.
        stack = VecNormalize(
            stack, training=not evaluation, norm_obs=False, norm_reward=not evaluation, clip_reward=math.inf, gamma=gamma
        )
    return stack


VALIDATION_SEED_OFFSET = 100_000  # a run of seed s validates on env seed s + this: its own episodes


def validation_env(config: dict[str, Any], seed: int) -> Any:
    """The validation part of the train split for a run of ``seed``: ``training_cases``,
    ``eval_episodes_per_scenario`` each, on env seeds of their own (seed + VALIDATION_SEED_OFFSET;
    never the test split), scoring VALIDATION_REWARD. Runs of one seed meet the same episodes."""
    return build_env(
        training_cases(config),
        config["eval_episodes_per_scenario"],
        config["frame_stack"],
        seed + VALIDATION_SEED_OFFSET,
        config["reward"],
        float(config["hyperparams"]["gamma"]),
        config["normalize_reward"],
        evaluation=True,
        frame_tail=config["frame_tail"],
        integral=config["error_integral"],
    )


CHECKPOINT_PREFIX = "rl_model"  # CheckpointCallback's: checkpoints/rl_model_<steps>_steps.zip
READS_FILE = "history.json"  # beside the checkpoints: the history and control period the run reads, and what it trains on
# what a run trains on beyond what it reads, also in READS_FILE: a resume under other values is refused
TRAINED_ON_KEYS = ("reward", "normalize_reward", "smoothness", "training_reward_weights")


def latest_checkpoint(out_dir: Path) -> tuple[Path, int] | None:
    """The newest checkpoint of a run folder and its step count, or None."""
    found: list[tuple[int, Path]] = []
    for path in (out_dir / "checkpoints").glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        count = path.stem.removeprefix(f"{CHECKPOINT_PREFIX}_").removesuffix("_steps")
        if count.isdigit():
            found.append((int(count), path))
    if not found:
        return None
    newest_steps, newest = max(found)
    return newest, newest_steps


def checkpoint_callback(**kwargs: Any) -> Any:
    """SB3's CheckpointCallback that keeps only the newest replay buffer: a resume reads the
    newest checkpoint's alone, and each buffer is pickled whole (SAC's 1M transitions of 96
    inputs, observation and next: 784 MB a checkpoint), so older ones only fill the disk. Older
    buffers go once this save's buffer is on disk (SB3 skips it without a buffer to save); every
    model checkpoint stays."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    class _NewestReplayCheckpoint(CheckpointCallback):
        def _on_step(self) -> bool:
            saving = self.n_calls % self.save_freq == 0
            result = super()._on_step()
            newest = Path(self._checkpoint_path("replay_buffer_", extension="pkl")) if saving else None
            if self.save_replay_buffer and newest is not None and newest.is_file():  # SB3 skips it without a buffer
                for path in Path(self.save_path).glob(f"{self.name_prefix}_replay_buffer_*_steps.pkl"):
                    if path != newest:
                        path.unlink()
            return result

    return _NewestReplayCheckpoint(**kwargs)


def train(
    algo: str,
    config_path: Path,
    seed: int,
    out_dir: Path,
    timesteps: int | None = None,
    progress: bool = True,
    resume: bool = False,
) -> dict[str, Any]:
    """Train one policy; returns the metadata written to ``out_dir/metadata.json``.

    ``resume``: continue the run in ``out_dir`` from its newest checkpoint (weights, optimiser
    state and step count; an off-policy run's replay buffer too) up to the same total,
    evaluating and saving on the uninterrupted run's step grid. The envs are seeded afresh, so a resumed run is not
    bit-identical to an uninterrupted one; the validation history and the best model carry over
    (evaluations of the interrupted part after its checkpoint stay in the log), the earlier
    CSV log is kept as ``progress_until_<steps>.csv`` and ``wall_time_s`` is this part's."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.logger import configure

    config = load_config(config_path, algo)
    if timesteps is not None and (isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1):
        raise ValueError(f"--timesteps must be a positive integer, got {timesteps!r}")
    total = int(timesteps if timesteps is not None else config["n_timesteps"])
    n_envs = config["envs_per_scenario"] * len(training_cases(config))
    if algo in ON_POLICY:  # on-policy: learns in whole rollouts; the total is rounded up to one, and said so
        rollout = config["hyperparams"]["n_steps"] * n_envs
        rounded = -(-total // rollout) * rollout
        if rounded != total:
            print(f"{algo.upper()} learns in rollouts of n_steps x envs = {rollout} steps: {total} become {rounded}", flush=True)
        total = rounded
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    scenarios = training_scenarios(config)
    if progress:
        print(f"building the {len(scenarios)} training cases' model pools ({n_envs} envs)", flush=True)
    gamma = float(config["hyperparams"]["gamma"])  # required (load_config): the training reward reads it too
    env = build_env(
        scenarios,
        config["envs_per_scenario"],
        config["frame_stack"],
        seed,
        config["reward"],
        gamma,
        config["normalize_reward"],
        frame_tail=config["frame_tail"],
        integral=config["error_integral"],
    )
    eval_env = validation_env(config, seed)
    algorithm = algorithm_class(algo)
    extra: dict[str, Any] = {}
    if config["smoothness"] is not None:  # PPO with CAPS's smoothness phase; its models load with PPO.load
        from training.caps import SmoothPPO

        algorithm, extra = SmoothPPO, {"smoothness": config["smoothness"]}
    checkpoint = latest_checkpoint(out_dir) if resume else None
    if resume and checkpoint is None:
        raise ValueError(f"nothing to resume in {out_dir}: no {CHECKPOINT_PREFIX}_<steps>_steps.zip in its checkpoints/")
    # what the policy reads and what it trains on, kept beside the checkpoints from the start: a
    # resume under another history (time_s or the control period do not show in the observation
    # space), another reward or its scaling, CAPS or other training weights is refused
    control_dt_s = float(env.unwrapped.control_settings.dt_s)
    reads = {key: config[key] for key in HISTORY_KEYS} | {"control_dt_s": control_dt_s}
    reads |= {key: config[key] for key in TRAINED_ON_KEYS}
    reads_path = out_dir / "checkpoints" / READS_FILE
    if checkpoint is not None and reads_path.is_file():  # runs from before the file: no record to check
        # a record from before TRAINED_ON_KEYS holds the history alone: those keys go unchecked,
        # and once the rest holds, the record is completed with what the run trains on from here
        stored = json.loads(reads_path.read_text())
        recorded = {key: reads[key] for key in TRAINED_ON_KEYS} | stored
        if recorded == reads and stored != reads:
            reads_path.write_text(json.dumps(reads, indent=2) + "\n")
        if recorded != reads:
            raise ValueError(
                f"{out_dir} was trained reading {recorded} ({reads_path}); this config reads {reads}:"
                " resume it under its own config"
            )
    elif checkpoint is None:
        reads_path.parent.mkdir(parents=True, exist_ok=True)
        reads_path.write_text(json.dumps(reads, indent=2) + "\n")
    if checkpoint is not None:
        buffer = checkpoint[0].parent / f"{CHECKPOINT_PREFIX}_replay_buffer_{checkpoint[1]}_steps.pkl"
        unusable = (
            f"cannot resume {algo}: {buffer} (the replay buffer at the checkpoint) is {{}}; a run stopped while"
            " writing it has only its previous checkpoint: move the newer model zip away"
        )
        if algo in REPLAY and not buffer.is_file():  # without it an off-policy run would learn from a nearly empty one
            raise ValueError(unusable.format("missing"))
        model = algorithm.load(checkpoint[0], env=env, device="cpu", **extra)
        if algo in REPLAY:
            try:
                model.load_replay_buffer(buffer)
            except (EOFError, pickle.UnpicklingError) as error:  # SB3 pickles to the final name: a cut write is short
                raise ValueError(unusable.format(f"truncated ({error})")) from error
        scaling = checkpoint[0].parent / f"{CHECKPOINT_PREFIX}_vecnormalize_{checkpoint[1]}_steps.pkl"
        if config["normalize_reward"]:  # the reward scale's running statistics carry over
            from stable_baselines3.common.vec_env import VecNormalize

            if not scaling.is_file():
                raise ValueError(
                    f"cannot resume with normalize_reward: {scaling} (the reward scale at the checkpoint) is missing"
                )

            normalizer = model.get_vec_normalize_env()
            assert normalizer is not None
            normalizer.ret_rms = VecNormalize.load(str(scaling), normalizer.venv).ret_rms
        if (out_dir / "progress.csv").is_file():  # kept, under a name no later resume reuses
            kept, part = out_dir / f"progress_until_{checkpoint[1]}.csv", 2
            while kept.exists():
                kept, part = out_dir / f"progress_until_{checkpoint[1]}_{part}.csv", part + 1
            (out_dir / "progress.csv").rename(kept)
    else:
        model = algorithm(
            config["policy"],
            env,
            seed=seed,
            device="cpu",
            policy_kwargs=config["policy_kwargs"],
            verbose=0,
            **extra,
            **hyperparameters(config["hyperparams"]),
        )
    model.set_logger(configure(str(out_dir), ["csv"]))
    assert env.num_envs == n_envs
    validation = EvalCallback(
        eval_env,
        eval_freq=max(config["eval_freq_steps"] // n_envs, 1),
        n_eval_episodes=eval_env.num_envs,  # one episode per validation env
        best_model_save_path=str(out_dir),
        log_path=str(out_dir),
        deterministic=True,
        verbose=0,
    )
    checkpoints = checkpoint_callback(
        save_freq=max(config["checkpoint_freq_steps"] // n_envs, 1),
        save_path=str(out_dir / "checkpoints"),
        name_prefix=CHECKPOINT_PREFIX,
        save_replay_buffer=algo in REPLAY,
        save_vecnormalize=bool(config["normalize_reward"]),
    )
    done = model.num_timesteps if checkpoint is not None else 0
    if checkpoint is not None:
        _continue_validation_log(validation, out_dir / "evaluations.npz")
        for callback in (validation, checkpoints):  # evaluate and save on the uninterrupted run's grid
            callback.n_calls = done // n_envs
    callbacks = CallbackList([validation, checkpoints])
    start = time.perf_counter()
    model.learn(
        total_timesteps=max(total - done, 0), callback=callbacks, progress_bar=progress, reset_num_timesteps=checkpoint is None
    )
    wall_time_s = time.perf_counter() - start
    model.save(out_dir / "final_model.zip")
    metadata = {
        "algo": algo,
        "seed": seed,
        "config": str(config_path),
        "timesteps": total,
        "n_envs": n_envs,
        "wall_time_s": wall_time_s,
        "frame_stack": config["frame_stack"],
        "frame_tail": config["frame_tail"],
        "error_integral": config["error_integral"],
        "control_dt_s": control_dt_s,
        "reward": config["reward"],
        "normalize_reward": bool(config["normalize_reward"]),
        "smoothness": config["smoothness"],
        "training_reward_weights": config["training_reward_weights"],
        "validation_reward": VALIDATION_REWARD,
        "validation_episode_steps": validation_episode_steps(config),
        "validation_cases": validation_cases_digest(config),
        "observation_scale": OBSERVATION_SCALE.tolist(),
        "command": " ".join(["flexlaunch", "train", *sys.argv[2:]]) if sys.argv[1:2] == ["train"] else " ".join(sys.argv),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cpu_threads": torch.get_num_threads(),
        "resumed_from_steps": None if checkpoint is None else checkpoint[1],
    }
    (out_dir / "metadata.json").write_text(json.dumps(metadata, indent=2) + "\n")
    plot_learning_curve(out_dir)
    return metadata


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0, 1, 2, 3, 4]; '0,2,7' -> [0, 2, 7]; ranges and lists combine ('0-2,9')."""
    seeds: list[int] = []
    for part in text.split(","):
        low, separator, high = part.strip().partition("-")
        if not low.isdigit() or (separator and not high.isdigit()):
            raise ValueError(f"--seeds {text!r}: expected non-negative seeds such as 0-4 or 0,2,7")
        first, last = int(low), int(high) if separator else int(low)
        if last < first:
            raise ValueError(f"--seeds {text!r}: the range {part} runs backwards")
        seeds += range(first, last + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} names a seed twice")
    return seeds


def train_seed(payload: tuple[str, Path, int, Path, int | None, bool, bool]) -> dict[str, Any]:
    """One run of ``train_seeds`` (a campaign task): its metadata. ``one_thread``: torch on one
    thread, as the task holds one CPU (a Ray task)."""
    algo, config_path, seed, out_dir, timesteps, resume, one_thread = payload
    if one_thread:
        import torch

        torch.set_num_threads(1)
    return train(algo, config_path, seed, out_dir, timesteps, progress=False, resume=resume)


def train_seeds(
    algo: str,
    config_path: Path,
    seeds: list[int],
    out_parent: Path,
    timesteps: int | None = None,
    resume: bool = False,
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Train one run per seed into ``out_parent/ALGO_seedN``, each a task of ``campaign.run_tasks``
    (Ray, one CPU and one torch thread each; ``workers=1``: one after another in this process).
    On a cluster, ``out_parent`` must be a folder every node sees. Returns the runs' metadata in
    seed order."""
    from tqdm import tqdm

    from baselines.campaign import check_ray_address, check_workers, run_tasks, uses_ray

    load_config(config_path, algo)  # a bad config fails here, before any task starts
    check_workers(workers)
    check_ray_address(ray_address)
    config_path, out_parent = config_path.resolve(), out_parent.resolve()  # a worker's folder may differ
    one_thread = uses_ray(workers, ray_address)
    payloads = [(algo, config_path, seed, out_parent / f"{algo}_seed{seed}", timesteps, resume, one_thread) for seed in seeds]
    done: dict[int, dict[str, Any]] = {}
    with tqdm(total=len(seeds), desc=f"{algo} seeds", unit="run", disable=not progress) as bar:
        run_tasks(train_seed, payloads, done.__setitem__, workers, ray_address, progress=bar.update)
    return [done[index] for index in range(len(seeds))]


def _continue_validation_log(validation: Any, log: Path) -> None:
    """Give a resumed run's EvalCallback every evaluation made so far, those after the checkpoint
    included (best_model.zip may come from one of them), so its log and its best model carry
    over consistently (SB3 starts both afresh): the resumed part's evaluations follow them."""
    if not log.is_file():
        return
    previous = np.load(log)
    validation.evaluations_timesteps = list(previous["timesteps"])
    validation.evaluations_results = [list(row) for row in previous["results"]]
    validation.evaluations_length = [list(row) for row in previous["ep_lengths"]]
    if len(previous["timesteps"]):
        validation.best_mean_reward = float(previous["results"].mean(axis=1).max())


def plot_learning_curve(out_dir: Path) -> Path | None:
    """learning_curve.png from the EvalCallback's evaluations.npz: for a run validated on the
    score (metadata ``validation_reward``), the mean validation score per evaluation (lower is
    better, log scale), else the mean +/- std of the validation return."""
    log = out_dir / "evaluations.npz"
    if not log.is_file():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.load(log)
    steps, returns = data["timesteps"], data["results"]
    metadata_path = out_dir / "metadata.json"
    metadata = json.loads(metadata_path.read_text()) if metadata_path.is_file() else {}
    fig, axis = plt.subplots(figsize=(7, 4))
    if metadata.get("validation_reward") == VALIDATION_REWARD:
        episode_steps = metadata["validation_episode_steps"]
        scores = -returns / episode_steps  # per episode: a return is minus the steps times the score
        axis.plot(
            steps, scores.mean(axis=1), marker="o", label=f"mean validation score ({returns.shape[1]} train-split episodes)"
        )
        axis.plot(steps, np.median(scores, axis=1), marker=".", linestyle="--", label="median")
        best = int(np.argmax(returns.mean(axis=1)))
        axis.scatter(
            [steps[best]], [scores.mean(axis=1)[best]], s=120, facecolors="none", edgecolors="k", label="kept (best_model.zip)"
        )
        axis.set_yscale("log")
        axis.set_ylabel("score: mean per-step cost (lower is better)")
        axis.set_title(f"{metadata['algo'].upper()} seed {metadata['seed']}: validation on the train split")
    else:
        mean, std = returns.mean(axis=1), returns.std(axis=1)
        axis.plot(steps, mean, label="evaluation return (24 benchmark cases)")
        axis.fill_between(steps, mean - std, mean + std, alpha=0.3)
        axis.set_ylabel("episode return")
    axis.set_xlabel("environment steps")
    axis.legend(fontsize=8)
    fig.tight_layout()
    path = out_dir / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
