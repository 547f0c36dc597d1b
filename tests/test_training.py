"""Training pipeline, the shipped policy, and the benchmark command."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.runner import SHIPPED_POLICY
from flexlaunch_env.tools.cli import main
from training.algorithms import REPLAY, algorithm_class
from training.policy import SB3Policy
from training.train import (
    TRAINED_ON_KEYS,
    load_config,
    shipped_config,
    train,
    validation_cases_digest,
    validation_episode_steps,
)

CONFIGS = Path(__file__).resolve().parent.parent / "training" / "configs"
# SAC's buffer_size: SB3 allocates it whole and a checkpoint pickles it whole (784 MB each at the
# shipped 1M), so a test's resume run wrote 2.3 GB before it was cut to the steps a test takes
TINY = {
    "ppo": {"n_steps": 16, "batch_size": 64, "n_epochs": 1},
    "sac": {"learning_starts": 50, "batch_size": 32, "buffer_size": 2000},
    "tqc": {"learning_starts": 50, "batch_size": 32, "buffer_size": 2000},
}


def tiny_config(tmp_path: Path, algo: str) -> Path:
    """The shipped config with a test-sized rollout (the pipeline is the same)."""
    import yaml

    shipped = CONFIGS / f"{algo}.yaml"
    document = yaml.safe_load((shipped if shipped.is_file() else CONFIGS / "variants" / f"{algo}.yaml").read_text())
    block = document["FlexLaunch-v2"]
    block["hyperparams"].update(TINY[algo])
    block["envs_per_scenario"] = 1
    path = tmp_path / f"{algo}_tiny.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_smoke_runs_end_to_end(tmp_path, algo):
    """A tiny budget through `train`: model, metadata and logs are written and the policy loads
    with the shipped config's history (the network reads the kept frames, the state holds all)."""
    from training.policy import history_frames

    metadata = train(algo, tiny_config(tmp_path, algo), 3, tmp_path, timesteps=600, progress=False)
    assert (tmp_path / "final_model.zip").is_file() and (tmp_path / "progress.csv").is_file()
    config = load_config(CONFIGS / f"{algo}.yaml", algo)
    held, kept = history_frames(config["frame_stack"], config["frame_tail"])
    assert metadata["seed"] == 3 and metadata["frame_stack"] == config["frame_stack"]
    assert metadata["frame_tail"] == config["frame_tail"] and metadata["error_integral"] == config["error_integral"]
    assert metadata["control_dt_s"] == 0.01  # the env's control period (100 Hz), which an error integral's gain reads
    assert json.loads((tmp_path / "metadata.json").read_text())["algo"] == algo
    policy = SB3Policy.load(tmp_path / "final_model.zip")
    inputs = held if kept is None else kept.size
    width = 4 + (config["error_integral"] is not None)  # a frame: the observation [and its error integral]
    assert policy.frame_width == width and policy.model.observation_space.shape == (width * inputs,)
    action, state = policy.predict(np.zeros((2, 4), dtype=np.float32))
    assert action.shape == (2, 1) and state.shape == (2, width * held)


@pytest.mark.parametrize(
    ("algo", "tiny", "steps"),
    [
        ("trpo", {"n_steps": 16, "batch_size": 64, "n_critic_updates": 1, "cg_max_steps": 3}, 768),  # 2 rollouts of 16 x 24
        ("tqc", TINY["tqc"], 400),
    ],
)
def test_a_candidate_algorithms_run_trains_and_its_policy_acts_as_sb3s(tmp_path, algo, tiny, steps):
    """Protects TRPO and TQC (sb3-contrib; variants/trpo.yaml, variants/tqc.yaml): ``train``
    rounds an on-policy total up to whole rollouts as PPO's, the run loads through
    ``SB3Policy.load`` (algorithms.algorithm_class), and its deterministic action in
    the row-exact form (``batch_invariant`` reads TQC's actor as SAC's), is SB3's; with no
    shipped config of its own, the default config is refused with its variant's path."""
    import yaml

    document = yaml.safe_load((CONFIGS / "variants" / f"{algo}.yaml").read_text())
    block = document["FlexLaunch-v2"]
    block["hyperparams"].update(tiny)
    block["envs_per_scenario"] = 1
    path = tmp_path / f"{algo}_tiny.yaml"
    path.write_text(yaml.safe_dump(document))
    metadata = train(algo, path, 2, tmp_path, timesteps=400, progress=False)
    assert metadata["algo"] == algo and metadata["timesteps"] == steps
    policy = SB3Policy.load(tmp_path / "final_model.zip")
    assert type(policy.model).__name__ == algo.upper() and policy.name == f"RL ({algo.upper()})"
    observation = np.random.default_rng(6).normal(scale=0.02, size=(6, 4)).astype(np.float32)
    exact = policy.batch_invariant()  # its own float32 layers, read from the model's actor
    _, state = exact.predict(observation)
    action, state = exact.predict(observation * 3, state)
    expected, _ = policy.model.predict(state[:, policy._columns], deterministic=True)
    np.testing.assert_allclose(action, expected, atol=1e-6)
    with pytest.raises(ValueError, match=f"{algo} ships no config.*variants/{algo}.yaml"):
        shipped_config(algo)  # tried, not shipped: the default config is refused with the variant's path


def test_the_cli_reads_the_algorithms_without_loading_training():
    """The CLI reads --algo's choices from training.algorithms at import: that module must stay
    light (no torch, SB3, sb3-contrib, yaml or numba, nor the training code) for every command."""
    import subprocess
    import sys

    heavy = ("torch", "stable_baselines3", "sb3_contrib", "yaml", "numba", "training.train", "training.policy")
    probe = f"import sys, flexlaunch_env.tools.cli; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip() == "[]"


def test_a_gsde_run_trains_and_its_policy_acts_as_sb3s(tmp_path):
    """Protects the gSDE variant (variants/ppo_integral_gsde.yaml; SB3's use_sde): it trains
    through ``train``, and its loaded policy's deterministic action, in both of SB3Policy's forms,
    is SB3's (the state-dependent noise's mean is the action net's output, as without gSDE)."""
    import yaml

    document = yaml.safe_load((CONFIGS / "variants" / "ppo_integral_gsde.yaml").read_text())
    block = document["FlexLaunch-v2"]
    assert block["hyperparams"]["use_sde"] is True
    block["hyperparams"].update(TINY["ppo"])
    block["envs_per_scenario"] = 1
    path = tmp_path / "gsde_tiny.yaml"
    path.write_text(yaml.safe_dump(document))
    train("ppo", path, 1, tmp_path, timesteps=400, progress=False)
    policy = SB3Policy.load(tmp_path / "final_model.zip")
    assert type(policy.model.policy.action_dist).__name__ == "StateDependentNoiseDistribution"
    observation = np.random.default_rng(5).normal(scale=0.02, size=(6, 4)).astype(np.float32)
    for form in (policy, policy.batch_invariant()):
        _, state = form.predict(observation)
        action, state = form.predict(observation * 3, state)
        expected, _ = policy.model.predict(state[:, policy._columns], deterministic=True)
        np.testing.assert_allclose(action, expected, atol=1e-6)


