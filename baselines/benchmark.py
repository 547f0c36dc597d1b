"""``flexlaunch benchmark``: controllers side by side on the paper's scenario matrix.

Every controller flies the same N seeded episodes per scenario (the same turbulence, since
the turbulence stream depends only on the seed), through the native vector env, with the
paper's 2 deg step. Metrics per episode, then mean and 95 % confidence interval over the
stable episodes (Student t; Wilson interval for the stable fraction).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import scipy.stats

from flexlaunch_env.env import FlexLaunchVectorEnv, bind_controller

SETTLING_BAND = 0.05  # settled when |theta_cmd - theta| stays within 5 % of the step


class Controller(Protocol):
    name: str

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


METRICS = {
    "itae_deg_s2": "ITAE, int t abs(e) dt (deg s^2)",
    "rms_error_deg": "RMS pitch error (deg)",
    "overshoot_pct": "overshoot (% of step)",
    "settling_time_s": "settling time, 5 % band (s)",
    "peak_eps_deg": "peak abs(eps_T) (deg)",
    "peak_eps_rate_deg_s": "peak abs(eps_T_dot) (deg/s)",
    "rate_limit_time_s": "time on the rate limit (s)",
    "peak_actuator_moment_n_m": "peak actuator moment I_e eps_ddot (N m)",
    "peak_deflection_mm": "peak deflection (mm)",
    "peak_load_fraction": "peak bending moment / yield moment",
}


@dataclass
class EpisodeBatch:
    """Per-episode results of one controller on one scenario, arrays of shape (n_episodes,)."""

    stable: np.ndarray
    metrics: dict[str, np.ndarray]
    trace: dict[str, np.ndarray]  # time histories of episode 0, for plots
    linear_loop_stable: bool | None = None  # the bound controller on the nominal sampled linear model


def run_episodes(controller: Controller, scenario: dict[str, Any], n_episodes: int, seed: int) -> EpisodeBatch:
    """Fly ``n_episodes`` of one scenario in one batch; episode i uses seed + i."""
    env = FlexLaunchVectorEnv(num_envs=n_episodes, **scenario)
    controller = bind_controller(controller, env)
    observation, _ = env.reset(seed=seed)
    dt, steps = env.config.plant.dt_s, env.config.max_steps
    step_rad = math.radians(env.config.task.pitch_command_deg)
    alive = np.ones(n_episodes, dtype=bool)
    stable = np.ones(n_episodes, dtype=bool)
    sums = {key: np.zeros(n_episodes) for key in ("itae", "square", "rate_time", "duration")}
    peaks = {key: np.zeros(n_episodes) for key in ("theta", "eps", "eps_rate", "moment", "deflection", "load")}
    last_outside = np.zeros(n_episodes)
    trace: dict[str, list[float]] = {
        key: [] for key in ("time_s", "theta_deg", "theta_cmd_deg", "eps_deg", "eps_cmd_deg", "theta_meas_deg")
    }
    state, episode_start = None, np.ones(n_episodes, dtype=bool)
    for _ in range(steps):
        action, state = controller.predict(observation, state, episode_start, deterministic=True)
        episode_start[:] = False
        observation, _, terminated, truncated, info = env.step(action)
        _accumulate(info, alive, sums, peaks, last_outside, dt, step_rad)
        if alive[0]:
            _record_trace(trace, info)
        stable &= ~(terminated & alive)
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    metrics = {
        "itae_deg_s2": np.degrees(sums["itae"]),
        "rms_error_deg": np.degrees(np.sqrt(sums["square"] / np.maximum(sums["duration"], dt))),
        "overshoot_pct": 100.0 * np.maximum(peaks["theta"] - step_rad, 0.0) / step_rad,
        "settling_time_s": last_outside,
        "peak_eps_deg": np.degrees(peaks["eps"]),
        "peak_eps_rate_deg_s": np.degrees(peaks["eps_rate"]),
        "rate_limit_time_s": sums["rate_time"],
        "peak_actuator_moment_n_m": peaks["moment"],
        "peak_deflection_mm": 1000.0 * peaks["deflection"],
        "peak_load_fraction": peaks["load"],
    }
    traces = {key: np.array(values) for key, values in trace.items()}
    return EpisodeBatch(stable, metrics, traces, linear_loop_stable(controller, env))


def _accumulate(
    info: dict[str, np.ndarray],
    alive: np.ndarray,
    sums: dict[str, np.ndarray],
    peaks: dict[str, np.ndarray],
    last_outside: np.ndarray,
    dt: float,
    step_rad: float,
) -> None:
    error = np.abs(info["theta_cmd_rad"] - info["theta_rad"])
    time_s = info["time_s"]
    live = alive.astype(float)
    sums["itae"] += live * time_s * error * dt
    sums["square"] += live * error**2 * dt
    sums["duration"] += live * dt
    sums["rate_time"] += live * info["time_on_rate_limit_s"]
    for key, signal in (
        ("theta", info["theta_rad"]),
        ("eps", np.abs(info["eps_rad"])),
        ("eps_rate", np.abs(info["eps_dot_rad_s"])),
        ("moment", np.abs(info["engine_moment_n_m"])),
        ("deflection", info["peak_deflection_m"]),
        ("load", info["load_fraction"]),
    ):
        peaks[key] = np.where(alive, np.maximum(peaks[key], signal), peaks[key])
    outside = alive & (error > SETTLING_BAND * step_rad)
    last_outside[outside] = time_s[outside]


def _record_trace(trace: dict[str, list[float]], info: dict[str, np.ndarray]) -> None:
    trace["time_s"].append(float(info["time_s"][0]))
    trace["theta_deg"].append(math.degrees(info["theta_rad"][0]))
    trace["theta_cmd_deg"].append(math.degrees(info["theta_cmd_rad"][0]))
    trace["eps_deg"].append(math.degrees(info["eps_rad"][0]))
    trace["eps_cmd_deg"].append(math.degrees(info["eps_cmd_rad"][0]))
    trace["theta_meas_deg"].append(math.degrees(info["theta_meas_rad"][0]))


def linear_loop_stable(controller: Any, env: Any) -> bool | None:
    """Closed-loop stability of a bound linear controller on the env's nominal model, sampled
    at the env's control period; None for controllers that are not linear."""
    from baselines.filtered_pd import FilteredPDController, closed_loop_is_stable
    from baselines.lqg import LQGController, closed_loop_spectral_radius
    from baselines.pd import PDController

    core = env.unwrapped.core
    if isinstance(controller, LQGController) and controller.gains is not None:
        simulator = core.simulator
        return closed_loop_spectral_radius(controller.gains, simulator.phi, simulator.gamma[:, 0], core.model.C) < 1.0
    if isinstance(controller, PDController):
        gains, shaping = (controller.kp, controller.kd_s), None
    elif isinstance(controller, FilteredPDController):
        gains, shaping = (controller.design.kp, controller.design.kd_s), controller.design.discrete_filter()
    else:
        return None
    return closed_loop_is_stable(core.model, gains[0], gains[1], shaping, core.control_settings.dt_s)


