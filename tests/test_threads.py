"""The thread count of a large batch's step (threads.py): chosen by timing, overridable, and
never a cause of different results."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from flexlaunch_env.env import FlexLaunchVectorEnv
from flexlaunch_env.sim import threads
from flexlaunch_env.sim.core import LauncherCore, StepResult, make_config
from flexlaunch_env.sim.threads import ThreadTuner


def fly(tuner: ThreadTuner, seconds_per_step, steps: int) -> list[int]:
    """Steps of a tuner against a fake machine whose step takes ``seconds_per_step(count, step)``."""
    now = [0.0]
    tuner.clock = lambda: now[0]
    chosen = []
    for step in range(steps):
        count = tuner.choose()
        start = tuner.clock()
        now[0] += seconds_per_step(count, step)
        tuner.record(count, tuner.clock() - start)
        chosen.append(count)
    return chosen


@pytest.mark.parametrize(
    "busy",
    [{1: 1.0, 2: 5.0}, {1: 1.0, 2: 10.0}, {1: 1.0, 2: 10.0, 4: 20.0}],
    ids=["two 5x slower", "two 10x slower", "two and four slower"],
)
def test_the_tuner_runs_the_fastest_count_and_probes_within_its_budget(busy):
    """Quiet: the most threads win. Busy (one core held): the tuner moves to one thread within a
    few steps, and its probes of the slow counts together cost at most PROBE_BUDGET of the time.
    Freed again: it is back on the fastest count at its next probe."""
    quiet = {count: 0.55 ** (count.bit_length() - 1) for count in busy}

    def machine(count: int, step: int) -> float:
        return (busy if 2000 <= step < 12000 else quiet)[count]

    tuner = ThreadTuner(tuple(busy))
    chosen = np.array(fly(tuner, machine, 18000))
    fastest = max(busy)
    assert (chosen[100:2000] == fastest).mean() > 0.9
    busy_steps = chosen[2010:12000]
    assert (busy_steps == 1).mean() > 0.95
    spent = sum(busy[count] for count in busy_steps)
    assert spent / (busy_steps.size * busy[1]) - 1.0 < 1.2 * threads.PROBE_BUDGET
    back = 12000 + int(np.argmax(chosen[12000:] == fastest))
    assert back - 12000 <= threads.MAX_PROBE_INTERVAL
    assert (chosen[back + 10 :] == fastest).mean() > 0.9


def test_one_hiccup_does_not_move_the_tuner():
    """A single 20x step of the leading count (a page fault, a context switch) moves nothing:
    after it, one thread runs only as the budgeted probe (one step in 1 / PROBE_BUDGET)."""
    tuner = ThreadTuner((1, 2))
    chosen = np.array(fly(tuner, lambda count, step: (20.0 if step == 500 else 0.5) if count == 2 else 1.0, 700))
    assert (chosen[501:700] == 1).sum() <= 199 * threads.PROBE_BUDGET + 1


def test_a_fixed_count_is_the_only_candidate():
    assert ThreadTuner.for_setting(1).counts == (1,)
    assert ThreadTuner.for_setting("auto").counts == threads.candidate_counts(threads.usable_threads())
    assert threads.candidate_counts(1) == (1,) and threads.candidate_counts(6) == (1, 2, 4, 6)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "two", True, threads.usable_threads() + 1])
def test_bad_thread_counts_raise_naming_the_range(bad):
    with pytest.raises(ValueError, match=r'threads = .*; choose "auto" or a whole number in \[1, \d+\]'):
        make_config(threads=bad)


def test_the_thread_option_reaches_every_batched_env():
    """``threads=`` on the vector env, the SB3 adapter and its mixture sets the batch's tuner."""
    from flexlaunch_env.sb3 import FlexLaunchSB3VecEnv

    assert FlexLaunchVectorEnv(num_envs=300, threads=1).core.thread_tuner.counts == (1,)
    assert FlexLaunchSB3VecEnv(300, threads=1).core.thread_tuner.counts == (1,)
    mixture = FlexLaunchSB3VecEnv.mixture([{"sensor": "ideal"}, {}], 2, threads=1)
    assert all(core.thread_tuner.counts == (1,) for core in mixture.cores)
    with pytest.raises(ValueError, match=r"threads = 0"):
        FlexLaunchSB3VecEnv(4, threads=0)


def _trajectory(**options) -> list[tuple[np.ndarray, np.ndarray]]:
    vector = FlexLaunchVectorEnv(num_envs=300, command="random_step", episode_length_s=0.3, dispersion=1.0, **options)
    vector.reset(seed=1)
    rng = np.random.default_rng(0)
    return [vector.step(rng.uniform(-1.2, 1.2, (300, 1)))[:2] for _ in range(40)]


def test_results_do_not_depend_on_the_thread_setting():
    """A 300-env batch with autoresets, a dispersion pool and hard-over actions, stepped on one
    thread, on every usable thread and on the tuner's choice: observations bit-identical,
    rewards within 2 units in the last place. Seen on an AMD EPYC machine with the other core
    busy (a full test run beside training): one reward of 300 one ulp apart, the observations
    equal (not reproduced in the 6 runs after it, so its cause, presumably a row evaluated in a
    chunk of another width, is not pinned down)."""
    runs = [_trajectory(threads=setting) for setting in (1, threads.usable_threads(), "auto")]
    for other in runs[1:]:
        for (obs_a, reward_a), (obs_b, reward_b) in zip(runs[0], other, strict=True):
            np.testing.assert_array_equal(obs_a, obs_b)
            np.testing.assert_array_max_ulp(reward_a, reward_b, maxulp=2)