def test_the_policy_wrapper_stacks_frames_as_vecframestack():
    """Protects SB3Policy.predict's frame stack: the history it feeds the network equals SB3's
    VecFrameStack's (StackedObservations), new episodes (zeros before their first frame) included."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

    n_envs, n_stack, width = 3, 5, 4
    stacker = StackedObservations(n_envs, n_stack, gym.spaces.Box(-np.inf, np.inf, (width,), np.float32))
    policy = SB3Policy(None, n_stack, np.ones(width), "stack only")
    policy._layers = [(np.zeros((n_stack * width, 1), np.float32), np.zeros(1, np.float32), "clip")]
    rng = np.random.default_rng(0)
    observation = rng.normal(size=(n_envs, width)).astype(np.float32)
    expected = stacker.reset(observation)
    _, state = policy.predict(observation)
    np.testing.assert_array_equal(state, expected)
    for _ in range(12):
        observation = rng.normal(size=(n_envs, width)).astype(np.float32)
        starts = rng.random(n_envs) < 0.3
        infos = [{"terminal_observation": observation[i]} if starts[i] else {} for i in range(n_envs)]
        expected, _ = stacker.update(observation, starts, infos)
        _, state = policy.predict(observation, state, starts)
        np.testing.assert_array_equal(state, expected)


def test_history_frames_keeps_the_recent_frames_and_a_decimated_tail():
    """Protects ``policy.history_frames``: without a tail every held frame is read; with one, the
    newest ``frame_stack`` frames and ``frames`` older ones ``every`` steps apart (lags 0-1, 3, 5
    for 2 + 2 x 2), in VecFrameStack's oldest-first layout; bad tails are refused by name."""
    from training.policy import history_columns, history_frames

    assert history_frames(16) == (16, None)
    held, kept = history_frames(2, {"frames": 2, "every": 2})
    assert held == 6 and kept is not None and kept.tolist() == [0, 2, 4, 5]  # lags 5, 3, 1, 0
    held, kept = history_frames(16, {"frames": 8, "every": 4})
    assert held == 48 and kept is not None and kept.tolist() == [*range(0, 32, 4), *range(32, 48)]
    assert history_columns(np.array([0, 2]), 3).tolist() == [0, 1, 2, 6, 7, 8]
    for bad, message in (
        ({"frames": 2}, "exactly the keys"),
        ({"frames": 0, "every": 2}, r"frame_tail.frames must be an integer >= 1, got 0"),
        ({"frames": 2, "every": 1}, r"frame_tail.every must be an integer >= 2, got 1"),
        ({"frames": 2, "every": 2.5}, r"frame_tail.every must be an integer >= 2, got 2.5"),
    ):
        with pytest.raises(ValueError, match=message):
            history_frames(4, bad)
    with pytest.raises(ValueError, match="frame_stack must be a positive integer, got 0"):
        history_frames(0)


