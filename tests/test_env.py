"""FlexLaunch-v2: Gymnasium API, determinism, pickling, the native vector env, bad input."""

from __future__ import annotations

import math
import pickle
from importlib import resources

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from flexlaunch_env.env import FlexLaunchVectorEnv
from flexlaunch_env.sim.scenarios import presets

PRESET_NAMES = [None, *sorted(presets())]


def pd_action(observation: np.ndarray) -> np.ndarray:
    """The paper's PD (Kp = 2.8, Kd = 0.9 s) on the sensed observation, normalised by 6 deg."""
    return np.array([(2.8 * observation[0] - 0.9 * observation[1]) / np.radians(6.0)], dtype=np.float32)


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_check_env_every_preset(preset):
    """Gymnasium's checker on the default env and every paper preset, with no warnings."""
    env = gym.make("FlexLaunch-v2", preset=preset)
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_full_observation_passes_check_env():
    check_env(gym.make("FlexLaunch-v2", observation="full", sloshing="paper").unwrapped, skip_render_check=True)


def rollout(env: gym.Env, seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    observation, _ = env.reset(seed=seed)
    observations, rewards = [observation], []
    for _ in range(steps):
        observation, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, size=1).astype(np.float32) * 0.3)
        observations.append(observation)
        rewards.append(reward)
        if terminated or truncated:
            observation, _ = env.reset()
            observations.append(observation)
    return np.array(observations), np.array(rewards)


def test_same_seed_bit_identical_1000_steps():
    first = rollout(gym.make("FlexLaunch-v2"), 123, 1000)
    second = rollout(gym.make("FlexLaunch-v2"), 123, 1000)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    different = rollout(gym.make("FlexLaunch-v2"), 124, 1000)
    assert not np.array_equal(first[0], different[0])  # turbulence depends on the seed


def test_observations_do_not_share_memory():
    env = gym.make("FlexLaunch-v2")
    first, _ = env.reset(seed=0)
    second, *_ = env.step(np.zeros(1, dtype=np.float32))
    third, *_ = env.step(np.zeros(1, dtype=np.float32))
    assert not np.shares_memory(first, second) and not np.shares_memory(second, third)


