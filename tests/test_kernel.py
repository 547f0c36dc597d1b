"""The compiled step (kernel.py): equal to the numpy reference, to continuous time, and to
itself across batch sizes and threads."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import scipy.signal

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from flexlaunch_env.env import FlexLaunchVectorEnv
from flexlaunch_env.model.layout import SIGNAL_NAMES
from flexlaunch_env.sim import kernel, packing
from flexlaunch_env.sim.core import LauncherCore, make_config

CASES = [
    {},  # the design card's vehicle: gyro at 21.5 m, spring-mass sloshing, moderate turbulence
    {"preset": "fig15"},
    {"preset": "fig8"},  # rigid: no modal states, no loads
    {"observation": "full", "sensor_angle_noise_rad": 1e-4, "sensor_rate_bias_rad_s": 2e-4, "turbulence": "severe"},
    {"sensor_rate_noise_rad_s": 3e-4, "sensor_angle_bias_rad": -2e-4},
    {"command": "schedule", "command_schedule": ((0.0, 1.0), (0.3, -2.0))},
    {"dispersion": 1.0, "dispersion_pool": 5, "command": "random_step"},
    {"command": "random_step", "random_onset_max_s": 0.1, "random_step_every_s": 0.15},  # a staircase, 3-4 levels an episode
    {"n_bending_modes": 2, "sloshing": "paper", "sensor": "ideal", "substeps": 3, "control_rate_hz": 50.0},
    {"max_rate_deg_s": 20.0, "max_deflection_deg": 2.0, "divergence_deg": 5.0},
]


def _assert_steps_agree(compiled: tuple, reference: tuple) -> None:
    observation, reward, terminated, truncated, info = compiled
    np.testing.assert_allclose(observation, reference[0], rtol=1e-6, atol=1e-9)  # float32
    np.testing.assert_allclose(reward, reference[1], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(terminated, reference[2])
    np.testing.assert_array_equal(truncated, reference[3])
    assert info.keys() == reference[4].keys()
    for key, value in reference[4].items():
        if key == "termination":
            np.testing.assert_array_equal(info[key], value)
        else:
            np.testing.assert_allclose(info[key], value, rtol=1e-8, atol=1e-12, err_msg=key)


WIDE_CASES = [(40, {"dispersion": 1.0, "dispersion_pool": 3, "command": "random_step"}), (300, {"preset": "fig15"})]


@pytest.mark.parametrize(
    ("n", "options"),
    [(7, case) for case in CASES] + WIDE_CASES,
    ids=[f"{n} envs {case}" for n, case in [(7, c) for c in CASES] + WIDE_CASES],
)
def test_compiled_step_equals_numpy_reference(n, options):
    """Full-swing random actions held for 8 steps (the servo meets its limits), short
    episodes that end and reset, every option that reaches the step: the compiled step and
    the numpy reference agree in observations, rewards, flags and every signal. 7 envs run
    the narrow loops, 40 the vectorised ones, 300 the parallel path."""
    seed = 3
    common = {"episode_length_s": 0.6, **options}
    compiled = FlexLaunchVectorEnv(num_envs=n, **common)
    reference = FlexLaunchVectorEnv(num_envs=n, backend="numpy", **common)
    np.testing.assert_array_equal(compiled.reset(seed=seed)[0], reference.reset(seed=seed)[0])
    rng = np.random.default_rng(seed)
    limited = 0.0
    for step in range(150):
        if step % 8 == 0:  # held full-swing commands: the servo's response outruns its limits
            actions = rng.uniform(-1.5, 1.5, (n, 1))
        result = compiled.step(actions)
        _assert_steps_agree(result, reference.step(actions))
        limited += result[4]["cost_rate_limit"].sum()
    assert limited > 7 * n  # the limits were exercised


def test_bad_batch_inputs_raise_before_the_compiled_code():
    """The compiled code checks no index: wrong action lengths, a reset mask of the wrong
    length or type, and rows off the batch raise."""
    core = LauncherCore(make_config(), 4)
    core.reset_rows(np.arange(4), [0, 1, 2, 3])
    with pytest.raises(ValueError, match=r"actions have shape \(1,\); expected \(4,\)"):
        core.step(np.array([0.5]))
    with pytest.raises(ValueError, match=r"resetting must be a bool array of shape \(4,\)"):
        core.step(np.zeros(4), np.zeros(3, dtype=bool))
    with pytest.raises(ValueError, match=r"resetting must be a bool array"):
        core.step(np.zeros(4), np.zeros(4, dtype=np.int64))
    with pytest.raises(ValueError, match=r"rows must be indices in \[0, 4\)"):
        core.reset_rows(np.array([4]))
    with pytest.raises(ValueError, match=r"rows must be indices"):
        core.reset_rows(np.array([-1]))


def test_output_names_are_the_reference_signals():
    core = LauncherCore(make_config(), 1)
    core.reset_rows(np.array([0]), [0])
    assert tuple(core.initial_signals()) == SIGNAL_NAMES


def test_batch_results_do_not_depend_on_batch_size_or_threads():
    """Sub-env i of a 300-env batch (chunks spread over threads, a dispersion pool) is
    bit-identical to a one-env batch seeded alike: the kernel's sums run in one order."""
    n, seed = 300, 10
    options = {"dispersion": 1.0, "dispersion_pool": 3, "command": "random_step", "episode_length_s": 0.3}
    batch = FlexLaunchVectorEnv(num_envs=n, **options)
    assert n >= packing.PARALLEL_FROM_ENVS
    batch.reset(seed=seed)
    picks = (0, 1, 37, 299)
    singles = {i: FlexLaunchVectorEnv(num_envs=1, **options) for i in picks}
    for i, env in singles.items():
        env.reset(seed=seed + i)
    rng = np.random.default_rng(0)
    for _ in range(45):
        actions = rng.uniform(-1.2, 1.2, (n, 1))
        observation, reward, terminated, _, info = batch.step(actions)
        for i, env in singles.items():
            single_obs, single_reward, single_terminated, _, single_info = env.step(actions[i : i + 1])
            np.testing.assert_array_equal(observation[i], single_obs[0])
            assert reward[i] == single_reward[0] and terminated[i] == single_terminated[0]
            for key in SIGNAL_NAMES:
                assert info[key][i] == single_info[key][0], key


