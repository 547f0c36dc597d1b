"""`flexlaunch speed`: steps per second of FlexLaunch-v2 against Gymnasium references, in one run.

Timings on a shared machine are noisy, so the claims are ratios to references measured in
the same run: single env >= 1.0x Pendulum-v1, vector env at 4096 envs >= 100x, and the
4096-env vector env's peak traced memory under 200 MB. The cases are timed in interleaved
rounds (each round times every case once, back to back). A case's speed is its best round,
since the machine's noise only ever slows a run; the spread of the per-round ratios shows
how far a verdict depends on the moment.

Beside these (issue #13): the 4096-env vector env on one thread, on every usable thread and on
the default (``threads="auto"``); Gymnasium's numpy ``CartPoleVectorEnv`` at 4096 envs; a
contended phase, in which a child process keeps one core busy (a pure Python spin) while the
4096-env vector env is timed again, against the one-thread speed of the quiet rounds; and
where the kernel stands against this machine's measured limits (matmul GFLOP/s, copy
bandwidth), from the floating-point operations and bytes of one env-step.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from flexlaunch_env.env import FlexLaunchVectorEnv
from flexlaunch_env.model.layout import N_OUTPUTS
from flexlaunch_env.sim import packing
from flexlaunch_env.sim.threads import usable_threads

TARGET_ENVS = 4096  # the vector env size the speed and memory targets are for
VECTOR_SIZES = (1, 64, 1024, TARGET_ENVS)
TARGET_CASE = f"vector_{TARGET_ENVS}"
ROUNDS = 10  # interleaved timing rounds; each case's best counts (the machine's noise only slows)
REPEATS = 3  # timed runs of the standalone measurements (best of)
TARGETS = {
    "single_vs_pendulum": 1.0,
    "vector4096_vs_pendulum": 100.0,
    "vector4096_peak_mb": 200.0,
    "contended_vs_one_thread_quiet": 0.8,  # issue #13: a busy core costs at most 20 % of one quiet thread
    "all_threads_vs_one_quiet": 1.7,  # and the usable threads (two here) give at least 1.7x one, quiet
}
ONE_THREAD, ALL_THREADS = f"{TARGET_CASE}_one_thread", f"{TARGET_CASE}_all_threads"
CARTPOLE_VECTOR = f"cartpole_vector_{TARGET_ENVS}"
SPIN = "while True: pass"  # the contending child process: one core, pure Python


def single_env_stepper(env: gym.Env, steps: int, seed: int = 0) -> Callable[[], float]:
    """A function timing ``steps`` steps of ``env`` (random actions drawn beforehand, reset on
    episode end) and returning the seconds; the env continues from call to call."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)

    def run() -> float:
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return time.perf_counter() - start

    return run


def vector_env_stepper(num_envs: int, steps: int, seed: int = 0, **options: Any) -> Callable[[], float]:
    """A function timing ``steps`` steps of a native vector env (autoresets included)."""
    env = FlexLaunchVectorEnv(num_envs=num_envs, **options)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, num_envs, 1)).astype(np.float32)
    return _batched_stepper(env, actions, seed)


def cartpole_vector_stepper(num_envs: int, steps: int, seed: int = 0) -> Callable[[], float]:
    """A function timing ``steps`` steps of Gymnasium's numpy ``CartPoleVectorEnv`` (4 states)."""
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    actions = np.random.default_rng(seed).integers(0, 2, size=(steps, num_envs))
    return _batched_stepper(CartPoleVectorEnv(num_envs=num_envs), actions, seed)


def _batched_stepper(env: Any, actions: np.ndarray, seed: int) -> Callable[[], float]:
    """Reset ``env`` once; each call steps it through ``actions`` and returns the seconds."""
    env.reset(seed=seed)

    def run() -> float:
        start = time.perf_counter()
        for action in actions:
            env.step(action)
        return time.perf_counter() - start

    return run