def test_pickle_round_trip_continues_identically():
    env = gym.make("FlexLaunch-v2")
    env.reset(seed=9)
    for _ in range(50):
        env.step(np.array([0.1], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(50):
        original = env.step(np.array([-0.2], dtype=np.float32))
        copied = clone.step(np.array([-0.2], dtype=np.float32))
        np.testing.assert_array_equal(original[0], copied[0])
        assert original[1] == copied[1]


def test_vector_env_equals_single_envs_step_for_step():
    """Sub-env i of the native vector env behaves as a single env seeded with seed + i,
    through terminations and autoresets (short episodes force several), bit for bit: the
    compiled step sums in one order whatever the batch."""
    n, seed, steps = 4, 40, 260
    options = {"episode_length_s": 0.8, "command": "random_step"}
    vector = gym.make_vec("FlexLaunch-v2", num_envs=n, vectorization_mode="vector_entry_point", **options)
    assert isinstance(vector.unwrapped, FlexLaunchVectorEnv)
    singles = [gym.make("FlexLaunch-v2", **options) for _ in range(n)]
    vector_obs, _ = vector.reset(seed=seed)
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(vector_obs, np.array(single_obs))
    rng = np.random.default_rng(0)
    needs_reset = [False] * n
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        vector_obs, vector_reward, vector_term, vector_trunc, _ = vector.step(actions)
        for i, env in enumerate(singles):
            if needs_reset[i]:
                observation, _ = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                observation, reward, terminated, truncated, _ = env.step(actions[i])
            needs_reset[i] = terminated or truncated
            np.testing.assert_array_equal(vector_obs[i], observation)
            assert vector_reward[i] == reward
            assert vector_term[i] == terminated and vector_trunc[i] == truncated


def test_100k_random_steps_stay_finite():
    """100,000 random-action steps (100 envs x 1000) give finite observations and rewards."""
    vector = FlexLaunchVectorEnv(num_envs=100, turbulence="severe")
    observation, _ = vector.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(1000):
        observation, reward, *_ = vector.step(rng.uniform(-1.5, 1.5, size=(100, 1)))
        assert np.all(np.isfinite(observation)) and np.all(np.isfinite(reward))


def test_a_random_staircase_changes_level_every_period_within_the_step_range():
    """random_step_every_s = 10 over 60 s (the PD flies 3 deg levels): the command the env
    reports changes first at the step's onset (< 2 s), then every 10 s plus one control step (the
    level is drawn on the first step after it is due and starts on the next), and each level and
    each change stay within random_step_max_deg."""
    max_deg, every_s = 3.0, 10.0
    env = gym.make(
        "FlexLaunch-v2", command="random_step", random_step_max_deg=max_deg, random_step_every_s=every_s, episode_length_s=60.0
    )
    observation, _ = env.reset(seed=3)
    commands_deg, times_s = [0.0], [0.0]
    terminated = truncated = False
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(pd_action(observation))
        commands_deg.append(math.degrees(info["theta_cmd_rad"]))
        times_s.append(info["time_s"])
    assert truncated and not terminated
    changes = np.flatnonzero(np.diff(commands_deg)) + 1
    change_times_s = np.asarray(times_s)[changes]
    assert len(changes) == 6 and change_times_s[0] < 2.0
    np.testing.assert_allclose(np.diff(change_times_s), every_s + 0.01, atol=1e-9)  # a level starts a step after it is due
    levels = np.asarray(commands_deg)[changes]
    assert np.all(np.abs(levels) <= max_deg) and np.all(np.abs(np.diff(levels)) <= max_deg)


def test_paper_pd_cases():
    """The paper's PD on the paper's cases: flexible with ideal sensors holds 2 deg (mean of
    the last 3 s, severe turbulence), as do gyros at 21.5 m with spring-mass sloshing (fig15,
    which reproduces Table 4); with the paper's lowered-stiffness sloshing the gyro loop diverges
    (Figs. 15-16), through that method's 7 rad/s hinge mode."""
    for preset, diverges in (("fig9", False), ("fig15", False), ("fig15_paper_sloshing", True)):
        env = gym.make("FlexLaunch-v2", preset=preset)
        observation, _ = env.reset(seed=0)
        terminated = truncated = False
        theta_deg = []
        while not (terminated or truncated):
            observation, _, terminated, truncated, info = env.step(pd_action(observation))
            theta_deg.append(np.degrees(info["theta_rad"]))
        assert terminated == diverges, preset
        if diverges:
            assert info["termination"] == "diverged"
        else:
            assert abs(np.mean(theta_deg[-300:]) - 2.0) < 0.5


def fly_fig13(convention: str) -> tuple[float, np.ndarray]:
    """Time on the rate limit (s) and the swivel rate trace (deg/s) of 10 s of the Fig. 13 case."""
    env = gym.make("FlexLaunch-v2", preset="fig13_calm", convention=convention)
    observation, _ = env.reset(seed=0)
    on_limit_s, rate_deg_s = 0.0, []
    truncated = terminated = False
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(pd_action(observation))
        on_limit_s += float(info["time_on_rate_limit_s"])
        rate_deg_s.append(math.degrees(float(info["eps_dot_rad_s"])))
    assert truncated and not terminated
    return on_limit_s, np.array(rate_deg_s)


def test_fig13_limit_cycle_needs_the_paper_convention():
    """Figs. 13-14: with gyros at 21.5 m the swivel limit-cycles on its 100 deg/s rate limit. Under
    convention="paper" it does (measured: 0.53 s on the limit in 10 s, touched in every second
    after the first, RMS rate 68 deg/s after 3 s; the limit cycle is the 42 rad/s bending mode,
    which touches the limit at its peaks rather than dwelling on it); the physical model settles
    (no time on the limit, RMS rate 0.1 deg/s)."""
    on_limit_s, rate_deg_s = fly_fig13("paper")
    after_3s = rate_deg_s[300:]
    assert on_limit_s > 0.3
    assert np.sqrt(np.mean(after_3s**2)) > 50.0
    assert all(np.abs(rate_deg_s[k : k + 100]).max() > 99.9 for k in range(100, 1000, 100))
    on_limit_s, rate_deg_s = fly_fig13("physical")
    assert on_limit_s == 0.0
    assert np.sqrt(np.mean(rate_deg_s[300:] ** 2)) < 5.0


def test_gyro_station_defaults_to_the_vehicle_file(tmp_path):
    """sensors.gyro_x_m of the vehicle file places the env's gyros; x_gyro_m overrides it."""
    text = resources.files("flexlaunch_env.data").joinpath("pacastro_t63.toml").read_text()
    path = tmp_path / "gyro_10m.toml"
    path.write_text(text.replace("gyro_x_m = 21.5", "gyro_x_m = 10.0"))
    for options, station in (({}, 10.0), ({"x_gyro_m": 18.0}, 18.0)):
        env = gym.make("FlexLaunch-v2", vehicle_file=str(path), **options)
        model = env.unwrapped.core.model
        assert model.config.x_gyro_m == station
        expected = model.modes.sigma(station)[0]
        np.testing.assert_allclose(model.C[0, model.modal_slice][1::2], expected)
    assert gym.make("FlexLaunch-v2", sensor="ideal", vehicle_file=str(path)).unwrapped.core.model.config.x_gyro_m is None


@pytest.mark.parametrize(("version", "change"), [(0, "specific force"), (1, "own bias and noise")])
def test_old_versions_are_retired_with_a_message_naming_v2(version, change):
    for make in (
        lambda: gym.make(f"FlexLaunch-v{version}"),
        lambda: gym.make_vec(f"FlexLaunch-v{version}", num_envs=2, vectorization_mode="vector_entry_point"),
    ):
        with pytest.raises(gym.error.DeprecatedEnv, match=rf"use FlexLaunch-v2.*{change}"):
            make()


def test_actions_are_clipped_and_bad_actions_raise():
    env = gym.make("FlexLaunch-v2", turbulence="none")
    env.reset(seed=0)
    *_, info = env.step(np.array([5.0], dtype=np.float32))
    assert info["eps_cmd_rad"] == pytest.approx(np.radians(6.0))
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([np.nan], dtype=np.float32))
    with pytest.raises(ValueError, match="action has shape"):
        env.step(np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"turbulence_level": 1}, r"unknown option\(s\) \['turbulence_level'\]"),
        ({"preset": "fig99"}, r"preset = 'fig99'"),
        ({"x_gyro_m": 40.0}, r"x_gyro_m = 40.0 m lies outside the vehicle"),
        ({"turbulence": "hurricane"}, r"hurricane"),
        ({"sensor": "lidar"}, r"sensor = 'lidar'"),
        ({"sloshing": "wobbly"}, r"sloshing = 'wobbly'"),
        ({"n_bending_modes": 99}, r"n_bending_modes = 99"),
        ({"control_rate_hz": -5}, r"control_rate_hz must be a positive number"),
        ({"command": "schedule"}, r"needs command_schedule"),
    ],
)
def test_bad_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        gym.make("FlexLaunch-v2", **options)