def test_compiled_response_equals_continuous_model_below_the_limits():
    """No turbulence, small commands: the env's states follow scipy.signal.lsim of the
    continuous model (ZOH input) to 1e-6 of each state's range."""
    core = LauncherCore(make_config(turbulence="none"), 1)
    core.reset_rows(np.array([0]), [0])
    model = core.model
    rng = np.random.default_rng(5)
    steps = 200
    actions = 0.03 * rng.uniform(-1, 1, steps)
    states = [core.x[0].copy()]
    for action in actions[:-1]:
        result = core.step(np.array([action]))
        assert result.signals[0, SIGNAL_NAMES.index("time_on_rate_limit_s")] == 0.0
        states.append(core.x[0].copy())
    time = np.arange(steps) * core.config.plant.dt_s
    inputs = np.column_stack([actions * core.action_scale_rad, np.zeros(steps)])
    system = scipy.signal.StateSpace(model.A, model.B, np.eye(model.n_states), np.zeros((model.n_states, 2)))
    _, _, reference = scipy.signal.lsim(system, inputs, time, interp=False)
    scale = np.max(np.abs(reference), axis=0) + 1e-300
    np.testing.assert_allclose(np.array(states) / scale, reference / scale, atol=1e-6)


def test_step_before_reset_raises():
    core = LauncherCore(make_config(), 2)
    core.reset_rows(np.array([0]), [0])  # one env of two
    with pytest.raises(RuntimeError, match="before every env of the batch was reset"):
        core.step(np.zeros(2))


def test_env_streams_give_the_dryden_variance():
    """The per-env streams drive the Dryden filter to its stationary variance sigma_w^2 (Monte
    Carlo: 1024 envs x 20 s, about 7 correlation times each, standard error about 1.3 %, band
    5 %), and envs seeded apart are uncorrelated."""
    vector = FlexLaunchVectorEnv(num_envs=1024, turbulence="moderate", episode_length_s=30.0)
    vector.reset(seed=5000)
    actions = np.zeros((1024, 1))
    gust = np.array([vector.step(actions)[4]["gust_m_s"].copy() for _ in range(2000)])
    assert np.var(gust) == pytest.approx(1.73**2, rel=0.05)
    # neighbours' gusts at the same instant: correlation across 512 pairs, averaged over time
    pair_correlation = np.mean(gust[:, 0::2] * gust[:, 1::2]) / np.var(gust)
    assert abs(pair_correlation) < 0.06


def test_pickled_env_keeps_its_state_views():
    """Unpickled, the core's named arrays still view the arrays the compiled step advances,
    so a reset after unpickling reaches the dynamics."""
    env = gym.make("FlexLaunch-v2")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.3], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    core = clone.unwrapped.core
    assert np.shares_memory(core.x, core.state.floats) and np.shares_memory(core.step_count, core.state.ints)
    for seeded in (env, clone):
        seeded.reset(seed=7)
    for _ in range(20):
        action = np.array([0.5], dtype=np.float32)
        np.testing.assert_array_equal(env.step(action)[0], clone.step(action)[0])