def test_a_worker_that_runs_the_others_chunks_gives_the_same_step():
    """The parallel step with two workers on one thread: the first worker runs its own range,
    then claims all of the second's (the path a thread slowed by another process leaves to the
    others). The step equals the one-thread kernel's bit for bit."""
    cores = []
    for _ in range(2):
        core = LauncherCore(make_config(dispersion=1.0, dispersion_pool=3), 512)
        core.reset_rows(np.arange(512), list(range(512)))
        cores.append(core)
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for step in range(30):
            actions = np.full(512, 0.9 if step % 10 < 5 else -0.9)
            resetting = np.zeros(512, dtype=bool)
            results = []
            for core, parallel in zip(cores, (False, True), strict=True):
                result = StepResult(
                    np.empty((512, core.observation_size), dtype=np.float32),
                    np.empty((512, 26)),
                    np.empty(512),
                    np.empty(512, dtype=np.bool_),
                    np.empty(512, dtype=np.bool_),
                )
                if parallel:
                    core._parallel_step(actions, resetting, *result, 2)
                else:
                    core._serial_step(actions, resetting, *result)
                results.append(result)
            for a, b in zip(*results, strict=True):
                np.testing.assert_array_equal(a, b)
    finally:
        numba.set_num_threads(previous)


def test_a_slow_first_call_does_not_keep_the_tuner_off_a_count():
    """The first call of a count starts numba's threads (milliseconds): it is not timed, so two
    fast threads lead from the start instead of after a long probe interval."""
    tuner = ThreadTuner((1, 2))
    calls = {1: 0, 2: 0}

    def machine(count: int, step: int) -> float:
        calls[count] += 1
        return 100.0 if calls[count] == 1 else {1: 1.0, 2: 0.55}[count]

    chosen = np.array(fly(tuner, machine, 200))
    assert (chosen[10:] == 2).mean() > 0.9


def test_numbas_count_is_set_again_when_other_code_changed_it(monkeypatch):
    """numba's thread count is one setting per Python thread, shared by every batch: a tuner that
    ran on 2 threads sets 2 again after something else set 1 (it does not trust a cached value)."""
    current = {"threads": 2}
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: current["threads"])
    monkeypatch.setattr(threads.numba, "set_num_threads", lambda count: current.update(threads=count))
    seen = []
    tuner = ThreadTuner((2,))
    tuner.run(lambda *a: None, lambda *a: seen.append(current["threads"]))
    current["threads"] = 1  # another batch, or the user
    tuner.run(lambda *a: None, lambda *a: seen.append(current["threads"]))
    assert seen == [2, 2]


def test_usable_threads_without_an_affinity_call(monkeypatch):
    """Platforms without os.sched_getaffinity (macOS, Windows) count the CPUs instead."""
    monkeypatch.delattr(threads.os, "sched_getaffinity", raising=False)
    assert 1 <= threads.usable_threads() <= max(1, threads.os.cpu_count() or 1)


def test_a_count_pickled_on_a_larger_machine_is_clamped_with_a_warning(monkeypatch):
    monkeypatch.setattr(threads, "usable_threads", lambda: 1)
    with pytest.warns(UserWarning, match="threads = 2 pickled on another machine; 1 usable here"):
        assert ThreadTuner.for_setting(2, clamp=True).counts == (1,)
    with pytest.raises(ValueError, match="threads = 2"):
        ThreadTuner.for_setting(2)


def test_model_building_on_one_blas_thread_gives_the_same_model():
    """Protects one_blas_thread's claim: building the dispersion pool with BLAS on one thread
    (LauncherCore does) gives the matrices the default thread pool gives to rounding, so the
    speed-up (an 86-DOF eigh 80-120 ms against 1-2 ms with a busy core) changes no result beyond
    it. Bit-identical on one machine; on another (OpenBLAS Haswell kernels, AMD EPYC) the
    eigenvectors and the discrete phi differ by up to 6e-9 of their largest entry, so the test
    holds 1e-7 of it."""
    from threadpoolctl import threadpool_limits

    from flexlaunch_env.sim.plant import actuator_limits, build_member, build_members

    config = make_config(dispersion=1.0, dispersion_pool=3)
    core = LauncherCore(config, 1)  # built on one BLAS thread
    limits = actuator_limits(core.vehicle, config.plant)
    build_member.cache_clear()
    with threadpool_limits(limits=2, user_api="blas"):
        again = build_members(core.vehicle, config.plant, limits)
    build_member.cache_clear()
    for ours, theirs in zip(core.members, again, strict=True):
        assert ours is not theirs
        for mine, pools in (
            (ours.simulator.phi, theirs.simulator.phi),
            (ours.loads.stacked, theirs.loads.stacked),
            (ours.model.modes.shapes, theirs.model.modes.shapes),
        ):
            np.testing.assert_allclose(mine, pools, rtol=0.0, atol=1e-7 * np.max(np.abs(mine)))