def test_dispersion_pool_varies_the_model_and_stays_deterministic():
    """dispersion > 0 builds a pool of dispersed models; resets pick members from the env's seed."""
    env = gym.make("FlexLaunch-v2", dispersion=1.0, dispersion_pool=6, turbulence="none")
    core = env.unwrapped.core
    assert len(core.members) == 6
    qbar = {member.model.vehicle.flight.dynamic_pressure_pa for member in core.members}
    omega = {round(float(member.model.modes.omega_rad_s[-1]), 6) for member in core.members}
    assert len(qbar) == 6 and len(omega) == 6
    picked = set()
    for seed in range(30):
        env.reset(seed=seed)
        picked.add(int(core.member[0]))
    assert len(picked) > 3
    first = rollout(gym.make("FlexLaunch-v2", dispersion=1.0, dispersion_pool=6), 5, 300)
    second = rollout(gym.make("FlexLaunch-v2", dispersion=1.0, dispersion_pool=6), 5, 300)
    np.testing.assert_array_equal(first[0], second[0])


def test_vector_env_with_dispersion_equals_single_envs():
    n, seed = 3, 2
    options = {"dispersion": 1.0, "dispersion_pool": 4, "episode_length_s": 0.5}
    vector = FlexLaunchVectorEnv(num_envs=n, **options)
    singles = [gym.make("FlexLaunch-v2", **options) for _ in range(n)]
    vector.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    actions = np.full((n, 1), 0.2, dtype=np.float32)
    for _ in range(40):
        vector_obs, *_ = vector.step(actions)
        for i, env in enumerate(singles):
            observation, *_ = env.step(actions[i])
            np.testing.assert_allclose(vector_obs[i], observation, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"episode_length_s": 0.001}, r"shorter than one control step"),
        ({"reward": None}, r"reward must be a RewardWeights"),
        ({"dispersion_seed": True}, r"dispersion_seed must be an integer"),
        ({"substeps": 0}, r"substeps must be a positive integer"),
        ({"backend": "cuda"}, r"backend = 'cuda'; choose one of \('compiled', 'numpy'\)"),
        ({"n_bending_modes": -1}, r"n_bending_modes must be a non-negative integer"),
        ({"command": "schedule", "command_schedule": ((0.0, float("nan")),)}, r"must be finite"),
    ],
)
def test_more_bad_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        gym.make("FlexLaunch-v2", **options)