@pytest.mark.parametrize("n_envs", [1, 300])
def test_scratch_starts_on_a_cache_line(n_envs):
    """The scratch rows start cache lines (also after unpickling), so the products' vector
    loads never straddle two lines; 16 bytes off measured 14 % slower (packing.cache_aligned_zeros)."""
    core = LauncherCore(make_config(), n_envs)
    for workspace in (core.workspace, pickle.loads(pickle.dumps(core)).workspace):
        for scratch in (workspace.scratch, workspace.words):
            assert scratch.ctypes.data % packing.CACHE_LINE_BYTES == 0 and scratch.flags.c_contiguous
            assert scratch[0].size * scratch.itemsize % packing.CACHE_LINE_BYTES == 0  # every thread's block too
    assert (packing.ROWS_PER_CHUNK * 8) % packing.CACHE_LINE_BYTES == 0  # and every row of a full chunk


def test_non_finite_states_end_the_episode_as_divergence_in_both_backends():
    """A state gone to inf or NaN ends the episode as diverged (not broken up), with reward
    -termination_penalty, in the compiled step exactly as in the numpy reference."""
    results = []
    for backend in ("compiled", "numpy"):
        core = LauncherCore(make_config(backend=backend), 4)
        core.reset_rows(np.arange(4), [0, 1, 2, 3])
        core.x[0, 7], core.x[1, 8], core.x[2, 1] = np.inf, np.nan, -np.inf  # env 3 stays finite
        with np.errstate(invalid="ignore"):  # numpy's products warn on inf * 0; the kernel's do not
            results.append(core.step(np.zeros(4)))
    for result in results:
        np.testing.assert_array_equal(result.terminated, [True, True, True, False])
        np.testing.assert_array_equal(result.broke_up, [False, False, False, False])
        penalty = make_config().task.reward.termination_penalty
        np.testing.assert_array_equal(result.reward[:3], -penalty)
    np.testing.assert_allclose(results[0].reward[3], results[1].reward[3], rtol=1e-12)


def test_a_changed_baked_constant_drops_the_kernel_cache(tmp_path, monkeypatch):
    """The compiled code bakes in constants of noise.py and layout.py, which numba's cache
    (keyed on kernel.py) does not see: a changed one must drop the cached kernel so it recompiles."""
    current = kernel.constants_fingerprint(kernel.baked_constants())
    cached = [tmp_path / "kernel._step_parallel-767.py311.nbi", tmp_path / "kernel._step_parallel-767.py311.1.nbc"]
    other = tmp_path / "beam.other-1.py311.nbi"
    for path in (*cached, other):
        path.write_text("x")
    assert set(kernel.drop_stale_cache(tmp_path, current)) == set(cached)  # no marker yet: unknown constants
    for path in cached:
        path.write_text("x")
    assert kernel.drop_stale_cache(tmp_path, current) == []  # same constants: the cache stays
    assert all(path.exists() for path in cached)
    monkeypatch.setattr(kernel, "STATE_WORDS", kernel.STATE_WORDS + 1)
    changed = kernel.constants_fingerprint(kernel.baked_constants())
    assert changed != current
    assert set(kernel.drop_stale_cache(tmp_path, changed)) == set(cached)
    assert not any(path.exists() for path in cached) and other.exists()
    assert (tmp_path / kernel.CACHE_FINGERPRINT_FILE).read_text() == changed


def test_one_layout_names_the_state_vector_and_the_output_row():
    """layout.py is the only definition: the model's state names, the simulator's servo indices
    and the env's info keys all follow it."""
    from flexlaunch_env.model import layout
    from flexlaunch_env.model.statespace import ModelConfig, build_linear_model

    model = build_linear_model(ModelConfig(n_bending_modes=2, sloshing="mechanical"))
    names = model.state_names
    assert (names[layout.ALPHA], names[layout.THETA], names[layout.Q]) == layout.RIGID_STATES
    assert tuple(names[i] for i in layout.SERVO_STATES) == layout.ENGINE_STATES
    assert names[layout.FIRST_MODAL_STATE] == "eta_dot_slosh_1"
    np.testing.assert_array_equal(layout.eta_states(True, model.modes.n_modes), np.arange(7, model.n_states, 2))
    assert layout.OUTPUT_NAMES[layout.Output.THETA_CMD_RAD] == "theta_cmd_rad"
    assert layout.OUTPUT_NAMES[: layout.N_SIGNALS] == layout.SIGNAL_NAMES
    env = gym.make("FlexLaunch-v2")
    env.reset(seed=0)
    *_, info = env.step(np.zeros(1, dtype=np.float32))
    assert set(layout.SIGNAL_NAMES) <= set(info)


