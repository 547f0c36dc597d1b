"""`flexlaunch speed`: steps per second of FlexLaunch-v0 against Gymnasium references, in one run.

Timings on a shared machine are noisy, so the claims are ratios to Pendulum-v1 measured in
the same run: single env >= 1.0x Pendulum-v1, vector env at 4096 envs >= 100x, and the
4096-env vector env's peak traced memory under 200 MB.
"""

from __future__ import annotations

import json
import math
import time
import tracemalloc
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v0
from flexlaunch_env.env import FlexLaunchVectorEnv

VECTOR_SIZES = (1, 64, 1024, 4096)
REPEATS = 3  # timed runs per measurement; the best counts (the machine's noise only slows)
TARGETS = {"single_vs_pendulum": 1.0, "vector4096_vs_pendulum": 100.0, "vector4096_peak_mb": 200.0}


def timed_steps_per_s(env: gym.Env, steps: int, seed: int = 0, repeats: int = REPEATS) -> float:
    """Steps/s of ``env.step`` with random actions drawn beforehand, resetting on episode end;
    the best of ``repeats`` timed runs after an untimed warm-up (compiled code loads on first use)."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    best_s = math.inf
    for repeat in range(repeats + 1):
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        if repeat > 0:
            best_s = min(best_s, time.perf_counter() - start)
    return steps / best_s


def single_env_steps_per_s(env_id: str, steps: int, seed: int = 0, **options: Any) -> float:
    """Steps/s through gym.make (all default wrappers)."""
    return timed_steps_per_s(gym.make(env_id, **options), steps, seed)


def logged_env_steps_per_s(steps: int, seed: int = 0) -> float:
    """Steps/s of FlexLaunch-v0 wrapped in the rerun recorder writing an .rrd file."""
    import tempfile

    from flexlaunch_env.rerun_recorder import RerunRecorder

    with tempfile.TemporaryDirectory() as directory:
        env = RerunRecorder(gym.make("FlexLaunch-v0"), path=Path(directory) / "speed.rrd")
        rate = timed_steps_per_s(env, steps, seed)
        env.close()
        return rate


def vector_env_steps_per_s(num_envs: int, steps: int, seed: int = 0, repeats: int = REPEATS) -> float:
    """Env-steps/s of the native vector env (num_envs x steps), autoresets included; best of
    ``repeats`` timed runs after an untimed warm-up."""
    env = FlexLaunchVectorEnv(num_envs=num_envs)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, num_envs, 1)).astype(np.float32)
    env.reset(seed=seed)
    best_s = math.inf
    for repeat in range(repeats + 1):
        start = time.perf_counter()
        for action in actions:
            env.step(action)
        if repeat > 0:
            best_s = min(best_s, time.perf_counter() - start)
    return num_envs * steps / best_s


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


def run_speed(steps: int = 5000, vector_steps: int = 1100, progress: bool = True) -> dict[str, Any]:
    """All measurements of ``flexlaunch speed``. The default vector run is longer than one
    10 s episode (1000 steps), so the all-at-once autoreset is in the timing."""

    def say(message: str) -> None:
        if progress:
            print(message, flush=True)

    results: dict[str, Any] = {}
    say("[1/4] Pendulum-v1 and CartPole-v1 (references)")
    results["pendulum_v1_steps_per_s"] = single_env_steps_per_s("Pendulum-v1", steps)
    results["cartpole_v1_steps_per_s"] = single_env_steps_per_s("CartPole-v1", steps)
    say("[2/4] FlexLaunch-v0 through gym.make (4 bending modes, sloshing, gyro, moderate turbulence)")
    results["flexlaunch_v0_steps_per_s"] = single_env_steps_per_s("FlexLaunch-v0", steps)
    say(f"[3/4] native vector env at {VECTOR_SIZES} envs")
    results["vector_steps_per_s"] = {
        str(n): vector_env_steps_per_s(n, max(vector_steps, steps) if n == 1 else vector_steps) for n in VECTOR_SIZES
    }
    say("[4/4] peak memory of the 4096-env vector env; rerun logging overhead")
    results["vector4096_peak_mb"] = vector_env_peak_memory_mb(4096)
    try:
        results["flexlaunch_v0_logged_steps_per_s"] = logged_env_steps_per_s(steps)
        results["logging_slowdown"] = results["flexlaunch_v0_steps_per_s"] / results["flexlaunch_v0_logged_steps_per_s"]
    except ImportError:
        results["logging_slowdown"] = None
    pendulum = results["pendulum_v1_steps_per_s"]
    results["ratios"] = {
        "single_vs_pendulum": results["flexlaunch_v0_steps_per_s"] / pendulum,
        "vector4096_vs_pendulum": results["vector_steps_per_s"]["4096"] / pendulum,
    }
    results["targets"] = TARGETS
    results["targets_met"] = {
        "single_vs_pendulum": results["ratios"]["single_vs_pendulum"] >= TARGETS["single_vs_pendulum"],
        "vector4096_vs_pendulum": results["ratios"]["vector4096_vs_pendulum"] >= TARGETS["vector4096_vs_pendulum"],
        "vector4096_peak_mb": results["vector4096_peak_mb"] < TARGETS["vector4096_peak_mb"],
    }
    return results


def format_speed(results: dict[str, Any]) -> str:
    pendulum = results["pendulum_v1_steps_per_s"]
    lines = ["| case | steps/s | x Pendulum-v1 |", "|---|---:|---:|"]
    rows = [
        ("Pendulum-v1 (gym.make)", pendulum),
        ("CartPole-v1 (gym.make)", results["cartpole_v1_steps_per_s"]),
        ("FlexLaunch-v0 (gym.make)", results["flexlaunch_v0_steps_per_s"]),
    ]
    rows += [(f"FlexLaunch vector env, {n} envs", value) for n, value in results["vector_steps_per_s"].items()]
    lines += [f"| {name} | {value:,.0f} | {value / pendulum:.2f} |" for name, value in rows]
    lines.append(f"\npeak memory, 4096-env vector env: {results['vector4096_peak_mb']:.1f} MB (target < 200 MB)")
    if results.get("logging_slowdown") is not None:
        lines.append(f"rerun recording (every step, .rrd file): {results['logging_slowdown']:.2f}x slower than unlogged stepping")
    met = ", ".join(f"{key}: {'met' if value else 'NOT met'}" for key, value in results["targets_met"].items())
    lines.append(f"targets: {met}")
    return "\n".join(lines)


def write_speed_json(results: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2) + "\n")