def test_vector_info_on_autoreset_rows_is_the_new_episode():
    """On the autoreset step a sub-env reports its reset: no termination label, t = 0, theta = 0."""
    vector = FlexLaunchVectorEnv(num_envs=2, episode_length_s=0.05, turbulence="none")
    vector.reset(seed=0)
    actions = np.zeros((2, 1), dtype=np.float32)
    for _ in range(5):
        _, _, _, truncated, info = vector.step(actions)
    assert truncated.all()
    _, reward, terminated, truncated, info = vector.step(actions)
    assert not terminated.any() and not truncated.any() and np.all(reward == 0.0)
    assert "termination" not in info or np.all(info["termination"] == "")
    np.testing.assert_array_equal(info["time_s"], 0.0)
    np.testing.assert_array_equal(info["theta_rad"], 0.0)


def test_package_exports_the_env_classes_lazily():
    """help(flexlaunch_env.FlexLaunchEnv) works; importing the package for the model alone loads
    neither the env module nor numba (the physics layers stay free of them)."""
    import subprocess
    import sys

    import flexlaunch_env as package
    from flexlaunch_env import env

    assert package.FlexLaunchEnv is env.FlexLaunchEnv and package.FlexLaunchVectorEnv is env.FlexLaunchVectorEnv
    assert "## Version History" in (package.FlexLaunchEnv.__doc__ or "")
    probe = (
        "import sys, flexlaunch_env; flexlaunch_env.build_linear_model(); "
        "print(sorted(m for m in ('numba', 'flexlaunch_env.env') if m in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip() == "[]"
    with pytest.raises(AttributeError, match="has no attribute 'FlexLaunchEnvironment'"):
        _ = package.FlexLaunchEnvironment


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_sensed_observation_entries_are_the_named_signals(backend):
    """Each entry of the sensed observation is what layout.SensedObservation names it, in both
    backends: theta_cmd - theta_meas, q_meas, theta_cmd and the previous action."""
    from flexlaunch_env.model.layout import SENSED_OBSERVATION_NAMES, SensedObservation

    env = gym.make(
        "FlexLaunch-v2",
        backend=backend,
        sensor_angle_noise_rad=1e-3,
        sensor_rate_noise_rad_s=2e-3,
        sensor_angle_bias_rad=2e-4,
        sensor_rate_bias_rad_s=-1e-4,
    )
    assert env.unwrapped.observation_names == SENSED_OBSERVATION_NAMES
    env.reset(seed=3)
    action = np.array([0.4], dtype=np.float32)
    for _ in range(3):
        observation, *_, info = env.step(action)
    expected = {
        SensedObservation.THETA_ERROR_RAD: info["theta_cmd_rad"] - info["theta_meas_rad"],
        SensedObservation.Q_MEAS_RAD_S: info["q_meas_rad_s"],
        SensedObservation.THETA_CMD_RAD: info["theta_cmd_rad"],
        SensedObservation.PREVIOUS_ACTION: 0.4,
    }
    for entry, value in expected.items():
        assert observation[entry] == pytest.approx(value, rel=1e-6, abs=1e-9), entry.name


def test_the_vector_env_follows_gymnasiums_info_and_seed_conventions():
    """Protects the conventions issue #16 found missing: every info key has its "_key" mask
    (as SyncVectorEnv's), the termination label's mask marks the envs that ended, and
    np_random_seed after reset(seed=42) is 42."""
    from flexlaunch_env.env import FlexLaunchVectorEnv

    env = FlexLaunchVectorEnv(num_envs=3, sensor="ideal", pitch_command_deg=2.0)
    env.reset(seed=42)
    assert env.np_random_seed == 42
    _, _, _, _, info = env.step(np.zeros(3))
    signal_keys = [key for key in info if not key.startswith("_")]
    assert signal_keys and all(info[f"_{key}"].tolist() == [True] * 3 for key in signal_keys)
    terminated = np.zeros(3, dtype=bool)
    for _ in range(3000):  # with the engine held, the unstable airframe diverges
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0, 0.0]))
        if terminated.any():
            break
    assert terminated.any() and info["_termination"].tolist() == terminated.tolist()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda env: env.reset(options=5), "reset options must be a dict or None, got int 5"),
        (lambda env: env.reset(options={"x": 1}), r"reset options are not supported, got \['x'\]"),
        (lambda env: env.reset(seed="3"), "seed must be None, an integer or one integer"),
        (lambda env: env.reset(seed=[1, -2]), "a seed must be a non-negative integer or None, got -2"),
    ],
)
def test_bad_vector_resets_name_the_problem(call, message):
    from flexlaunch_env.env import FlexLaunchVectorEnv

    with pytest.raises(ValueError, match=message):
        call(FlexLaunchVectorEnv(num_envs=2))


def test_numpy_integers_are_integers():
    """num_envs=np.int64(4) and reset(seed=np.int64(3)) work as their Python ints do."""
    from flexlaunch_env.env import FlexLaunchVectorEnv

    env = FlexLaunchVectorEnv(num_envs=np.int64(2))
    first, _ = env.reset(seed=np.int64(3))
    second, _ = FlexLaunchVectorEnv(num_envs=2).reset(seed=3)
    assert env.num_envs == 2 and np.array_equal(first, second)
    with pytest.raises(ValueError, match="num_envs must be a positive integer, got True"):
        FlexLaunchVectorEnv(num_envs=True)


def test_the_sb3_adapter_refuses_reset_options():
    """SB3's set_options is passed to the next reset: ours refuses it by name instead of ignoring it."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    venv = FlexLaunchSB3VecEnv(num_envs=2)
    venv.set_options({"pitch_command_deg": 3.0})
    with pytest.raises(ValueError, match=r"reset options are not supported, got \['pitch_command_deg'\]"):
        venv.reset()
    venv.set_options(None)
    assert venv.reset().shape == (2, 4)