def test_the_fingerprint_covers_every_outside_name_the_compiled_code_reads():
    """Every name a compiled function of kernel.py reads that kernel.py imports from another of
    this package's modules is in baked_constants (a module by its source, ``task.py``)."""
    import ast
    import inspect
    import types

    import numba

    tree = ast.parse(inspect.getsource(kernel))
    imported: dict[str, str] = {
        alias.asname or alias.name: node.module or ""
        for node in tree.body
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flexlaunch_env")
        for alias in node.names
    }
    baked = kernel.baked_constants()
    covered = {key.split(".")[-1] for key in baked}
    covered |= {name for name, module in imported.items() if f"{module.split('.')[-1]}.py" in baked}  # whole sources
    assert {"task.py", "packing.py"} <= set(baked)

    def read_names(code: types.CodeType) -> set[str]:
        nested = [const for const in code.co_consts if isinstance(const, types.CodeType)]
        return set(code.co_names).union(*(read_names(inner) for inner in nested))

    compiled = [value for value in vars(kernel).values() if isinstance(value, numba.core.registry.CPUDispatcher)]
    read = set().union(*(read_names(dispatcher.py_func.__code__) for dispatcher in compiled))
    outside = read & set(imported)
    assert {"Output", "SERVO_STATES", "STATE_WORDS", "GUST_COLUMN"} <= outside  # the walk sees them
    assert outside <= covered, f"read but not in the fingerprint: {sorted(outside - covered)}"


def test_the_envs_step_through_the_compiled_kernel(monkeypatch):
    """gym.make, the vector env and the SB3 adapter step through the compiled step by default:
    with the numpy step made to raise they still step (the timing guards only run on request)."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv
    from flexlaunch_env.sim.core import LauncherCore

    def refuse(*args, **kwargs):
        raise AssertionError("the numpy reference step ran")

    monkeypatch.setattr(LauncherCore, "step_reference", refuse)
    monkeypatch.setattr(LauncherCore, "_step_reference_resetting", refuse)
    single = gym.make("FlexLaunch-v2")
    single.reset(seed=0)
    single.step(np.zeros(1, dtype=np.float32))
    vector = FlexLaunchVectorEnv(num_envs=3)
    vector.reset(seed=0)
    vector.step(np.zeros((3, 1), dtype=np.float32))
    adapter = FlexLaunchSB3VecEnv(2)
    adapter.reset()
    adapter.step(np.zeros((2, 1), dtype=np.float32))
    numpy_env = gym.make("FlexLaunch-v2", backend="numpy")
    numpy_env.reset(seed=0)
    with pytest.raises(AssertionError, match="the numpy reference step ran"):
        numpy_env.step(np.zeros(1, dtype=np.float32))


def test_task_py_reads_no_other_module_of_the_package():
    """The fingerprint covers task.py by its source, which holds only if task.py takes nothing
    from the package's other modules (their constants would go stale unseen)."""
    import ast
    import inspect

    from flexlaunch_env.sim import task

    for node in ast.walk(ast.parse(inspect.getsource(task))):
        if isinstance(node, ast.ImportFrom | ast.Import):
            modules = [node.module or ""] if isinstance(node, ast.ImportFrom) else [alias.name for alias in node.names]
            assert not any(module.startswith("flexlaunch_env") for module in modules), modules


BOUNDS_SCRIPT = """
import numpy as np
from flexlaunch_env.sim.core import LauncherCore, make_config
scenarios = (
    dict(max_rate_deg_s=3.0, observation="full", sensor_angle_noise_rad=1e-3, dispersion=1.0, dispersion_pool=3),
    dict(command="schedule", command_schedule=((0.1, 3.0),), n_bending_modes=2, substeps=3),
)
for options, n in zip(scenarios, (3, 300)):  # 300 envs: the parallel step, its claims and per-thread scratch
    core = LauncherCore(make_config(**options), n)
    core.reset_rows(np.arange(n), list(range(n)))
    rng = np.random.default_rng(0)
    for _ in range(30):  # hard over: the limited sub-steps run; some envs autoreset
        core.step(rng.uniform(-2.0, 2.0, n), rng.uniform(size=n) < 0.1)
    core.autoreset_rows(np.array([0, 2]), np.zeros((n, core.observation_size), np.float32), np.zeros((n, 26)))
print("inside")
"""


def test_the_compiled_step_stays_inside_its_arrays(tmp_path):
    """The compiled code checks no index, and its scratch block is cut into parts by
    ``packing.scratch_offsets``; compiled afresh with numba's bounds checks on, a step through
    every path (limited sub-steps, full observation, noise, dispersion, resets, another mode
    and sub-step count) reads and writes inside its arrays (a part one row short fails here)."""
    environment = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path)}
    result = subprocess.run([sys.executable, "-c", BOUNDS_SCRIPT], env=environment, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0 and "inside" in result.stdout, result.stderr[-2000:]