def summarise(batch: EpisodeBatch) -> dict[str, Any]:
    """Mean and 95 % CI of every metric over the stable episodes; Wilson CI of the stable fraction."""
    n, k = batch.stable.size, int(batch.stable.sum())
    summary: dict[str, Any] = {"episodes": n, "stable": k, "stable_fraction": k / n, "stable_ci95": list(_wilson(k, n))}
    for key, values in batch.metrics.items():
        summary[key] = _mean_ci(values[batch.stable])
    return summary


def _mean_ci(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"mean": math.nan, "ci95": math.nan}
    if values.size == 1:
        return {"mean": float(values[0]), "ci95": math.nan}
    half = scipy.stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size)
    return {"mean": float(values.mean()), "ci95": float(half)}


def _wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    p = k / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def run_benchmark(
    controllers: list[Controller], scenarios: dict[str, dict[str, Any]], n_episodes: int, seed: int = 1000, progress: bool = True
) -> dict[str, Any]:
    """Every controller on every scenario; returns {scenario: {controller: summary}} plus traces."""
    results: dict[str, Any] = {"scenarios": {}, "traces": {}, "n_episodes": n_episodes, "seed": seed}
    start = time.perf_counter()
    total = len(scenarios) * len(controllers)
    done = 0
    for scenario_index, (name, options) in enumerate(scenarios.items()):
        results["scenarios"][name] = {}
        results["traces"][name] = {}
        for controller in controllers:
            batch = run_episodes(controller, options, n_episodes, seed + 1000 * scenario_index)
            summary = summarise(batch)
            summary["linear_loop_stable"] = batch.linear_loop_stable
            results["scenarios"][name][controller.name] = summary
            results["traces"][name][controller.name] = {key: values.tolist() for key, values in batch.trace.items()}
            done += 1
            if progress:
                elapsed = time.perf_counter() - start
                print(
                    f"[{done}/{total}] {name} | {controller.name}: stable {batch.stable.sum()}/{n_episodes} ({elapsed:.0f} s)",
                    flush=True,
                )
    results["wall_time_s"] = time.perf_counter() - start
    return results


def markdown_table(results: dict[str, Any], metrics: tuple[str, ...] = tuple(METRICS)) -> str:
    controllers = list(next(iter(results["scenarios"].values())))
    lines = [
        f"# flexlaunch benchmark: {results['n_episodes']} episodes per scenario, 2 deg step",
        "",
        "Mean +/- 95 % CI over the stable episodes; 'stable' is the fraction of episodes that neither diverged "
        "nor broke up (Wilson 95 % interval in brackets). Same turbulence seeds for every controller.",
        "",
        "'linear loop' is the closed-loop stability of the linear controllers on the nominal sampled linear "
        "model; a slowly growing mode can stay inside the 30 deg divergence bound for the 10 s episode.",
        "",
        "| scenario | controller | stable | linear loop | " + " | ".join(METRICS[m] for m in metrics) + " |",
        "|---|---|---|---|" + "---:|" * len(metrics),
    ]
    for scenario, by_controller in results["scenarios"].items():
        for controller in controllers:
            summary = by_controller[controller]
            low, high = summary["stable_ci95"]
            linear = summary.get("linear_loop_stable")
            linear_text = "-" if linear is None else ("stable" if linear else "UNSTABLE")
            cells = [f"{summary['stable_fraction']:.2f} [{low:.2f}, {high:.2f}]", linear_text]
            cells += [_format_cell(summary[m]) for m in metrics]
            lines.append(f"| {scenario} | {controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _format_cell(value: dict[str, float]) -> str:
    if math.isnan(value["mean"]):
        return "-"
    if math.isnan(value["ci95"]):
        return f"{value['mean']:.3g}"
    return f"{value['mean']:.3g} +/- {value['ci95']:.2g}"


def write_outputs(results: dict[str, Any], out_dir: Path, json_path: Path | None = None) -> list[Path]:
    from baselines import benchmark_plots

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "benchmark.md").write_text(markdown_table(results))
    json_file = json_path if json_path is not None else out_dir / "benchmark.json"
    json_file.parent.mkdir(parents=True, exist_ok=True)
    json_file.write_text(json.dumps(_finite(results), indent=1) + "\n")
    return [out_dir / "benchmark.md", json_file, *benchmark_plots.write_plots(results, out_dir)]


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_finite(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