def test_the_frame_tail_reads_the_same_frames_in_training_and_in_the_wrapper():
    """Protects the frame tail end to end: training's env (build_env with ``frame_tail``) gives
    the network exactly the kept columns of the full VecFrameStack history, terminal
    observations included, and SB3Policy.predict, fed the raw observations and episode starts,
    gives its network those same inputs (a new episode's zeros too)."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv
    from training.policy import history_columns, history_frames
    from training.train import OBSERVATION_SCALE, build_env

    tail, stack, seed = {"frames": 2, "every": 3}, 2, 4
    held, kept = history_frames(stack, tail)
    columns = history_columns(kept, 4)
    assert columns is not None
    mixture = [{"preset": "fig15", "episode_length_s": 0.3}, {"preset": "fig8", "episode_length_s": 0.2}]
    tailed, full = (build_env(mixture, 1, n, seed, frame_tail=t) for n, t in ((stack, tail), (held, None)))
    raw = FlexLaunchSB3VecEnv.mixture(mixture, 1, seed=seed)
    raw.seed(seed)
    assert tailed.observation_space.shape == (4 * (stack + 2),)
    policy = SB3Policy(None, stack, OBSERVATION_SCALE, "tail only", frame_tail=tail)
    read: list[np.ndarray] = []
    policy._layers = []  # the deterministic numpy path; its input recorded below
    policy._numpy_action = lambda inputs: (read.append(inputs.copy()), np.zeros((inputs.shape[0], 1)))[1]
    observation, whole = tailed.reset(), full.reset()
    np.testing.assert_array_equal(observation, whole[:, columns])
    _, state = policy.predict(raw.reset())
    np.testing.assert_allclose(read[-1], observation, rtol=1e-6)
    ended = 0
    for step in range(35):
        action = np.full((2, 1), 0.1 * np.sin(step), dtype=np.float32)
        observation, _, done, infos = tailed.step(action)
        whole, _, done_full, infos_full = full.step(action)
        raw_observation, _, done_raw, _ = raw.step(action)
        np.testing.assert_array_equal(done, done_full)
        np.testing.assert_array_equal(done, done_raw)
        np.testing.assert_array_equal(observation, whole[:, columns])
        _, state = policy.predict(raw_observation, state, done)
        np.testing.assert_allclose(read[-1], observation, rtol=1e-6)
        for info, info_full in zip(infos, infos_full, strict=True):
            if "terminal_observation" in info:
                np.testing.assert_array_equal(info["terminal_observation"], info_full["terminal_observation"][columns])
                ended += 1
    assert ended >= 2 and state.shape == (2, 4 * held)


def test_the_error_integral_is_the_clipped_sum_of_errors_in_training_and_in_the_wrapper():
    """Protects the error integral end to end: training's env (build_env with ``integral``)
    appends z_k = clip(z_(k-1) + e_k dt / T, -L, L) to each frame, restarted from 0 with each
    episode (terminal observations carry the ended episode's z), and SB3Policy.predict, fed the
    raw observations and episode starts, gives its network those same inputs bit for bit."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv
    from training.policy import history_frames
    from training.train import OBSERVATION_SCALE, build_env

    spec, tail, stack, seed = {"time_s": 0.05, "limit": 1.5}, {"frames": 2, "every": 3}, 2, 4
    held, _ = history_frames(stack, tail)
    mixture = [{"preset": "fig15", "episode_length_s": 0.3}, {"preset": "fig8", "episode_length_s": 0.2}]
    env = build_env(mixture, 1, stack, seed, frame_tail=tail, integral=spec)
    raw = FlexLaunchSB3VecEnv.mixture(mixture, 1, seed=seed)
    raw.seed(seed)
    width = 5
    assert env.observation_space.shape == (width * (stack + 2),)
    frames = env.venv.venv  # below VecFrameStack (whose bounds are np.repeat-ordered, not frame by frame)
    assert frames.observation_space.shape == (width,) and frames.observation_space.high[-1] == 1.5  # z's bound: the clip
    policy = SB3Policy(None, stack, OBSERVATION_SCALE, "integral", frame_tail=tail, error_integral=spec, dt_s=0.01)
    read: list[np.ndarray] = []
    policy._layers = []
    policy._numpy_action = lambda inputs: (read.append(inputs.copy()), np.zeros((inputs.shape[0], 1)))[1]
    observation, raw_observation = env.reset(), raw.reset()
    _, state = policy.predict(raw_observation)
    np.testing.assert_array_equal(read[-1], observation)
    gain = np.float32(0.01 / 0.05)
    z = np.clip(raw_observation[:, 0] / OBSERVATION_SCALE[0] * gain, -1.5, 1.5)
    np.testing.assert_allclose(observation[:, -1], z, rtol=1e-6)
    clipped = ended = 0
    for step in range(35):
        action = np.full((2, 1), 0.8 * np.sin(step / 3), dtype=np.float32)
        observation, _, done, infos = env.step(action)
        raw_observation, _, done_raw, _ = raw.step(action)
        np.testing.assert_array_equal(done, done_raw)
        _, state = policy.predict(raw_observation, state, done)
        np.testing.assert_array_equal(read[-1], observation)
        error = raw_observation[:, 0] / OBSERVATION_SCALE[0]
        for index, info in enumerate(infos):
            if "terminal_observation" in info:
                last = info["terminal_observation"]
                expected_last = np.clip(z[index] + last[-width] * gain, -1.5, 1.5)  # the ended episode's sum
                np.testing.assert_allclose(last[-1], expected_last, rtol=1e-5, atol=1e-7)
                ended += 1
        z = np.clip(np.where(done, 0.0, z) + error * gain, -1.5, 1.5)
        np.testing.assert_allclose(observation[:, -1], z, rtol=1e-5, atol=1e-7)
        clipped += int(np.sum(np.abs(z) == 1.5))
    assert ended >= 2 and clipped > 0 and state.shape == (2, width * held)
    for bad, message in (
        ({"time_s": 1.0}, "exactly the keys"),
        ({"time_s": 0.0, "limit": 1.0}, r"error_integral.time_s must be a finite number > 0, got 0.0"),
        ({"time_s": 1.0, "limit": float("inf")}, r"error_integral.limit must be a finite number > 0, got inf"),
    ):
        with pytest.raises(ValueError, match=message):
            SB3Policy(None, 1, OBSERVATION_SCALE, "bad", error_integral=bad, dt_s=0.01)
    with pytest.raises(ValueError, match=r"the error integral needs the control period dt_s \(> 0 s; metadata control_dt_s\)"):
        SB3Policy(None, 1, OBSERVATION_SCALE, "no dt", error_integral=spec)
    with pytest.raises(ValueError, match=r"error_integral.time_s = 0.001 s must be at least the control period 0.01 s"):
        SB3Policy(None, 1, OBSERVATION_SCALE, "fast", error_integral={"time_s": 0.001, "limit": 1.0}, dt_s=0.01)
    slower = SB3Policy(None, 1, OBSERVATION_SCALE, "50 Hz", error_integral=spec, dt_s=0.02)
    with pytest.raises(ValueError, match=r"50 Hz integrates its error at dt = 0.02 s; this env steps at 0.01 s"):
        slower.for_env(raw)
    assert policy.for_env(raw) is policy


def test_dense_rows_is_the_product_and_does_not_depend_on_the_batch():
    """Protects training.policy._dense_rows (the benchmark's policy layers): rows @ W + b to
    float32 round-off, and each row bit for bit the same alone and in batches of any size."""
    from training.policy import _dense_rows

    rng = np.random.default_rng(1)
    rows = rng.normal(size=(33, 192)).astype(np.float32)
    weights = rng.normal(size=(192, 64)).astype(np.float32)
    bias = rng.normal(size=64).astype(np.float32)
    out = _dense_rows(rows, weights, bias)
    np.testing.assert_allclose(out, rows.astype(np.float64) @ weights + bias, rtol=1e-4, atol=1e-4)
    for start, stop in ((0, 1), (5, 6), (3, 20), (32, 33)):
        np.testing.assert_array_equal(_dense_rows(rows[start:stop], weights, bias), out[start:stop])
    with pytest.raises(ValueError, match="disagree in m or k"):  # not a read past the weights' end
        _dense_rows(rows[:, :64], weights, bias)
    policy = SB3Policy(None, 48, np.ones(4), "stack only")
    with pytest.raises(ValueError, match=r"this policy holds 48 frames of 4: give \(2, 192\)"):
        policy.predict(np.zeros((2, 4), np.float32), np.zeros((2, 64), np.float32))  # a 16-frame state


def test_same_seed_same_training(tmp_path):
    """Two PPO runs with one seed give identical parameters (SB3's determinism on CPU)."""
    import torch

    config = tiny_config(tmp_path, "ppo")
    first = train("ppo", config, 5, tmp_path / "a", timesteps=400, progress=False)
    second = train("ppo", config, 5, tmp_path / "b", timesteps=400, progress=False)
    assert first["timesteps"] == second["timesteps"]
    from stable_baselines3 import PPO

    a = PPO.load(tmp_path / "a" / "final_model.zip").policy.state_dict()
    b = PPO.load(tmp_path / "b" / "final_model.zip").policy.state_dict()
    assert all(torch.equal(a[key], b[key]) for key in a)


def test_config_validation(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("FlexLaunch-v2:\n  algo: ppo\n  n_timestep: 5\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['n_timestep'\]"):
        load_config(bad, "ppo")
    with pytest.raises(ValueError, match="is a 'ppo' config, not 'sac'"):
        load_config(CONFIGS / "ppo.yaml", "sac")
    with pytest.raises(ValueError, match="algo = 'dqn'"):
        load_config(CONFIGS / "ppo.yaml", "dqn")
    tail = tmp_path / "tail.yaml"
    tail.write_text((CONFIGS / "ppo.yaml").read_text() + "  frame_tail: {frames: 8, every: 1}\n")
    with pytest.raises(ValueError, match=r"tail.yaml: frame_tail.every must be an integer >= 2, got 1"):
        load_config(tail, "ppo")
    assert load_config(CONFIGS / "variants" / "ppo_stack48.yaml", "ppo")["frame_tail"] is None  # no key: no tail


def test_shipped_policy_flies_the_paper_step():
    """The shipped policy (the run of five the validation rule ships, FlexLaunch-v2, 60 s episodes)
    holds the paper's 2 deg step with gyros and spring-mass sloshing, no turbulence, for 10 s
    (measured: within 0.177 deg over the last 3 s, still closing, 0.034 over the last 10 of 60 s;
    the previous config's seed 1 0.117, then 0.112; with the 0.48 s tail 0.130, closing to 0.033;
    the frame tail without the integral 0.31, growing to 0.42 by 60 s; 48 frames 0.36; 16 frames
    0.06), and each env of a batch gets the action it would get alone, to float32 round-off (its
    history is per env)."""
    from flexlaunch_env.env import FlexLaunchVectorEnv

    policy = SB3Policy.load(SHIPPED_POLICY)
    env = FlexLaunchVectorEnv(num_envs=2, preset="fig15_calm")
    observation, _ = env.reset(seed=0)
    state, start, theta_deg = None, np.ones(2, dtype=bool), []
    for _ in range(env.core.config.max_steps):
        previous = state
        action, state = policy.predict(observation, state, start)
        alone, _ = policy.predict(observation[:1], None if previous is None else previous[:1], start[:1])
        np.testing.assert_allclose(action[:1], alone, atol=1e-6)  # torch's batched float32 round-off
        start[:] = False
        observation, _, terminated, _, info = env.step(action)
        assert not terminated.any()
        theta_deg.append(np.degrees(info["theta_rad"]))
    assert np.max(np.abs(np.array(theta_deg[-300:]) - 2.0)) < 0.19


def test_settled_errors_measure_the_limit_cycle_on_calm_train_cases():
    """Protects ``select.settled_errors``, the validation report that sees a limit cycle (the
    validation mean cannot): one flight per calm plant of the train split's matrix, and on the gyro
    + spring-mass plant the shipped policy's largest error at any step of the last 3 of 10 s is
    the 0.177 deg that test_shipped_policy_flies_the_paper_step measures step by step on fig15_calm
    (the same plant and step; 0.034 deg over the last 10 of 60 s). ``settled_motion``
    gives the same errors and names the cycle's frequency and actuator moment."""
    from flexlaunch_env.sim.scenarios import matrix_cases
    from training.select import settled_errors, settled_motion

    errors = settled_errors(SHIPPED_POLICY.parent, horizon_s=10.0, last_s=3.0)
    assert list(errors) == [name for name, options in matrix_cases().items() if options["turbulence"] == "none"]
    assert errors["flexible+slosh(spring-mass)/gyro@21.5m/none"] == pytest.approx(0.177, abs=0.003)
    # the motion report: the same errors, and the cycle the shipped policy holds on the paper's
    # sloshing with gyros (0.67 Hz at this window's 1/3 Hz resolution; 0.9 kN m RMS)
    motion = settled_motion(SHIPPED_POLICY.parent, horizon_s=10.0, last_s=3.0)
    assert {name: item.error_deg for name, item in motion.items()} == errors
    cycling = motion["flexible+slosh(paper)/gyro@21.5m/none"]
    assert 0.5 <= cycling.cycle_hz <= 1.0 and cycling.moment_rms_kn_m == pytest.approx(0.905, abs=0.005)
    assert cycling.describe() == "1.26 deg, 0.67 Hz, 0.9 kN m"
    assert motion["rigid/ideal/none"].describe() == "0.149 deg"
    with pytest.raises(ValueError, match=r"last_s = 12 s must lie in \(0, horizon_s = 10\] s"):
        settled_errors(SHIPPED_POLICY.parent, horizon_s=10.0, last_s=12.0)


def test_shipped_policy_holds_a_small_command_without_chatter():
    """Protects the fix of the previous config's 50 Hz chatter: its shipped seed's action
    alternated sign every step at a 0 or 0.5 deg command (lag-1 autocorrelation -0.97 to -1.00,
    2.4 kN m RMS of actuator moment through the servo), which its 2 deg settled report could not
    see. The shipped policy, at a 0 deg command on the default plant without turbulence, moves
    its action by under 0.02 of full scale a step (measured 0.004) and keeps it correlated from
    step to step (measured 0.99); on a 0.5 deg step it is still (actuator-moment RMS below
    ``CYCLE_MOMENT_KN_M`` over the last 10 of 60 s) on seven of the eight calm train plants,
    all but the paper's sloshing with gyros, where it cycles (measured: 1.4 deg, 0.4 Hz, 0.96 kN m)."""
    import gymnasium as gym

    from training.select import CYCLE_MOMENT_KN_M, settled_motion

    policy = SB3Policy.load(SHIPPED_POLICY)
    env = gym.make("FlexLaunch-v2", turbulence="none", pitch_command_deg=0.0, episode_length_s=20.0)
    observation, _ = env.reset(seed=0)
    state, actions = None, []
    for _ in range(2000):
        action, state = policy.predict(observation, state)
        observation, _, terminated, _, _ = env.step(action)
        actions.append(float(action[0]))
        assert not terminated
    settled = np.array(actions[1000:])
    assert np.mean(np.abs(np.diff(settled))) < 0.02
    assert np.corrcoef(settled[1:], settled[:-1])[0, 1] > 0.5
    motion = settled_motion(SHIPPED_POLICY.parent, step_deg=0.5)
    moving = {name for name, item in motion.items() if not item.moment_rms_kn_m < CYCLE_MOMENT_KN_M}
    assert moving == {"flexible+slosh(paper)/gyro@21.5m/none"}


def test_the_dominant_frequency_is_the_periodogram_peak():
    """Protects ``select.dominant_frequency_hz`` and ``SettledMotion.describe``, which name a
    settled loop's limit cycle: a 2.4 Hz sine on an offset, sampled at 10 Hz for 10 s, reads
    2.4 Hz (not the offset's 0 Hz, not its smaller harmonic at 4.8 Hz or a smaller 0.9 Hz sine);
    a 0.9 Hz sine on a ramp (a loop still closing) reads 0.9 Hz, not the ramp's lowest bin; a
    straight line or a sample that is not finite names none; too few samples are refused. A
    cycle is named from 0.25 kN m of actuator-moment RMS up, never from a nan."""
    from training.select import CYCLE_MOMENT_KN_M, SettledMotion, dominant_frequency_hz

    time_s = np.arange(100) * 0.1
    cycle = 0.2 * np.sin(2 * np.pi * 2.4 * time_s) + 0.05 * np.sin(2 * np.pi * 4.8 * time_s)
    samples = 0.3 + cycle + 0.05 * np.sin(2 * np.pi * 0.9 * time_s)
    assert dominant_frequency_hz(samples, 0.1) == pytest.approx(2.4)
    closing = 0.05 * time_s + 0.02 * np.sin(2 * np.pi * 0.9 * time_s)
    assert dominant_frequency_hz(closing, 0.1) == pytest.approx(0.9)
    assert math.isnan(dominant_frequency_hz(0.3 + 0.05 * time_s, 0.1))
    assert math.isnan(dominant_frequency_hz(np.where(time_s > 5.0, math.nan, samples), 0.1))
    with pytest.raises(ValueError, match="at least 4 samples in one row"):
        dominant_frequency_hz(samples[:3], 0.1)
    assert SettledMotion(math.inf, math.nan, math.nan).describe() == "failed"
    assert CYCLE_MOMENT_KN_M == 0.25
    assert SettledMotion(0.1, 0.9, 0.249).describe() == "0.1 deg"
    assert SettledMotion(0.1, 0.9, 0.25).describe() == "0.1 deg, 0.9 Hz, 0.25 kN m"
    assert SettledMotion(0.1, math.nan, 0.5).describe() == "0.1 deg, 0.5 kN m"
    assert SettledMotion(0.1, 0.9, math.nan).describe() == "0.1 deg"


def test_the_precision_rule_between_configs():
    """Protects ``select.precise_plants`` and ``choose_config`` (the rule between configs fixed
    before the frame-tail runs): the median over seeds decides a plant, a failure is imprecise;
    a config far behind on the validation mean cannot ship by precision, one within the slack
    can, and among equally precise configs the lower mean ships."""
    from training.select import choose_config, precise_plants

    seeds = [{"a": 0.05, "b": 0.3, "c": math.inf}, {"a": 0.2, "b": 0.1, "c": 0.01}, {"a": 0.1, "b": 0.4, "c": 0.02}]
    assert precise_plants(seeds) == 2  # a: median 0.1; b: 0.3; c: 0.02 (one seed failed)
    assert precise_plants(seeds, precision_deg=0.05) == 1
    with pytest.raises(ValueError, match="different plants"):
        precise_plants([{"a": 0.1}, {"b": 0.1}])
    assert precise_plants([{"d": math.inf}, {"d": math.inf}, {"d": 0.01}]) == 0  # failures are not dropped
    assert precise_plants([{"e": 0.15}, {"e": 0.15}, {"e": 0.2}]) == 1  # at the bound counts (PD's 0.1499)
    assert choose_config({"stack48": (200.0, 0), "edge": (220.0, 1)}) == "edge"  # exactly 10 % behind stays in
    # the 16- and 48-frame PPO configs as measured (training/runs/README.md): 48 frames ships
    assert choose_config({"stack16": (326.0, 6), "stack48": (222.0, 0)}) == "stack48"
    assert choose_config({"stack48": (222.0, 0), "tail": (240.0, 3)}) == "tail"  # within 10 %, more precise
    assert choose_config({"stack48": (222.0, 0), "tail": (250.0, 8)}) == "stack48"  # 12.6 % behind
    assert choose_config({"x": (230.0, 4), "y": (225.0, 4)}) == "y"
    with pytest.raises(ValueError, match="no configs"):
        choose_config({})
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match="mean scores must be numbers >= 0"):
            choose_config({"a": (bad, 0), "b": (200.0, 1)})


def test_the_still_plant_rule_between_configs():
    """Protects ``select.still_plants`` and ``choose_config`` with two counts (the rule for the
    chatter variants, fixed before their runs): a plant is still where the median over seeds of
    the settled actuator-moment RMS is below the cycle level, a failed seed's nan counts as the
    largest moment, and the first count outranks the second within the mean's slack only."""
    from training.select import CYCLE_MOMENT_KN_M, choose_config, still_plants

    seeds = [{"a": 0.1, "b": 2.4, "c": math.nan}, {"a": 0.3, "b": 0.05, "c": 0.01}, {"a": 0.2, "b": 2.5, "c": 0.02}]
    assert still_plants(seeds) == 2  # a: median 0.2; b: 2.4; c: 0.02 (one seed failed)
    assert still_plants(seeds, limit_kn_m=0.15) == 1
    assert still_plants([{"d": CYCLE_MOMENT_KN_M}] * 3) == 0  # at the level: a cycle, as describe names it
    assert still_plants([{"e": math.nan}, {"e": math.nan}, {"e": 0.01}]) == 0  # failures are not dropped
    with pytest.raises(ValueError, match="different plants"):
        still_plants([{"a": 0.1}, {"b": 0.1}])
    with pytest.raises(ValueError, match="no seeds"):
        still_plants([])
    # (mean, still plants, precise plants): stillness first, precision breaks its ties
    assert choose_config({"shipped": (198.0, 3, 7), "smooth": (215.0, 6, 4)}) == "smooth"
    assert choose_config({"shipped": (198.0, 3, 7), "smooth": (215.0, 3, 4)}) == "shipped"
    assert choose_config({"shipped": (198.0, 3, 7), "smooth": (220.0, 8, 8)}) == "shipped"  # 11 % behind
    assert choose_config({"shipped": (198.0, 3, 7), "smooth": (190.0, 3, 7)}) == "smooth"  # ties: the lower mean
    with pytest.raises(ValueError, match="the same counts"):
        choose_config({"a": (200.0, 1), "b": (200.0, 1, 2)})
    with pytest.raises(ValueError, match="the same counts"):
        choose_config({"a": (200.0,)})
    assert choose_config({"a": (200.0, np.int64(3), 1), "b": (205.0, 2, 1)}) == "a"  # numpy counts are counts
    for bad in ({"a": (200.0, -1, 0)}, {"a": (200.0, 1.5, 0)}, {"a": (200.0, True, 0)}):
        with pytest.raises(ValueError, match="integers >= 0"):
            choose_config(bad)
    with pytest.raises(ValueError, match="mean scores must be numbers"):
        choose_config({"a": (None, 1, 0)})
    with pytest.raises(ValueError, match="the slack must be a fraction >= 0"):
        choose_config({"a": (200.0, 1, 0)}, slack=math.nan)


def test_the_settled_check_flies_the_step_it_is_given():
    """Protects ``check_settled_step`` and the ``step_deg`` of ``controller_settled_motion``: a
    step inside training's random steps is flown as given (a PD's settled error grows with the
    step: its static error is proportional), one outside them or not a number is refused."""
    from baselines.pd import PDController
    from training.select import check_settled_step, controller_settled_motion

    for bad in (6.5, -7.0, math.nan, math.inf, True, "1"):
        with pytest.raises(ValueError, match=r"must be a number in \[-6, 6\] deg"):
            check_settled_step(bad)
    assert check_settled_step(-6) == -6.0
    small = controller_settled_motion(PDController(), horizon_s=10.0, last_s=2.0, step_deg=0.5)
    paper = controller_settled_motion(PDController(), horizon_s=10.0, last_s=2.0)
    rigid = next(name for name in paper if name.startswith("rigid/ideal"))
    assert small[rigid].error_deg == pytest.approx(paper[rigid].error_deg / 4.0, rel=0.05)  # 0.5 of 2 deg


def test_benchmark_quick_writes_outputs(tmp_path):
    out = tmp_path / "bench"
    assert main(["benchmark", "--quick", "--out", str(out)]) == 0
    results = json.loads((out / "benchmark.json").read_text())
    assert len(results["scenarios"]) == 5 and results["horizon_s"] == 60.0
    controllers = set(next(iter(results["scenarios"].values())))
    assert any(name.startswith("RL") for name in controllers) and any(name.startswith("LQG") for name in controllers)
    assert len(controllers) == 4
    for summary in results["controllers"].values():  # the fields issue #14 names, per controller
        assert {"observes", "horizon_s", "test"} <= set(summary)
        assert {"success_rate", "success_ci95", "score"} <= set(summary["test"]) and "iqm" in summary["test"]["score"]
    for name in ("benchmark.md", "fig08.png", "fig13.png", "fig16.png", "aggregates.png", "success_test.png", "score_test.png"):
        assert (out / name).is_file(), name


@pytest.mark.parametrize(
    "algo, smoothness",
    [("ppo", None), ("ppo", {"temporal": 1.0, "spatial": 0.5, "sigma": 0.05}), ("sac", None), ("tqc", None)],
)
def test_an_interrupted_run_resumes_from_its_checkpoint(tmp_path, algo, smoothness):
    """A run stopped after its first checkpoint continues to the full budget with --resume: the
    step count carries on, the first part's log is kept, the validation history and the reward
    scale's running statistics carry over; a CAPS run (smoothness) resumes as CAPS."""
    import yaml

    path = tiny_config(tmp_path, algo)
    document = yaml.safe_load(path.read_text())
    document["FlexLaunch-v2"].update(
        checkpoint_freq_steps=200, eval_freq_steps=200, dispersion=0.0, normalize_reward=True, smoothness=smoothness
    )
    path.write_text(yaml.safe_dump(document))
    out = tmp_path / "run"
    train(algo, path, 5, out, timesteps=250, progress=False)  # as if stopped after the first part
    with pytest.raises(ValueError, match="nothing to resume"):
        train(algo, path, 5, tmp_path / "empty", timesteps=500, progress=False, resume=True)
    if algo in REPLAY:  # an off-policy run without its checkpoint's whole buffer is refused, and left as it was
        (buffer,) = (out / "checkpoints").glob("rl_model_replay_buffer_*_steps.pkl")
        whole = buffer.read_bytes()

        def folder() -> list[tuple[str, bytes]]:
            return sorted((str(path.relative_to(out)), path.read_bytes()) for path in out.rglob("*") if path.is_file())

        for state, damage in (("missing", buffer.unlink), ("truncated", lambda: buffer.write_bytes(whole[: len(whole) // 2]))):
            damage()
            before = folder()
            with pytest.raises(ValueError, match=rf"cannot resume .*replay buffer at the checkpoint\) is {state}"):
                train(algo, path, 5, out, timesteps=500, progress=False, resume=True)
            assert folder() == before  # nothing renamed, written or removed
        buffer.write_bytes(whole)
    metadata = train(algo, path, 5, out, timesteps=500, progress=False, resume=True)
    assert metadata["resumed_from_steps"] is not None and metadata["resumed_from_steps"] > 0
    assert list(out.glob("progress_until_*.csv")) and (out / "progress.csv").is_file()
    from training.train import latest_checkpoint

    newest = latest_checkpoint(out)
    assert newest is not None and newest[1] > metadata["resumed_from_steps"]
    final = algorithm_class(algo).load(out / "final_model.zip", device="cpu")
    assert final.num_timesteps >= 500  # the full budget, counted across both parts
    assert getattr(final, "smoothness", None) == smoothness and metadata["smoothness"] == smoothness
    timesteps = np.load(out / "evaluations.npz")["timesteps"]
    assert timesteps.min() <= metadata["resumed_from_steps"] < timesteps.max()
    if algo in REPLAY:  # the newest checkpoint's replay buffer alone is kept (each is pickled whole)
        buffers = list((out / "checkpoints").glob("rl_model_replay_buffer_*_steps.pkl"))
        assert [path.name for path in buffers] == [f"rl_model_replay_buffer_{newest[1]}_steps.pkl"]
        assert len(list((out / "checkpoints").glob("rl_model_*[0-9]_steps.zip"))) > 1  # every model checkpoint stays
    from stable_baselines3.common.vec_env import VecNormalize

    scaling = out / "checkpoints" / f"rl_model_vecnormalize_{newest[1]}_steps.pkl"
    with scaling.open("rb") as file:
        import pickle

        statistics = pickle.load(file)
    assert isinstance(statistics, VecNormalize) and not statistics.norm_obs
    # counted across both parts (a fresh scale would hold only the steps since the resume; it starts at 1e-4)
    assert statistics.ret_rms.count == pytest.approx(newest[1], abs=1)
    # another error integral reads the same observation space (time_s does not show in it): refused by name
    original_integral = document["FlexLaunch-v2"].get("error_integral")
    document["FlexLaunch-v2"]["error_integral"] = {"time_s": 4.0, "limit": 3.0}
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ValueError, match=r"was trained reading .*'error_integral'.*resume it under its own config"):
        train(algo, path, 5, out, timesteps=600, progress=False, resume=True)
    # nor under other training weights, which the observations cannot show
    document["FlexLaunch-v2"]["error_integral"] = original_integral
    trained_on = document["FlexLaunch-v2"].get("training_reward_weights")  # PPO's {rate: 1.0}, SAC's none
    document["FlexLaunch-v2"]["training_reward_weights"] = {"rate": 2.5}
    path.write_text(yaml.safe_dump(document))
    refusal = rf"was trained reading .*'training_reward_weights': {re.escape(repr(trained_on))}.*2\.5"
    with pytest.raises(ValueError, match=refusal):
        train(algo, path, 5, out, timesteps=600, progress=False, resume=True)
    # a record from before the trained-on keys holds the history alone: those go unchecked
    record = out / "checkpoints" / "history.json"
    history = {key: value for key, value in json.loads(record.read_text()).items() if key not in TRAINED_ON_KEYS}
    record.write_text(json.dumps(history))
    assert train(algo, path, 5, out, timesteps=700, progress=False, resume=True)["training_reward_weights"] == {"rate": 2.5}
    assert json.loads(record.read_text())["training_reward_weights"] == {"rate": 2.5}  # completed: checked from now on
    assert TRAINED_ON_KEYS == ("reward", "normalize_reward", "smoothness", "training_reward_weights")


@pytest.mark.parametrize("value", ["0", "-5"])
def test_a_non_positive_budget_is_refused(tmp_path, capsys, value):
    """Protects `flexlaunch train --timesteps`: 0 or a negative budget is an error (exit 2), not a
    silent run of nothing."""
    assert main(["train", "--algo", "ppo", "--timesteps", value, "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    assert f"--timesteps must be a positive integer, got {value}" in capsys.readouterr().err


def test_the_shipped_config_is_the_default_from_any_folder(tmp_path, monkeypatch, capsys):
    """Protects `flexlaunch train` without --config, run outside the repository: the shipped
    config of the algorithm is used, PPO's budget is rounded up to whole rollouts and said so,
    and the closing line names only the files the run wrote."""
    from training.train import shipped_config

    monkeypatch.chdir(tmp_path)
    assert shipped_config("sac").is_file() and shipped_config("ppo").parent.name == "configs"
    config = tiny_config(tmp_path, "ppo")  # the shipped one at a test-sized rollout
    monkeypatch.setattr("training.train.shipped_config", lambda algo: config)
    assert main(["train", "--algo", "ppo", "--timesteps", "100", "--out", "run", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "n_steps x envs = 384 steps: 100 become 384" in out
    metadata = json.loads((tmp_path / "run" / "metadata.json").read_text())
    assert metadata["timesteps"] == 384  # 16 steps x 24 envs
    assert "final_model.zip" in out and "best_model.zip" not in out


def test_validation_return_is_minus_steps_times_the_benchmark_score():
    """An evaluation env's episode return as the EvalCallback reads it (VecMonitor's
    ``info["episode"]["r"]``, the "score" validation reward, reward scaling on) equals minus the
    steps times ``run_episodes``' score of the same seeded episode, for each case of a two-case
    mixture: one that diverges (each unflown step at c_fail) and one that flies to the end, under
    an action that changes every step (so the rate term's previous action counts)."""
    from baselines.benchmark import run_episodes
    from training.train import build_env

    class Wobble:
        """0.3 + 0.2 sin(step): the same sequence in both envs."""

        name = "wobble"

        def __init__(self) -> None:
            self.step = 0

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            action = np.full((len(observation), 1), 0.3 + 0.2 * np.sin(self.step), dtype=np.float32)
            self.step += 1
            return action, state

    seed, horizons_s = 7, (4.0, 0.5)  # the push diverges the first within 2 s; the second ends before it can
    cases = [{"preset": "fig15"}, {"preset": "fig8", "turbulence": "none", "pitch_command_deg": 0.5}]
    mixture = [{**case, "episode_length_s": horizon} for case, horizon in zip(cases, horizons_s, strict=True)]
    env = build_env(mixture, 1, 1, seed, evaluation=True, normalize_reward=True)
    env.seed(seed)
    env.reset()
    returns: dict[int, float] = {}
    driver = Wobble()
    for _ in range(round(max(horizons_s) / 0.01)):
        action, _ = driver.predict(np.zeros((2, 4)))
        _, _, done, infos = env.step(action)
        for row in np.nonzero(done)[0]:
            returns.setdefault(int(row), float(infos[row]["episode"]["r"]))
    assert sorted(returns) == [0, 1]
    ended = []
    for row, (case, horizon) in enumerate(zip(cases, horizons_s, strict=True)):  # sub-env i: seed + i, as run_episodes'
        batch = run_episodes(Wobble(), case, 1, seed + row, horizon_s=horizon, keep_trace=False, linear=False)
        assert returns[row] == pytest.approx(-round(horizon / 0.01) * float(batch.score[0]), rel=1e-5)
        ended.append(not np.isnan(batch.failure_time_s[0]))
    assert ended == [True, False]  # one diverged, one flew to its end


def test_training_rewards_never_pay_for_ending_an_episode():
    """Each training reward: a termination earns no more than flying on for ever at the worst flying
    reward (discounted), a larger cost gives a lower reward, and the bounded ones ("env",
    "tolerance") earn more than 0 on every flying step; unknown kinds are refused."""
    from training.train import TRAINING_REWARDS, build_env, shaped_reward

    gamma, worst = 0.995, np.array([900.0, 900.0, 900.0])
    cost = np.array([0.1, 16.0, 900.0])
    flying_reward, ending_reward = np.exp(-cost), np.exp(-cost) - 100.0  # the env's: penalty 100 on termination
    for kind in TRAINING_REWARDS:
        flying = shaped_reward(kind, flying_reward, cost, np.zeros(3, dtype=bool), gamma, worst)
        ending = shaped_reward(kind, ending_reward, cost, np.ones(3, dtype=bool), gamma, worst)
        assert np.all(np.diff(flying) < 0), kind
        forever = min(flying.min(), 0.0) / (1.0 - gamma)  # flying on at the worst reward, discounted
        assert np.all(ending <= forever * (1 - 1e-6)), kind  # float32 rewards
        if kind in ("env", "tolerance"):
            assert np.all(flying >= 0.0) and np.all(flying[:2] > 0.0), kind  # exp(-900) underflows to 0
    with pytest.raises(ValueError, match="reward = 'exp'"):
        build_env([{}], 1, 1, 0, reward="exp")


def test_config_reward_is_checked(tmp_path):
    """A config's ``reward`` must name a training reward."""
    import yaml

    document = yaml.safe_load((CONFIGS / "ppo.yaml").read_text())
    document["FlexLaunch-v2"]["reward"] = "cost_squared"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(document))
    with pytest.raises(ValueError, match="reward = 'cost_squared'; choose one of"):
        load_config(bad, "ppo")
    document["FlexLaunch-v2"].update(reward="cost", normalize_reward="yes")
    bad.write_text(yaml.safe_dump(document))
    with pytest.raises(ValueError, match="normalize_reward must be true or false, got 'yes'"):
        load_config(bad, "ppo")


ONE_STEP = {"episode_length_s": 60.0}  # 60 s episodes, one random step each: the env options of most variants
# The variants tried on the +/-6 deg steps of scenarios.TRAINING_DISTRIBUTION, with their env options
# besides ONE_STEP; every other variant was tried on the +/-4 deg steps before the split widened.
STAIRCASES = {"random_step_every_s": 10.0}  # a new random level every 10 s: the env options since the staircases
VARIANTS_ON_TODAYS_SPLIT: dict[str, dict[str, float]] = {
    "ppo_caps": {},
    "ppo_single_step": {},
    "sac_single_step": {},
    "ppo_stack16": STAIRCASES,
    "sac_stack16": STAIRCASES,
    "ppo_stack48": STAIRCASES,
    "sac_stack48": STAIRCASES,
    "ppo_log_std_2": STAIRCASES,
    "ppo_tail": STAIRCASES,
    "ppo_integral_log_std_2": STAIRCASES,
    "sac_integral": STAIRCASES,
    "ppo_integral_gsde": STAIRCASES,
    "ppo_integral_gsde4": STAIRCASES,
    "ppo_integral": STAIRCASES,
    "ppo_actuator10": STAIRCASES,
    "ppo_caps_t": STAIRCASES,
    "ppo_integral_tail2s": STAIRCASES,
    "sac_tail2s_rate1": STAIRCASES,
}
ENV_ONLY = ("ppo_single_step", "sac_single_step")  # variants that change the env options alone
# Every variant trained on the env's own cost (no training_reward_weights) is compared with today's
# config without its training weights (PPO's action-rate weight came after them), but these,
# compared with it as it is: the PPO config it replaced (the weight is their one difference), the
# other PPO weight tried, and SAC's variant with a weight of its own (SAC ships none)
OWN_TRAINING_WEIGHTS = ("ppo_integral_tail2s", "ppo_actuator10", "sac_tail2s_rate1")
# The configs shipped before the frame tail (16 and 48 frames): they differ from today's in the
# history alone; every other variant was tried with 16 frames and no tail,
# so it is compared with today's at that history.
FRAME_STACK_VARIANTS, STACK_WHEN_TRIED = ("ppo_stack16", "sac_stack16", "ppo_stack48", "sac_stack48"), 16
# compared with today's config as it is, error integral and all; every other variant was tried
# before PPO's integral (the shipped one without it)
INTEGRAL_ERA = (
    "ppo_tail",
    "sac_integral",
    "ppo_integral_log_std_2",
    "ppo_integral_gsde",
    "ppo_integral_gsde4",
    "ppo_integral",
    "ppo_actuator10",
    "ppo_caps_t",
    "ppo_integral_tail2s",
    "sac_tail2s_rate1",
)
# tried on today's history (the frame tail, PPO's at SHORT_TAIL's length): compared with today's
# config as it is; the integral's era and the pilot just before it
TODAYS_HISTORY = ("ppo_log_std_2", *INTEGRAL_ERA, "ppo_actuator10")
HISTORY_VARIANTS = (
    *FRAME_STACK_VARIANTS,
    "ppo_tail",
    "sac_integral",
    "ppo_integral",
    "sac_tail2s_rate1",
)  # those that change what the policy reads
# PPO variants tried on the 0.48 s tail (8 frames every 4) before the 1.76 s one shipped: compared
# with today's config at that tail (variants/ppo_integral.yaml is the 0.48 s tail itself)
SHORT_TAIL, TAIL_WHEN_TRIED = (
    ("ppo_log_std_2", "ppo_tail", "ppo_integral_log_std_2", "ppo_integral_gsde", "ppo_integral_gsde4"),
    {"frames": 8, "every": 4},
)
# gSDE exploration (SB3's use_sde, its resampling period and the noise's initial log std): one
# change of three settings, the two hyperparameters it adds and the policy setting it rescales
GSDE = {name: ({"use_sde", "sde_sample_freq"}, "log_std_init") for name in ("ppo_integral_gsde", "ppo_integral_gsde4")}


# a candidate algorithm without a shipped config yet (variants/trpo.yaml, variants/tqc.yaml): it
# reads and trains on the settings of the config it borrows, its optimiser and its hyperparameters apart
NEW_ALGORITHMS = {"trpo": "ppo", "tqc": "sac"}


@pytest.mark.parametrize("path", sorted((CONFIGS / "variants").glob("*.yaml")), ids=lambda path: path.stem)
def test_tried_variants_still_load(path):
    """Each variant config recorded in training/configs/variants loads as it is (so the
    README's commands that retrain it still run) and differs from its shipped config in the
    training reward, its scaling, the CAPS smoothness, the training weights, the history, one
    hyperparameter or one policy setting (gSDE: its two hyperparameters and the noise's initial
    log std), one or several of these (sac_tail2s_rate1: the history and the weights), and in the env
    options of when it was tried (one step per episode of up to +/-4 deg before the split
    widened, so retraining it reproduces what the README records; today's steps with the
    options of VARIANTS_ON_TODAYS_SPLIT), nothing else; a ``steps_4deg`` variant, and those of
    ENV_ONLY, differ in the env options alone."""
    algo = path.stem.split("_")[0]
    if algo in NEW_ALGORITHMS:  # no shipped config of its own yet: all but its optimiser is the borrowed one's
        variant, borrowed = load_config(path, algo), load_config(CONFIGS / f"{NEW_ALGORITHMS[algo]}.yaml", NEW_ALGORITHMS[algo])
        # TQC's updates cost about 1.7x SAC's (690 against 1058 steps/s on average): its budget holds fewer steps
        budget = {"n_timesteps", "eval_freq_steps", "checkpoint_freq_steps"} if algo == "tqc" else set()
        assert {key for key in borrowed if variant[key] != borrowed[key]} - budget == {"algo", "hyperparams"}
        assert variant["hyperparams"]["gamma"] == borrowed["hyperparams"]["gamma"]  # the shaped rewards read it
        return
    variant, shipped = load_config(path, algo), load_config(CONFIGS / f"{algo}.yaml", algo)
    if path.stem not in FRAME_STACK_VARIANTS + TODAYS_HISTORY:
        shipped = {**shipped, "frame_stack": STACK_WHEN_TRIED, "frame_tail": None}
    if path.stem not in INTEGRAL_ERA:
        shipped = {**shipped, "error_integral": None}
    if path.stem in SHORT_TAIL:
        shipped = {**shipped, "frame_tail": TAIL_WHEN_TRIED}
    if path.stem not in OWN_TRAINING_WEIGHTS:
        shipped = {**shipped, "training_reward_weights": None}
    options = VARIANTS_ON_TODAYS_SPLIT.get(path.stem, {"random_step_max_deg": 4.0})
    assert variant["env_kwargs"] == {**ONE_STEP, **options}
    assert validation_episode_steps(variant) == validation_episode_steps(shipped)  # no error: its metadata can be written
    same_env = variant["env_kwargs"] == shipped["env_kwargs"]
    assert (validation_cases_digest(variant) == validation_cases_digest(shipped)) == same_env
    differing = {key for key in shipped if variant[key] != shipped[key]} - {"env_kwargs"}
    assert set(shipped["hyperparams"]) <= set(variant["hyperparams"])  # none of the shipped settings dropped
    changed = {key for key in shipped["hyperparams"] if variant["hyperparams"][key] != shipped["hyperparams"][key]}
    history = {"frame_stack", "frame_tail", "error_integral"}  # one change: its length, its length and tail, or an integral
    network = {key for key in shipped["policy_kwargs"] if variant["policy_kwargs"].get(key) != shipped["policy_kwargs"][key]}
    assert differing <= {
        "reward",
        "normalize_reward",
        "training_reward_weights",
        "hyperparams",
        "smoothness",
        "policy_kwargs",
        *history,
    }
    added = set(variant["hyperparams"]) - set(shipped["hyperparams"])
    if path.stem in GSDE:  # the exploration's three settings, nothing else
        assert (added, network, changed) == (GSDE[path.stem][0], {GSDE[path.stem][1]}, set())
        assert variant["hyperparams"]["use_sde"] is True
    assert len(changed) <= 1 and len(network) <= 1 and set(variant["policy_kwargs"]) == set(shipped["policy_kwargs"])
    assert not added or path.stem in GSDE  # no setting added beside the shipped ones, but gSDE's
    assert (path.stem in HISTORY_VARIANTS) == bool(differing & history)  # only those change the history
    env_only = path.stem.endswith("steps_4deg") or path.stem in ENV_ONLY
    assert bool(differing) != env_only and (differing or not same_env)  # each variant changes something


def test_training_reward_weights_change_the_training_envs_only(tmp_path):
    """Protects the config key ``training_reward_weights`` (variants/ppo_actuator10.yaml): the
    training envs' costs use the given weights, the others at the env's defaults, while the
    validation envs, which every choice between runs reads, keep the env's own weights; a
    training run records them; a name that is no RewardWeights field, or a negative value, is
    refused with the valid names."""
    import dataclasses

    import yaml

    from flexlaunch_env.sim.config import RewardWeights, make_config
    from training.train import training_cases, training_scenarios, validation_env

    config = load_config(CONFIGS / "variants" / "ppo_actuator10.yaml", "ppo")
    assert config["training_reward_weights"] == {"actuator": 10.0}
    trained = [make_config(**case).task.reward for case in training_scenarios(config)]
    assert trained and all(weights == dataclasses.replace(RewardWeights(), actuator=10.0) for weights in trained)
    assert all(make_config(**case).task.reward == RewardWeights() for case in training_cases(config))
    validation = validation_env(config, 0).unwrapped
    assert {core.config.task.reward.actuator for core in validation.cores} == {RewardWeights().actuator}
    # the shipped PPO config trains on an action-rate weight of 1; a config without the key, on the env's weights
    shipped = load_config(CONFIGS / "ppo.yaml", "ppo")
    assert shipped["training_reward_weights"] == {"rate": 1.0}
    rate_weighted = dataclasses.replace(RewardWeights(), rate=1.0)
    assert all(make_config(**case).task.reward == rate_weighted for case in training_scenarios(shipped))
    own_cost = load_config(CONFIGS / "variants" / "ppo_integral_tail2s.yaml", "ppo")
    assert training_scenarios(own_cost) == training_cases(own_cost)
    document = yaml.safe_load((CONFIGS / "ppo.yaml").read_text())
    for bad, message in (({"actuators": 10.0}, "a mapping of some of"), ({"actuator": -1.0}, "reward.actuator must be")):
        document["FlexLaunch-v2"]["training_reward_weights"] = bad
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(document))
        with pytest.raises(ValueError, match=message):
            load_config(path, "ppo")
    path = tiny_config(tmp_path, "ppo")
    document = yaml.safe_load(path.read_text())
    document["FlexLaunch-v2"]["training_reward_weights"] = {"actuator": 10.0}
    path.write_text(yaml.safe_dump(document))
    metadata = train("ppo", path, 0, tmp_path / "run", timesteps=400, progress=False)
    assert metadata["training_reward_weights"] == {"actuator": 10.0}


def test_linear_schedules_in_the_zoo_notation():
    """hyperparams "lin_<value>" becomes SB3's schedule from value (progress remaining 1) to 0;
    a number passes through; any other string names the two forms."""
    from training.train import hyperparameters

    chosen = hyperparameters({"learning_rate": "lin_3e-4", "clip_range": 0.2, "gamma": 0.995})
    assert chosen["learning_rate"](1.0) == pytest.approx(3e-4) and chosen["learning_rate"](0.25) == pytest.approx(7.5e-5)
    assert chosen["clip_range"] == 0.2 and chosen["gamma"] == 0.995
    for bad in ("lin_", "lin_-1", "cosine_3e-4", "lin_nan"):
        with pytest.raises(ValueError, match="give a positive number or 'lin_<positive number>'"):
            hyperparameters({"learning_rate": bad})


def test_runs_of_a_variant_config_are_named_by_it(tmp_path):
    """``--rl-runs`` names a run of the shipped config by its algorithm ("RL (PPO) seed 3") and a
    run of any other config by the config too, so two variants' seed 0 never share a row."""
    import shutil

    from baselines.runner import rl_run_policy

    for config, expected in (("/any/where/ppo.yaml", "RL (PPO)"), ("/tmp/ppo_tolerance.yaml", "RL (PPO, ppo_tolerance)")):
        run = tmp_path / Path(config).stem
        run.mkdir()
        shutil.copy(SHIPPED_POLICY, run / "best_model.zip")
        metadata = json.loads((SHIPPED_POLICY.parent / "metadata.json").read_text())
        (run / "metadata.json").write_text(json.dumps({**metadata, "algo": "ppo", "seed": 3, "config": config}))
        policy = rl_run_policy(run)
        assert policy.group == expected and policy.name == f"{expected} seed 3"
    with pytest.raises(ValueError, match="not a flexlaunch train run"):
        rl_run_policy(tmp_path)


def test_revalidation_replays_a_runs_own_validation(tmp_path):
    """``select.revalidated_scores`` flies a run's best model on the validation episodes its
    run first flew: for a run with one evaluation (so the best model is the one evaluated), it
    gives back that evaluation's scores and failures exactly, and ``episodes_per_case`` more;
    the run's digest is its config's, and differs for the +/-4 deg steps. The history is the
    run's own: a config of another frame stack and no tail flies the same episodes to the same
    scores, and a run from before the key (no ``frame_tail`` in its metadata) is read without
    one. It refuses a bad episode count and a run of another observation scale. The run reads
    a frame tail, and SB3Policy.load brings it along: the loaded policy's network reads the kept
    columns of the history it holds, in both its forms."""
    import yaml

    from training.select import revalidated_scores
    from training.train import validation_cases_digest, validation_episode_steps

    path = tiny_config(tmp_path, "ppo")
    document = yaml.safe_load(path.read_text())
    block = document["FlexLaunch-v2"]
    block["env_kwargs"] = {"episode_length_s": 2.0}
    block["eval_freq_steps"] = 768  # PPO's 400 steps round up to two rollouts of 16 x 24: one evaluation, at the end
    block["frame_stack"], block["frame_tail"] = 4, {"frames": 2, "every": 3}
    path.write_text(yaml.safe_dump(document))
    metadata = train("ppo", path, 2, tmp_path / "run", timesteps=400, progress=False)
    config = load_config(path, "ppo")
    assert metadata["validation_cases"] == validation_cases_digest(config)  # the digest choose() compares
    narrower = {**config, "env_kwargs": {**config["env_kwargs"], "random_step_max_deg": 4.0}}
    assert validation_cases_digest(narrower) != metadata["validation_cases"]  # the +/-4 deg split of earlier runs
    alike = {**config, "env_kwargs": {"episode_length_s": 2, "random_onset_max_s": 2.0}}  # an int, a default given
    assert validation_cases_digest(alike) == metadata["validation_cases"]
    logged = np.load(tmp_path / "run" / "evaluations.npz")["results"]
    assert logged.shape == (1, 24)
    steps = validation_episode_steps(config)
    scores, failed = revalidated_scores(tmp_path / "run", path)
    np.testing.assert_allclose(scores, -logged[0] / steps, rtol=1e-6)  # the log holds float32
    lengths = np.load(tmp_path / "run" / "evaluations.npz")["ep_lengths"][0]
    np.testing.assert_array_equal(failed, lengths < steps)
    assert failed.any() and not failed.all()  # an untrained policy fails some 2 s episodes, not all
    assert revalidated_scores(tmp_path / "run", path, episodes_per_case=2).scores.size == 48
    with pytest.raises(ValueError, match="episodes per case must be a positive integer, got 0"):
        revalidated_scores(tmp_path / "run", path, episodes_per_case=0)
    other = tmp_path / "other_history.yaml"
    block["frame_stack"], block["frame_tail"] = 8, None
    other.write_text(yaml.safe_dump(document))
    np.testing.assert_array_equal(revalidated_scores(tmp_path / "run", other).scores, scores)
    from training.policy import history_columns, history_frames

    held, kept = history_frames(4, {"frames": 2, "every": 3})
    exact = SB3Policy.load(tmp_path / "run" / "best_model.zip")
    width = exact.frame_width  # 5: the shipped config's error integral rides in each frame
    columns = history_columns(kept, width)
    assert (exact.frame_stack, exact.frame_tail, exact.frames_held, width) == (4, {"frames": 2, "every": 3}, 10, 5)
    observation = np.random.default_rng(3).normal(scale=0.02, size=(5, 4)).astype(np.float32)
    for policy in (exact, exact.batch_invariant()):
        action, state = policy.predict(observation)
        _, state = policy.predict(observation, state)
        action, state = policy.predict(observation * 2, state)
        assert state.shape == (5, width * held)
        expected, _ = exact.model.predict(state[:, columns], deterministic=True)
        np.testing.assert_allclose(action, expected, atol=1e-6)
    with pytest.raises(ValueError, match=r"holds 10 frames of 5 \(4 \+ 2 every 3\): give \(5, 50\)"):
        exact.predict(observation, np.zeros((5, 16), np.float32))
    metadata_path = tmp_path / "run" / "metadata.json"
    untailed = {key: value for key, value in metadata.items() if key != "frame_tail"}
    metadata_path.write_text(json.dumps({**untailed, "frame_stack": 6}))  # 6 frames, no key: the network's 30 inputs
    block["frame_stack"], block["frame_tail"] = 2, {"frames": 2, "every": 3}  # 16 inputs: read so, it would not fly
    other.write_text(yaml.safe_dump(document))
    assert revalidated_scores(tmp_path / "run", other).scores.size == 24
    metadata_path.write_text(json.dumps({**metadata, "observation_scale": [1.0, 1.0, 1.0, 1.0]}))
    with pytest.raises(ValueError, match="scaled its observations by"):
        revalidated_scores(tmp_path / "run", path)
    metadata_path.write_text(json.dumps({**metadata, "control_dt_s": 0.02}))  # its integral trained at 50 Hz
    with pytest.raises(ValueError, match=r"integrates its error at dt = 0.02 s; this env steps at 0.01 s"):
        revalidated_scores(tmp_path / "run", path)


def test_select_command_refuses_episodes_without_revalidate(capsys):
    """``--episodes`` and ``--config`` only mean something with ``--revalidate``: alone each is an
    error, not ignored; a path that is not a finished run is named before anything is flown."""
    from training.select import main as select_main

    run = "training/runs/ppo_seed0"
    refused = [
        (["--episodes", "3", run], "--episodes goes with --revalidate"),
        (["--config", "training/configs/ppo.yaml", run], "--config goes with --revalidate"),
        (["--revalidate", "--episodes", "0", run], "must be a positive integer, got 0"),
        (["--settled", "--revalidate", run], "--settled and --revalidate are two reports"),
        (["--step-deg", "0.5", run], "--step-deg goes with --settled"),
        (["--settled", "--step-deg", "9", run], "must be a number in [-6, 6] deg, got 9.0"),
        ([run, "training/runs/README.md"], "README.md is not a finished flexlaunch train run"),  # not a traceback
    ]
    for arguments, message in refused:
        with pytest.raises(SystemExit) as raised:
            select_main(arguments)
        assert raised.value.code == 2 and message in capsys.readouterr().err, arguments


def test_committed_runs_record_the_digest_of_todays_config():
    """The shipped PPO and SAC runs' ``validation_cases`` is the digest of today's ``ppo.yaml``
    and ``sac.yaml``: if the train split or a default it resolves changes, this fails, and the
    runs' validation returns no longer rank them against new runs (``select.choose`` refuses;
    ``--revalidate`` compares)."""
    from training.train import validation_cases_digest

    for algo, seeds in (("ppo", 5), ("sac", 3)):
        digest = validation_cases_digest(load_config(CONFIGS / f"{algo}.yaml", algo))
        runs = sorted((CONFIGS.parent / "runs").glob(f"{algo}_seed*"))
        assert len(runs) == seeds
        for run in [*runs, CONFIGS.parent / "policies" / algo]:
            assert json.loads((run / "metadata.json").read_text())["validation_cases"] == digest, run


def test_an_option_added_at_its_default_leaves_older_runs_digests_alone():
    """``random_step_every_s`` joined the task after the one-step runs recorded their digest
    (3038754bb2f51830, commit 5f538de): at its default (0) it stays out of the digest, so those
    runs, restored from git, still rank against a retrain of their config; set, it counts."""
    for algo in ("ppo", "sac"):
        one_step = load_config(CONFIGS / "variants" / f"{algo}_single_step.yaml", algo)
        assert validation_cases_digest(one_step) == "3038754bb2f51830"
        staircase = load_config(CONFIGS / f"{algo}.yaml", algo)
        assert validation_cases_digest(staircase) != validation_cases_digest(one_step)


def test_an_algorithm_whose_package_is_missing_names_the_install(monkeypatch):
    """algorithms.algorithm_class: a missing sb3-contrib names the install; a module missing
    inside it keeps its own error; an unknown name is refused with the valid ones."""
    from training import algorithms

    def missing(name: str) -> None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)

    monkeypatch.setattr(algorithms.importlib, "import_module", missing)
    with pytest.raises(ModuleNotFoundError, match=r"TQC needs sb3-contrib: pip install 'flexlaunch\[rl\]'"):
        algorithm_class("tqc")

    def missing_inside(name: str) -> None:
        raise ModuleNotFoundError("No module named 'torch'", name="torch")

    monkeypatch.setattr(algorithms.importlib, "import_module", missing_inside)
    with pytest.raises(ModuleNotFoundError, match=r"^No module named 'torch'$"):
        algorithm_class("trpo")
    with pytest.raises(ValueError, match=r"algo = 'a2c'; choose one of \('ppo', 'sac', 'trpo', 'tqc'\)"):
        algorithm_class("a2c")