def work_per_env_step(num_envs: int = TARGET_ENVS) -> dict[str, float]:
    """Floating-point operations and bytes of one env-step of the compiled step's fast path
    (servo clear of its limits), counted from the packed matrix shapes: 2 flops per
    multiply-add of the products (full-step ZOH, servo step and prediction, sensors, loads),
    and the per-env arrays read and written once (state row, random stream, action, reset
    flag, observation, output row, reward and flags). The member matrices stay in cache across
    a chunk and are not counted; the sub-stepped path of envs near a limit is not either."""
    env = FlexLaunchVectorEnv(num_envs=num_envs)
    core = env.core
    layout = core.kernel_data.layout
    fields = (packing.VEHICLE_STEP_T, packing.SERVO_STEP_T, packing.SERVO_PREDICTION, packing.SENSOR_T, packing.LOADS)
    flops = float(sum(2 * layout[field, 1] * layout[field, 2] for field in fields))
    floats, ints, streams = core.state
    row_bytes = floats.itemsize * floats.shape[1] + ints.itemsize * ints.shape[1] + streams.itemsize * streams.shape[1]
    written = 4 * core.observation_size + 8 * N_OUTPUTS + 8 + 2  # float32 observation, output row, reward, two flags
    return {"flops": flops, "bytes": float(2 * row_bytes + 8 + 1 + written), "n_states": float(core.model.n_states)}


def machine_limits(repeats: int = REPEATS) -> dict[str, float]:
    """This machine's measured limits: float64 matmul GFLOP/s (numpy's BLAS, its own threads,
    n = 1024) and copy bandwidth in GB/s (numpy, one thread, 256 MB arrays; read plus write)."""
    n = 1024
    a, b = np.random.default_rng(0).standard_normal((2, n, n))
    a @ b
    matmul_s = min(_timed(lambda: a @ b) for _ in range(repeats))
    source = np.ones(32 * 1024 * 1024)
    target = np.empty_like(source)
    np.copyto(target, source)
    copy_s = min(_timed(lambda: np.copyto(target, source)) for _ in range(repeats))
    return {"matmul_gflop_s": 2 * n**3 / matmul_s / 1e9, "copy_gb_s": 2 * source.nbytes / copy_s / 1e9}


PARALLEL_PROBE = (  # a child counting for {seconds}, then printing its count
    "import time\nstart = time.perf_counter()\nn = 0\nwhile time.perf_counter() - start < {seconds}:\n    n += 1\nprint(n)"
)


def machine_parallel_scaling(repeats: int = REPEATS, seconds: float = 0.5) -> list[float]:
    """How much this machine gives two processes now: the count a pure Python loop reaches in
    ``seconds`` in two processes at once over one alone (2.0 with two free cores; less while
    something outside this process, here or in the hypervisor, holds a core). The ceiling
    any two-thread speed-up measured in the same run can reach."""
    code = PARALLEL_PROBE.format(seconds=seconds)

    def counts(processes: int) -> int:
        children = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True) for _ in range(processes)]
        return sum(int(child.communicate()[0]) for child in children)

    return [counts(2) / counts(1) for _ in range(repeats)]


def _timed(work: Callable[[], Any]) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


def timed_steps_per_s(env: gym.Env, steps: int, seed: int = 0, repeats: int = REPEATS) -> float:
    """Steps/s of ``env.step``, best of ``repeats`` runs of ``steps`` random-action steps, after
    an untimed warm-up (compiled code loads on first use)."""
    run = single_env_stepper(env, steps, seed)
    run()
    return steps / min(run() for _ in range(repeats))


def single_env_steps_per_s(env_id: str, steps: int, seed: int = 0, **options: Any) -> float:
    """Steps/s through gym.make (all default wrappers)."""
    return timed_steps_per_s(gym.make(env_id, **options), steps, seed)


def logged_env_steps_per_s(steps: int, seed: int = 0) -> float:
    """Steps/s of FlexLaunch-v2 wrapped in the rerun recorder writing an .rrd file."""
    import tempfile

    from flexlaunch_env.tools.rerun_recorder import RerunRecorder

    with tempfile.TemporaryDirectory() as directory:
        env = RerunRecorder(gym.make("FlexLaunch-v2"), path=Path(directory) / "speed.rrd")
        rate = timed_steps_per_s(env, steps, seed)
        env.close()
        return rate


def interleaved_rates(
    cases: dict[str, tuple[Callable[[], float], int]],
    rounds: int,
    after_round: Callable[[int, dict[str, list[float]]], None] | None = None,
) -> dict[str, list[float]]:
    """Units/s of every case in each of ``rounds`` rounds; a round times every case once, back
    to back, so the ratios within a round compare like machine conditions. ``cases`` maps a
    name to (timing function, units per call); each is warmed up untimed first.
    ``after_round(index, rates)`` is called after each round (progress)."""
    for run, _ in cases.values():
        run()
    rates: dict[str, list[float]] = {name: [] for name in cases}
    for round_index in range(rounds):
        for name, (run, units) in cases.items():
            rates[name].append(units / run())
        if after_round is not None:
            after_round(round_index, rates)
    return rates


def ratio_spread(numerator: list[float], denominator: list[float]) -> dict[str, float]:
    """Minimum, median and maximum of the per-round ratios."""
    ratios = np.asarray(numerator) / np.asarray(denominator)
    return {"min": float(ratios.min()), "median": float(np.median(ratios)), "max": float(ratios.max())}


def vector_env_peak_memory_mb(num_envs: int, steps: int = 50) -> float:
    """Peak traced allocation while building and stepping a vector env (tracemalloc)."""
    tracemalloc.start()
    env = FlexLaunchVectorEnv(num_envs=num_envs)
    env.reset(seed=0)
    actions = np.zeros((num_envs, 1), dtype=np.float32)
    for _ in range(steps):
        env.step(actions)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1e6


def run_speed(steps: int = 2000, vector_steps: int = 300, rounds: int = ROUNDS, progress: bool = True) -> dict[str, Any]:
    """All measurements of ``flexlaunch speed``, timed in ``rounds`` interleaved rounds of
    ``steps`` single-env and ``vector_steps`` vector-env steps. Short rounds, many of them: a
    round is then less likely to be hit by the machine's noise. Under random actions most
    episodes diverge within a few hundred steps (4096 envs: about 4000 episode ends per 300
    steps), so every round includes autoresets."""
    if rounds < 1 or steps < 1 or vector_steps < 1:
        raise ValueError(f"rounds, steps and vector_steps must be positive, got {rounds}, {steps}, {vector_steps}")

    def say(message: str) -> None:
        if progress:
            print(message, flush=True)

    say("[1/5] building Pendulum-v1, CartPole-v1, FlexLaunch-v2 (gym.make), the vector envs and CartPoleVectorEnv")
    cases: dict[str, tuple[Callable[[], float], int]] = {
        "pendulum": (single_env_stepper(gym.make("Pendulum-v1"), steps), steps),
        "cartpole": (single_env_stepper(gym.make("CartPole-v1"), steps), steps),
        "flexlaunch": (single_env_stepper(gym.make("FlexLaunch-v2"), steps), steps),
    }
    for n in VECTOR_SIZES:
        n_steps = max(vector_steps, steps) if n == 1 else vector_steps
        cases[f"vector_{n}"] = (vector_env_stepper(n, n_steps), n * n_steps)
    units = TARGET_ENVS * vector_steps
    threads = usable_threads()
    cases[ONE_THREAD] = (vector_env_stepper(TARGET_ENVS, vector_steps, threads=1), units)
    if threads > 1:
        cases[ALL_THREADS] = (vector_env_stepper(TARGET_ENVS, vector_steps, threads=threads), units)
    cases[CARTPOLE_VECTOR] = (cartpole_vector_stepper(TARGET_ENVS, vector_steps), units)
    say(f"[2/5] {rounds} quiet rounds, each timing every case once")

    def progress_line(round_index: int, rates: dict[str, list[float]]) -> None:
        ratio = rates[TARGET_CASE][-1] / rates["pendulum"][-1]
        say(f"  round {round_index + 1}/{rounds}: vector env ({TARGET_ENVS} envs) at {ratio:.0f}x Pendulum-v1")

    rates = interleaved_rates(cases, rounds, progress_line)
    contended_rounds = max(3, rounds // 2)
    say(f"[3/5] {contended_rounds} contended rounds: a child process keeps one core busy")
    contended_cases = {name: cases[name] for name in (TARGET_CASE, ONE_THREAD)}
    spinner = subprocess.Popen([sys.executable, "-c", SPIN])
    try:
        time.sleep(0.5)  # the spinner is running before the first round
        contended = interleaved_rates(contended_cases, contended_rounds)
    finally:
        spinner.kill()
        spinner.wait()
    best = {name: max(values) for name, values in rates.items()}
    results: dict[str, Any] = {
        "pendulum_v1_steps_per_s": best["pendulum"],
        "cartpole_v1_steps_per_s": best["cartpole"],
        "flexlaunch_steps_per_s": best["flexlaunch"],
        "vector_steps_per_s": {str(n): best[f"vector_{n}"] for n in VECTOR_SIZES},
        "usable_threads": threads,
        "vector4096_one_thread_steps_per_s": best[ONE_THREAD],
        "vector4096_all_threads_steps_per_s": best.get(ALL_THREADS),
        "cartpole_vector4096_steps_per_s": best[CARTPOLE_VECTOR],
        "vector4096_contended_steps_per_s": max(contended[TARGET_CASE]),
        "vector4096_contended_one_thread_steps_per_s": max(contended[ONE_THREAD]),
        "rounds": rounds,
        "contended_rounds": contended_rounds,
        "rates_per_round": rates,
        "contended_rates_per_round": contended,
    }
    say(f"[4/5] peak memory of the {TARGET_ENVS}-env vector env; rerun logging overhead")
    results["vector4096_peak_mb"] = vector_env_peak_memory_mb(TARGET_ENVS)
    try:
        results["flexlaunch_logged_steps_per_s"] = logged_env_steps_per_s(steps)
        unlogged = single_env_steps_per_s("FlexLaunch-v2", steps)  # timed alike: best of REPEATS
        results["logging_slowdown"] = unlogged / results["flexlaunch_logged_steps_per_s"]
    except ImportError:
        results["logging_slowdown"] = None
    say("[5/5] this machine's limits (matmul, copy bandwidth, two-process scaling) and the kernel's work per env-step")
    work = work_per_env_step()
    limits = machine_limits()
    scaling = machine_parallel_scaling()
    results["machine_two_process_scaling"] = {"min": min(scaling), "median": float(np.median(scaling)), "max": max(scaling)}
    rate = results["vector_steps_per_s"][str(TARGET_ENVS)]
    results["roofline"] = {
        "flops_per_env_step": work["flops"],
        "bytes_per_env_step": work["bytes"],
        **limits,
        "kernel_gflop_s": work["flops"] * rate / 1e9,
        "kernel_gb_s": work["bytes"] * rate / 1e9,
        "fraction_of_matmul": work["flops"] * rate / 1e9 / limits["matmul_gflop_s"],
        "fraction_of_copy_bandwidth": work["bytes"] * rate / 1e9 / limits["copy_gb_s"],
    }
    pendulum = results["pendulum_v1_steps_per_s"]
    one_thread = best[ONE_THREAD]
    results["ratios"] = {
        "single_vs_pendulum": results["flexlaunch_steps_per_s"] / pendulum,
        "vector4096_vs_pendulum": rate / pendulum,
        "vector4096_vs_cartpole_vector4096": rate / best[CARTPOLE_VECTOR],
        "contended_vs_one_thread_quiet": results["vector4096_contended_steps_per_s"] / one_thread,
        "all_threads_vs_one_quiet": best[ALL_THREADS] / one_thread if threads > 1 else None,
        "auto_vs_one_thread_quiet": rate / one_thread,
        "contended_auto_vs_one_thread": results["vector4096_contended_steps_per_s"] / max(contended[ONE_THREAD]),
    }
    spread = {
        "single_vs_pendulum": ratio_spread(rates["flexlaunch"], rates["pendulum"]),
        "vector4096_vs_pendulum": ratio_spread(rates[TARGET_CASE], rates["pendulum"]),
        "vector4096_vs_cartpole_vector4096": ratio_spread(rates[TARGET_CASE], rates[CARTPOLE_VECTOR]),
        "auto_vs_one_thread_quiet": ratio_spread(rates[TARGET_CASE], rates[ONE_THREAD]),
        # each contended round against the quiet rounds' best one-thread speed
        "contended_vs_one_thread_quiet": ratio_spread(contended[TARGET_CASE], [one_thread] * contended_rounds),
        # the default against the best fixed choice under contention, round by round
        "contended_auto_vs_one_thread": ratio_spread(contended[TARGET_CASE], contended[ONE_THREAD]),
    }
    if threads > 1:
        spread["all_threads_vs_one_quiet"] = ratio_spread(rates[ALL_THREADS], rates[ONE_THREAD])
    results["ratio_spread_per_round"] = spread
    results["targets"] = TARGETS
    ratios = results["ratios"]
    results["targets_met"] = {
        "single_vs_pendulum": ratios["single_vs_pendulum"] >= TARGETS["single_vs_pendulum"],
        "vector4096_vs_pendulum": ratios["vector4096_vs_pendulum"] >= TARGETS["vector4096_vs_pendulum"],
        "vector4096_peak_mb": results["vector4096_peak_mb"] < TARGETS["vector4096_peak_mb"],
        "contended_vs_one_thread_quiet": ratios["contended_vs_one_thread_quiet"] >= TARGETS["contended_vs_one_thread_quiet"],
        "all_threads_vs_one_quiet": (  # best rounds, as every target; the per-round spread is reported
            None if threads == 1 else ratios["all_threads_vs_one_quiet"] >= TARGETS["all_threads_vs_one_quiet"]
        ),
    }
    return results


def format_speed(results: dict[str, Any]) -> str:
    pendulum = results["pendulum_v1_steps_per_s"]
    lines = ["| case | steps/s | x Pendulum-v1 |", "|---|---:|---:|"]
    rows = [
        ("Pendulum-v1 (gym.make)", pendulum),
        ("CartPole-v1 (gym.make)", results["cartpole_v1_steps_per_s"]),
        ("FlexLaunch-v2 (gym.make)", results["flexlaunch_steps_per_s"]),
    ]
    rows += [(f"FlexLaunch vector env, {n} envs", value) for n, value in results["vector_steps_per_s"].items()]
    rows.append((f"FlexLaunch vector env, {TARGET_ENVS} envs, threads=1", results["vector4096_one_thread_steps_per_s"]))
    if results["vector4096_all_threads_steps_per_s"] is not None:
        threads = results["usable_threads"]
        rows.append(
            (f"FlexLaunch vector env, {TARGET_ENVS} envs, threads={threads}", results["vector4096_all_threads_steps_per_s"])
        )
    rows.append((f"CartPoleVectorEnv (numpy), {TARGET_ENVS} envs", results["cartpole_vector4096_steps_per_s"]))
    rows.append((f"FlexLaunch vector env, {TARGET_ENVS} envs, one core busy", results["vector4096_contended_steps_per_s"]))
    rows.append(
        (
            f"FlexLaunch vector env, {TARGET_ENVS} envs, threads=1, one core busy",
            results["vector4096_contended_one_thread_steps_per_s"],
        )
    )
    lines += [f"| {name} | {value:,.0f} | {value / pendulum:.2f} |" for name, value in rows]
    lines.append(
        f"\nbest of {results['rounds']} interleaved rounds per case ({results['contended_rounds']} with one core busy);"
        " the ratio within each round (min / median / max):"
    )
    for key, spread in results["ratio_spread_per_round"].items():
        best = results["ratios"].get(key)
        best_text = f" (best rounds: {best:.2f})" if best is not None else ""
        lines.append(f"  {key}: {spread['min']:.2f} / {spread['median']:.2f} / {spread['max']:.2f}{best_text}")
    roofline = results["roofline"]
    lines.append(
        f"kernel work per env-step: {roofline['flops_per_env_step']:.0f} flops, {roofline['bytes_per_env_step']:.0f} bytes;"
        f" at {TARGET_ENVS} envs {roofline['kernel_gflop_s']:.1f} GFLOP/s ({100 * roofline['fraction_of_matmul']:.0f} % of"
        f" numpy matmul, {roofline['matmul_gflop_s']:.1f}) and {roofline['kernel_gb_s']:.1f} GB/s"
        f" ({100 * roofline['fraction_of_copy_bandwidth']:.0f} % of copy bandwidth, {roofline['copy_gb_s']:.1f})"
    )
    lines.append(f"peak memory, {TARGET_ENVS}-env vector env: {results['vector4096_peak_mb']:.1f} MB (target < 200 MB)")
    if results.get("logging_slowdown") is not None:
        lines.append(f"rerun recording (every step, .rrd file): {results['logging_slowdown']:.2f}x slower than unlogged stepping")
    scaling = results["machine_two_process_scaling"]
    lines.append(
        f"this machine, two processes of a pure Python loop against one: {scaling['min']:.2f} / {scaling['median']:.2f} /"
        f" {scaling['max']:.2f} (min / median / max; 2.00 with two free cores: the ceiling of a two-thread speed-up)"
    )
    verdict = {True: "met", False: "NOT met", None: "n/a (one usable thread)"}
    met = ", ".join(f"{key}: {verdict[value]}" for key, value in results["targets_met"].items())
    lines.append(f"targets: {met}")
    return "\n".join(lines)


def write_speed_json(results: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2) + "\n")
