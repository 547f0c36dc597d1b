"""``flexlaunch benchmark``: controllers side by side on the benchmark's two splits.

The protocol (issue #14):
- Splits: ``train`` (what training draws from) and ``test`` (never seen in training), from the
  one scenario registry (``flexlaunch_env.sim.scenarios``); they share no scenario.
- Horizon: every episode runs HORIZON_S = 60 s. A linear controller also gets the closed-loop
  linear verdict on the nominal model and on each model of the scenario's dispersion pool.
- Every episode counts: success (neither diverged nor broke up within the horizon) as a rate
  with a Wilson interval; one score per episode, the mean per-step cost of the RL reward
  (``config.RewardWeights``; lower is better) over the horizon, every step after a failure
  scored at the cost of the divergence bound, so an early failure scores worse than a late one;
  tracking and load metrics over the successful episodes, with their number n. A deterministic
  case (no turbulence, no sensor noise, one model) runs one episode and shows no interval.
- Per controller and split: the pooled success rate with its Wilson interval and the
  interquartile mean (IQM) of the episode scores with a 95 % percentile bootstrap interval,
  stratified by case (the method of rliable, whose package does not import beside pandas 3
  here; written out, since ``scipy.stats.bootstrap`` does not stratify). A flying step's cost is
  capped at the divergence bound's, so no step scores worse than a failed one.
Every controller flies the same seeded episodes per scenario (the same turbulence, since the
turbulence stream depends only on the seed), through the native vector env.
"""

from __future__ import annotations

import json
import math
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import scipy.stats

from flexlaunch_env.env import FlexLaunchVectorEnv, bind_controller
from flexlaunch_env.sim import scenarios as registry
from flexlaunch_env.sim import task
from flexlaunch_env.sim.config import TaskConfig, make_config
from flexlaunch_env.sim.scenarios import TRAINING_DISTRIBUTION, figure_cases
from flexlaunch_env.sim.turbulence import sigma_w_for

SETTLING_BAND = 0.05  # settled when |theta_cmd - theta| stays within 5 % of the step
HORIZON_S = 60.0  # every benchmark episode; 10 s hid a policy that diverges at 40 s
BOOTSTRAP_RESAMPLES = 2000
BENCHMARK_SEED = 1000  # a case's episode i flies scenario_seed(BENCHMARK_SEED, name) + i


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

    success: np.ndarray  # neither diverged nor broke up within the horizon
    failure: np.ndarray  # "", "diverged" or "break_up"
    failure_time_s: np.ndarray  # nan for a success
    score: np.ndarray  # mean per-step cost over the horizon, a failure's remaining steps at the bound's cost
    metrics: dict[str, np.ndarray]
    trace: dict[str, Any]  # every episode's traced signals (n_samples, n_episodes), nan after its end, and the limits
    deterministic: bool = False
    linear: dict[str, Any] | None = None  # linear_verdict of the bound controller
    horizon_s: float = HORIZON_S
    extra: dict[str, Any] = field(default_factory=dict)


def is_deterministic(config: Any) -> bool:
    """No turbulence, no sensor noise, one model, a fixed command: every seed flies the same episode."""
    plant, task = config.plant, config.task
    return (
        sigma_w_for(plant.turbulence) == 0.0
        and not plant.sensor_noisy
        and plant.dispersion == 0.0
        and task.command != "random_step"
    )


def failure_step_cost(config: Any) -> float:
    """The per-step cost at the divergence bound (pitch error = divergence_deg): what each step
    after a failure scores."""
    return float(config.task.failure_step_cost)


def run_episodes(
    controller: Controller,
    scenario: dict[str, Any],
    n_episodes: int,
    seed: int,
    horizon_s: float = HORIZON_S,
    *,
    seeds: Sequence[int] | None = None,
    keep_trace: bool = True,
    linear: bool = True,
) -> EpisodeBatch:
    """Fly ``n_episodes`` of one scenario for ``horizon_s`` in one batch (one episode if the case
    is deterministic); episode i uses seed + i. With ``seeds``, one episode per given seed
    instead (``n_episodes`` and ``seed`` unused: a Monte Carlo chunk). ``keep_trace``: record
    every episode's time histories (``TRACED``); ``linear``: the bound controller's linear
    verdict per model."""
    (batch,) = run_side_by_side(
        [controller], scenario, n_episodes, seed, horizon_s, seeds=seeds, keep_trace=keep_trace, linear=linear
    )
    return batch


def run_side_by_side(
    controllers: Sequence[Controller],
    scenario: dict[str, Any],
    n_episodes: int,
    seed: int,
    horizon_s: float = HORIZON_S,
    *,
    seeds: Sequence[int] | None = None,
    keep_trace: bool = True,
    linear: bool = True,
) -> list[EpisodeBatch]:
    """``run_episodes`` of each controller, all in one batch: controller k flies rows k n to
    (k + 1) n - 1 on the episodes (seeds) it flies alone, and reads and drives only those. The
    env's rows do not depend on each other or on the batch (kernel.py), so each controller's
    results are bit for bit its results alone; the env's step, and the bookkeeping here, are
    paid once per step for all of them (the benchmark's RL seeds share a batch)."""
    options = {**scenario, "episode_length_s": horizon_s}
    deterministic = seeds is None and is_deterministic(make_config(**options))  # from the options: no env built to ask
    n = len(seeds) if seeds is not None else (1 if deterministic else n_episodes)
    episode_seeds = list(seeds) if seeds is not None else [seed] if deterministic else [seed + i for i in range(n)]
    blocks = [slice(k * n, (k + 1) * n) for k in range(len(controllers))]
    batch_size = n * len(controllers)
    env = FlexLaunchVectorEnv(num_envs=batch_size, **options)
    bound = [bind_controller(controller, env) for controller in controllers]
    observation, _ = env.reset(seed=list[int | None](episode_seeds * len(controllers)))
    dt, steps = env.config.plant.dt_s, env.config.max_steps
    step_rad = _step_size_rad(env)
    worst = failure_step_cost(env.config)
    alive = np.ones(batch_size, dtype=bool)
    failure = np.full(batch_size, "", dtype=object)
    failure_time = np.full(batch_size, math.nan)
    cost_sum = np.zeros(batch_size)
    previous = np.zeros(batch_size)  # the previous (clipped) action, as the reward's rate term reads it
    weights = env.config.task.reward.cost_weights
    sums = {key: np.zeros(batch_size) for key in ("itae", "square", "rate_time", "duration")}
    peaks = np.zeros((len(PEAKED), batch_size))
    last_outside = np.zeros(batch_size)
    trace: dict[str, list[np.ndarray]] = {
        key: [] for key in ("time_s", *TRACED, *(f"{k}:min" for k in TRACED), *(f"{k}:max" for k in TRACED))
    }
    window: list[np.ndarray] = []
    states: list[Any] = [None] * len(bound)
    episode_start = np.ones(n, dtype=bool)
    samples = [0] * len(bound)  # each controller's trace length: alone, its loop ends when its episodes have
    flying_blocks = set(range(len(bound)))
    action = np.zeros((batch_size, 1))
    for step in range(steps):
        for k in sorted(flying_blocks):  # a block whose episodes have all ended rests (alone, its loop would have ended)
            block_action, states[k] = bound[k].predict(observation[blocks[k]], states[k], episode_start, deterministic=True)
            action[blocks[k]] = np.asarray(block_action, dtype=np.float64).reshape(n, 1)
        episode_start[:] = False
        observation, _, terminated, truncated, info = env.step(action)
        _accumulate(info, alive, sums, peaks, last_outside, dt, step_rad)
        if keep_trace:
            _record_trace(trace, window, info, alive, (step + 1) * dt, step % TRACE_EVERY == TRACE_EVERY - 1)
        ended = terminated & alive
        flying = alive & ~terminated
        clipped = np.clip(action[:, 0], -1.0, 1.0)
        error = info["theta_cmd_rad"] - info["theta_rad"]
        cost = task.step_cost(error, clipped, previous, info["load_fraction"], info["engine_moment_n_m"], weights)
        cost_sum += np.where(flying, np.minimum(cost, worst), 0.0)  # the reward's c (r = exp(-c) underflows)
        previous = clipped
        if ended.any():
            failure[ended] = info["termination"][ended]
            failure_time[ended] = info["time_s"][ended]
        alive &= ~(terminated | truncated)
        for k in sorted(flying_blocks):
            if not alive[blocks[k]].any():
                flying_blocks.discard(k)
                samples[k] = len(trace["time_s"])
                action[blocks[k]] = 0.0
        if not flying_blocks:
            break
    flown_steps = np.where(np.isnan(failure_time), steps, np.round(np.nan_to_num(failure_time) / dt) - 1)
    score = (cost_sum + worst * (steps - flown_steps)) / steps
    peak = dict(zip(PEAKED, peaks, strict=True))
    metrics = {
        "itae_deg_s2": np.degrees(sums["itae"]),
        "rms_error_deg": np.degrees(np.sqrt(sums["square"] / np.maximum(sums["duration"], dt))),
        "overshoot_pct": 100.0 * np.maximum(peak["theta"] - abs(step_rad), 0.0) / abs(step_rad),
        "settling_time_s": last_outside,
        "peak_eps_deg": np.degrees(peak["eps"]),
        "peak_eps_rate_deg_s": np.degrees(peak["eps_rate"]),
        "rate_limit_time_s": sums["rate_time"],
        "peak_actuator_moment_n_m": peak["moment"],
        "peak_deflection_mm": 1000.0 * peak["deflection"],
        "peak_load_fraction": peak["load"],
    }
    if env.config.task.command == "random_step":  # a random amplitude per episode: no one step to compare with
        metrics["overshoot_pct"][:] = math.nan
        metrics["settling_time_s"][:] = math.nan
    traces: dict[str, Any] = {  # (n_samples, rows); the clock (n_samples, 1)
        key: np.array(values) if values else np.empty((0, 1 if key == "time_s" else batch_size)) for key, values in trace.items()
    }
    limits = env.unwrapped.core.limits
    limit_values = {"eps_deg": math.degrees(limits.max_deflection_rad), "eps_dot_deg_s": math.degrees(limits.max_rate_rad_s)}
    success = failure == ""
    batches = []
    for k, (controller, block) in enumerate(zip(bound, blocks, strict=True)):
        kept = samples[k] if k not in flying_blocks else len(trace["time_s"])
        own_trace: dict[str, Any] = {
            key: values[:kept] if key == "time_s" else values[:kept, block] for key, values in traces.items()
        }
        own_trace["limits"] = dict(limit_values)
        batches.append(
            EpisodeBatch(
                success[block],
                failure[block].astype(str),
                failure_time[block],
                score[block],
                {key: values[block] for key, values in metrics.items()},
                own_trace,
                deterministic,
                linear_verdict(controller, env) if linear else None,
                horizon_s,
            )
        )
    return batches


def _step_size_rad(env: Any) -> float:
    """The command's size for overshoot and settling: the step, or a schedule's largest |value|."""
    task = env.config.task
    if task.command == "schedule":
        return math.radians(max(abs(value) for _, value in task.command_schedule))
    if task.command == "random_step":
        return math.radians(task.random_step_max_deg)
    return math.radians(task.pitch_command_deg)


PEAKED = ("theta", "eps", "eps_rate", "moment", "deflection", "load")  # run_episodes' peaks, in _accumulate's order


def _accumulate(
    info: dict[str, np.ndarray],
    alive: np.ndarray,
    sums: dict[str, np.ndarray],
    peaks: np.ndarray,
    last_outside: np.ndarray,
    dt: float,
    step_rad: float,
) -> None:
    """A step's share of the episode sums and peaks (``peaks``: one row per ``PEAKED`` signal,
    updated in place) of the envs still flying."""
    error = np.abs(info["theta_cmd_rad"] - info["theta_rad"])
    time_s = info["time_s"]
    live = alive.astype(float)
    sums["itae"] += live * time_s * error * dt
    sums["square"] += live * error**2 * dt
    sums["duration"] += live * dt
    sums["rate_time"] += live * info["time_on_rate_limit_s"]
    signals = np.stack(
        (
            np.sign(step_rad) * info["theta_rad"],
            np.abs(info["eps_rad"]),
            np.abs(info["eps_dot_rad_s"]),
            np.abs(info["engine_moment_n_m"]),
            info["peak_deflection_m"],
            info["load_fraction"],
        )
    )
    np.copyto(peaks, np.maximum(peaks, signals), where=alive)
    outside = alive & (error > SETTLING_BAND * abs(step_rad))
    last_outside[outside] = time_s[outside]


DEG = math.degrees(1.0)
TRACED = {  # trace key -> (info key, factor): the signals the paper's Figs. 8-16 plot, in their units
    "theta_deg": ("theta_rad", DEG),
    "theta_cmd_deg": ("theta_cmd_rad", DEG),
    "theta_meas_deg": ("theta_meas_rad", DEG),
    "q_deg_s": ("q_rad_s", DEG),
    "q_meas_deg_s": ("q_meas_rad_s", DEG),
    "eps_deg": ("eps_rad", DEG),
    "eps_dot_deg_s": ("eps_dot_rad_s", DEG),
    "actuator_moment_kn_m": ("engine_moment_n_m", 1e-3),
    "peak_deflection_mm": ("peak_deflection_m", 1e3),
}


TRACE_FACTORS = np.array([factor for _, factor in TRACED.values()])[:, None]


def _record_trace(
    trace: dict[str, list[np.ndarray]],
    window: list[np.ndarray],
    info: dict[str, np.ndarray],
    alive: np.ndarray,
    time_s: float,
    close: bool,
) -> None:
    """Every episode's traced signals, one sample per TRACE_EVERY steps, with each window's
    minimum and maximum (so an oscillation faster than the sampling shows as a band, not as
    an alias); nan once an episode has ended. ``window``: the open window's (minimum, maximum),
    one row per ``TRACED`` signal, or empty."""
    value = np.where(alive, np.stack([info[source] for source, _ in TRACED.values()]) * TRACE_FACTORS, math.nan)
    if window:
        window[0], window[1] = np.fmin(window[0], value), np.fmax(window[1], value)
    else:
        window[:] = [value, value]
    if close:
        trace["time_s"].append(np.array([time_s]))  # the batch's clock: an env that ended restarts its own
        low, high = np.where(alive, window[0], math.nan), np.where(alive, window[1], math.nan)
        for index, key in enumerate(TRACED):
            trace[key].append(value[index])
            trace[f"{key}:min"].append(low[index])
            trace[f"{key}:max"].append(high[index])
        window.clear()


def linear_verdict(controller: Any, env: Any) -> dict[str, Any] | None:
    """The bound linear controller's closed loop, unlimited, sampled at the env's control period:
    stable on the nominal model, and on how many of the dispersion pool's models (member 0, the
    nominal, included). None for a controller that is not linear (a trained policy)."""
    core = env.unwrapped.core
    stable = [_loop_stable(controller, member, core.control_settings.dt_s) for member in core.members]
    if stable[0] is None:
        return None
    return {"nominal": bool(stable[0]), "stable_models": int(sum(bool(v) for v in stable)), "models": len(stable)}


def _loop_stable(controller: Any, member: Any, dt_s: float) -> bool | None:
    from baselines.filtered_pd import FilteredPDController, closed_loop_is_stable
    from baselines.lqg import LQGController, closed_loop_spectral_radius
    from baselines.pd import PDController

    if isinstance(controller, LQGController) and controller.gains is not None:
        simulator = member.simulator
        return closed_loop_spectral_radius(controller.gains, simulator.phi, simulator.gamma[:, 0], member.model.C) < 1.0
    if isinstance(controller, PDController):
        return closed_loop_is_stable(member.model, controller.kp, controller.kd_s, None, dt_s)
    if isinstance(controller, FilteredPDController):
        design = controller.design
        return closed_loop_is_stable(member.model, design.kp, design.kd_s, design.discrete_filter(), dt_s)
    return None


def summarise(batch: EpisodeBatch) -> dict[str, Any]:
    """One controller on one scenario: successes (Wilson interval unless deterministic), the
    score, failures by kind, and each metric over the successful episodes with their number n."""
    n, k = batch.success.size, int(batch.success.sum())
    summary: dict[str, Any] = {
        "episodes": n,
        "deterministic": batch.deterministic,
        "horizon_s": batch.horizon_s,
        "successes": k,
        "success_rate": k / n,
        "success_ci95": None if batch.deterministic else list(wilson(k, n)),
        "score": _mean_ci(batch.score),
        "failures": {kind: int(np.sum(batch.failure == kind)) for kind in ("diverged", "break_up")},
        "median_failure_time_s": _median_or_none(batch.failure_time_s[np.isfinite(batch.failure_time_s)]),
        "linear": batch.linear,
        "episode_scores": batch.score.tolist(),
    }
    for key, values in batch.metrics.items():
        summary[key] = {**_mean_ci(values[batch.success]), "n": k}
    return summary


def _median_or_none(values: np.ndarray) -> float | None:
    return float(np.median(values)) if values.size else None


def _mean_ci(values: np.ndarray) -> dict[str, float]:
    """Mean and the half-width of its 95 % Student t interval (nan for one value: no interval)."""
    values = values[np.isfinite(values)] if values.size else values
    if values.size == 0:
        return {"mean": math.nan, "ci95": math.nan}
    if values.size == 1:
        return {"mean": float(values[0]), "ci95": math.nan}
    half = scipy.stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size)
    return {"mean": float(values.mean()), "ci95": float(half)}


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials (95 % for z = 1.96)."""
    p = k / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean, 25 % cut each side)."""
    return float(scipy.stats.trim_mean(np.asarray(values, dtype=float).ravel(), 0.25))  # of all values


def stratified_iqm_ci(groups: list[np.ndarray], seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the IQM of all values, resampling each group (a
    scenario's episodes) with replacement within itself (stratified, as rliable does)."""
    rng = np.random.default_rng(seed)
    sizes = [group.size for group in groups]
    bounds = np.cumsum([0, *sizes])
    samples = np.empty((resamples, bounds[-1]))
    for r in range(resamples):  # the draws in the order of one resample after the other
        for group, size, start in zip(groups, sizes, bounds[:-1], strict=True):
            samples[r, start : start + size] = group[rng.integers(0, size, size)]
    estimates = scipy.stats.trim_mean(samples, 0.25, axis=1)  # iqm of each resample, in one call
    low, high = np.percentile(estimates, [2.5, 97.5])
    return float(low), float(high)


def aggregate(by_scenario: dict[str, dict[str, Any]], controller: str) -> dict[str, Any]:
    """One controller over a set of scenarios: the pooled success rate with its Wilson interval
    (a deterministic case counts once), and the IQM of the episode scores with a stratified
    bootstrap interval."""
    summaries = [cases[controller] for cases in by_scenario.values() if controller in cases]
    k = sum(summary["successes"] for summary in summaries)
    n = sum(summary["episodes"] for summary in summaries)
    groups = [np.asarray(summary["episode_scores"], dtype=float) for summary in summaries]
    everything = np.concatenate(groups)
    return {
        "scenarios": len(summaries),
        "episodes": n,
        "successes": k,
        "success_rate": k / n,
        "success_ci95": list(wilson(k, n)),
        "score": {"iqm": iqm(everything), "ci95": list(stratified_iqm_ci(groups))},
    }


def algorithm_aggregate(
    by_scenario: dict[str, dict[str, Any]], seeds: list[str], resamples: int = BOOTSTRAP_RESAMPLES
) -> dict[str, Any]:
    """One algorithm over its training seeds (controllers ``seeds``) on a set of cases: the pooled
    success rate with its Wilson interval, and, as rliable does, the IQM of the (seeds x cases)
    matrix of per-case mean scores with a 95 % bootstrap interval that resamples seeds within
    each case (stratified)."""
    matrix = np.array([[by_scenario[case][seed]["score"]["mean"] for case in by_scenario] for seed in seeds], dtype=float)
    k = sum(by_scenario[case][seed]["successes"] for case in by_scenario for seed in seeds)
    n = sum(by_scenario[case][seed]["episodes"] for case in by_scenario for seed in seeds)
    rng = np.random.default_rng(0)
    estimates = np.empty(resamples)
    for r in range(resamples):
        picks = rng.integers(0, len(seeds), size=matrix.shape)  # a seed per (draw, case), case by case
        estimates[r] = iqm(np.take_along_axis(matrix, picks, axis=0))
    low, high = np.percentile(estimates, [2.5, 97.5])
    return {
        "seeds": len(seeds),
        "success_rate": k / n,
        "success_ci95": list(wilson(k, n)),
        "score": {"iqm": iqm(matrix), "ci95": [float(low), float(high)]},
        "per_seed_score_iqm": {seed: iqm(matrix[i]) for i, seed in enumerate(seeds)},
    }


# Issue #14's bar for RL (item 7), checked on the test split: hold 60 s wherever a classical
# controller does, score better than the best classical controller, track a biased sensor no
# worse than PD, and scale the actuator effort with the command. "Over seeds" is the IQM over the
# algorithm's training seeds (scipy.stats.trim_mean, 25 % each side), as for the score.
EFFORT_STEPS = ("test/step +0.5 deg", "test/step +1 deg", "test/fig15", "test/step +4 deg")  # 0.5, 1, 2, 4 deg
# Each sensor channel's bias flies with both signs, and the check reads the two together: the
# designer does not know a bias's sign, and one sign alone ranks laws by the sign of their step
# response's residual error. On the +0.5 deg angle bias PD's 60 s RMS (0.527 deg) is below its
# own settled error (0.571: the bias plus its proportional droop, 4.75 % of the sensed 1.5 deg),
# because after its overshoot it creeps slowly to it and spends most of the episode below it;
# with -0.5 deg the same creep puts it above (0.578, settled -0.381). Per channel the RMS pooled
# over both signs: sqrt of the mean of the two cases' squared mean RMS (both cases fly the same
# episodes). Pooling removes the sign's luck, not every advantage: with the 2 deg command a law
# that settles a fraction d short of its sensed command settles at 0.5 + 1.5 d and
# -(0.5 - 2.5 d) deg, pooled sqrt((0.5 - d + 8.5 d^2) / 2), lowest at d = 1/17 (0.485 deg);
# PD's d = 4.75 % gives 0.486 settled, while a law with integral action settles to the bias
# itself, 0.5 deg, on both signs.
BIASED_SENSOR = {
    "angle bias +/-0.5 deg": ("test/angle bias 0.5 deg", "test/angle bias -0.5 deg"),
    "rate bias +/-0.1 deg/s": ("test/rate bias 0.1 deg/s", "test/rate bias -0.1 deg/s"),
}
PD_NAME_PREFIX = "PD ("


MIN_SEEDS_FOR_A_VERDICT = 3  # fewer seeds: the interval over seeds says nothing about training luck


def case_matrix_iqm(
    by_scenario: dict[str, dict[str, Any]], names: list[str], resamples: int = BOOTSTRAP_RESAMPLES
) -> dict[str, Any]:
    """One estimator for an RL algorithm (``names``: its seeds) and a classical controller (one
    name): the IQM of the (names x cases) matrix of per-case mean scores, and its 95 % interval
    from a two-level bootstrap stratified by case: names resampled within each case, then each
    picked name's episodes within that case. A classical controller's interval is then its
    episode noise; an RL algorithm's holds seed and episode noise."""
    rng = np.random.default_rng(0)
    cases = list(by_scenario)
    matrix = np.array([[by_scenario[case][name]["score"]["mean"] for case in cases] for name in names], dtype=float)
    estimates = np.empty((resamples, len(names), len(cases)))
    for column, case in enumerate(cases):
        # per name, its case mean over episodes resampled with replacement: (resamples, names)
        means = np.stack(
            [
                episodes[rng.integers(0, episodes.size, size=(resamples, episodes.size))].mean(axis=1)
                for episodes in (np.asarray(by_scenario[case][name]["episode_scores"], dtype=float) for name in names)
            ],
            axis=1,
        )
        picks = rng.integers(0, len(names), size=(resamples, len(names)))  # names drawn within the case
        estimates[:, :, column] = np.take_along_axis(means, picks, axis=1)
    boot = scipy.stats.trim_mean(estimates.reshape(resamples, -1), 0.25, axis=1)  # iqm() per resample
    low, high = np.percentile(boot, [2.5, 97.5])
    return {"iqm": iqm(matrix), "ci95": [float(low), float(high)], "names": len(names)}


def rl_verdicts(results: dict[str, Any], split_name: str = "test") -> dict[str, dict[str, Any]]:
    """Per RL algorithm of ``results["algorithms"]``, the four checks of issue #14 item 7 on the
    split, each with what was measured and whether it holds (None: not evaluable here, e.g. PD
    holds no episode of the case, or the split lacks the cases). A seed with no successful
    episode on a case has no tracking or effort metric there, and fails checks 3 and 4."""
    cases = results["splits"].get(split_name, [])
    scenarios = results["scenarios"]
    groups = results.get("algorithms", {})
    rl_names = {name for group in groups.values() for name in group["seeds"]}
    classical = [name for name in results["controllers"] if name not in rl_names]
    if not cases or not classical or not groups:
        return {}
    pd_name = next((name for name in classical if name.startswith(PD_NAME_PREFIX)), None)
    by_case = {case: scenarios[case] for case in cases}

    def mean_of(case: str, name: str, metric: str) -> float:
        value = scenarios[case][name][metric]["mean"]
        return math.nan if value is None else float(value)

    def over_seeds_of(values: list[float]) -> float:  # the IQM over seeds; nan if any seed's value is nan
        return float(scipy.stats.trim_mean(values, 0.25)) if all(math.isfinite(v) for v in values) else math.nan

    def over_seeds(case: str, seeds: list[str], metric: str) -> float:  # nan if any seed has no successful episode
        return over_seeds_of([mean_of(case, name, metric) for name in seeds])

    held_by_classical = [c for c in cases if any(scenarios[c][n]["successes"] == scenarios[c][n]["episodes"] for n in classical)]
    classical_scores = {name: case_matrix_iqm(by_case, [name]) for name in classical}
    best = min(classical, key=lambda name: classical_scores[name]["iqm"])
    verdicts: dict[str, dict[str, Any]] = {}
    for group, summary in groups.items():
        seeds = summary["seeds"]
        misses = {c: [n for n in seeds if scenarios[c][n]["successes"] < scenarios[c][n]["episodes"]] for c in held_by_classical}
        misses = {case: names for case, names in misses.items() if names}
        # the issue's "IQM over seeds": the trimmed mean of the seeds' success rates must be the
        # classical controller's 1 (with 5 seeds one seed may miss; with 3, none)
        rates = {c: over_seeds_of([scenarios[c][n]["successes"] / scenarios[c][n]["episodes"] for n in seeds]) for c in misses}
        short = {case: rate for case, rate in rates.items() if rate < 1.0}
        score = case_matrix_iqm(by_case, seeds)
        apart = score["ci95"][1] < classical_scores[best]["ci95"][0]
        verdict: dict[str, Any] = {
            "holds_where_classical_holds": {
                "cases": len(held_by_classical),
                "missed": misses,
                "iqm_success_rate_below_1": short,
                "every_seed_holds": not misses,
                "holds": not short,
            },
            "scores_better_than_best_classical": {
                "rl_iqm": score["iqm"],
                "rl_ci95": score["ci95"],
                "seeds": len(seeds),
                "best_classical": best,
                "classical_iqm": classical_scores[best]["iqm"],
                "classical_ci95": classical_scores[best]["ci95"],
                "holds": bool(apart) if len(seeds) >= MIN_SEEDS_FOR_A_VERDICT else None,
            },
        }
        flown = {channel: pair for channel, pair in BIASED_SENSOR.items() if any(case in cases for case in pair)}
        channels = {channel: pair for channel, pair in flown.items() if all(case in cases for case in pair)}
        if pd_name is not None and flown:
            present = [case for pair in channels.values() for case in pair]

            def pooled(name: str, pair: tuple[str, str]) -> float:  # nan if either case has no successful episode
                return math.sqrt(sum(mean_of(case, name, "rms_error_deg") ** 2 for case in pair) / len(pair))

            rms = {channel: over_seeds_of([pooled(name, pair) for name in seeds]) for channel, pair in channels.items()}
            pd_rms = {channel: pooled(pd_name, pair) for channel, pair in channels.items()}
            verdict["tracks_biased_sensor_no_worse_than_pd"] = {
                "rms_error_deg": rms,
                "pd_rms_error_deg": pd_rms,
                "cases_rms_error_deg": {case: over_seeds(case, seeds, "rms_error_deg") for case in present},
                "cases_pd_rms_error_deg": {case: mean_of(case, pd_name, "rms_error_deg") for case in present},
                "missing_cases": sorted(case for pair in flown.values() for case in pair if case not in cases),
                "holds": _bias_verdict(rms, pd_rms, complete=len(channels) == len(flown)),
            }
        steps = [case for case in EFFORT_STEPS if case in cases]
        if pd_name is not None and len(steps) > 1:
            moment = [over_seeds(case, seeds, "peak_actuator_moment_n_m") for case in steps]
            pd_moment = [mean_of(case, pd_name, "peak_actuator_moment_n_m") for case in steps]
            verdict["effort_scales_with_command"] = {
                "cases": steps,
                "peak_actuator_moment_n_m": moment,
                "pd_peak_actuator_moment_n_m": pd_moment,
                "holds": None
                if math.isnan(pd_moment[0])
                else bool(np.all(np.diff(moment) > 0) and moment[0] <= pd_moment[0]),  # rises (nan: no); small steps gently
            }
        verdicts[group] = verdict
    return verdicts


def verdicts_markdown(verdicts: dict[str, dict[str, Any]], split_name: str = "test") -> list[str]:
    """The ``rl_verdicts`` as a Markdown section."""
    if not verdicts:
        return []
    lines = [
        f"## Does RL earn its place? Issue #14's bar on the {split_name} split, over training seeds",
        "",
        "A check the run's cases cannot decide (a split without the biased-sensor or step cases, PD holding no"
        " episode of a case, fewer seeds than the score check needs) reads 'not evaluable here'.",
        "",
        "| algorithm | check | measured | holds |",
        "|---|---|---|---|",
    ]
    for group, verdict in verdicts.items():
        held = verdict["holds_where_classical_holds"]
        missed = "; ".join(
            f"{case}: seed {', '.join(name.rsplit(' ', 1)[-1] for name in names)}" for case, names in held["missed"].items()
        )
        short = "; ".join(f"{case}: {rate:.2f}" for case, rate in held["iqm_success_rate_below_1"].items())
        rows = [
            (
                "holds 60 s wherever a classical controller does (on each such case the IQM over seeds of the success"
                " rate is 1: the IQM drops a quarter of the seeds, rounded down, at each end, so with 4-7 seeds one"
                " seed may fail a case, with 3 none)",
                f"{held['cases']} such cases; IQM over seeds below 1: {short or 'none'}; seeds failing an episode:"
                f" {missed or 'none'}",
                held["holds"],
            )
        ]
        score = verdict["scores_better_than_best_classical"]
        rows.append(
            (
                "scores better than the best classical controller (95 % intervals apart; IQM of per-case means,"
                f" a bootstrap over seeds and episodes; needs >= {MIN_SEEDS_FOR_A_VERDICT} seeds)",
                f"{score['seeds']} seed(s): IQM {score['rl_iqm']:.3g} [{score['rl_ci95'][0]:.3g},"
                f" {score['rl_ci95'][1]:.3g}] against"
                f" {score['best_classical']} {score['classical_iqm']:.3g} [{score['classical_ci95'][0]:.3g},"
                f" {score['classical_ci95'][1]:.3g}]",
                score["holds"],
            )
        )
        if "tracks_biased_sensor_no_worse_than_pd" in verdict:
            bias = verdict["tracks_biased_sensor_no_worse_than_pd"]
            pooled = "cases_rms_error_deg" in bias  # a result from before the pooled check: its own label
            rows.append(
                (
                    "tracks a biased sensor no worse than PD (per channel, the RMS error pooled over the bias's two"
                    " signs: sqrt of the mean of their squares, per seed, then the IQM over seeds; in brackets each"
                    " sign's own IQM over seeds)"
                    if pooled
                    else "tracks a biased sensor no worse than PD (each case)",
                    _bias_text(bias),
                    bias["holds"],
                )
            )
        if "effort_scales_with_command" in verdict:
            effort = verdict["effort_scales_with_command"]
            text = ", ".join(
                f"{case.removeprefix('test/')}: {rl / 1e3:.2f} (PD {pd / 1e3:.2f})"
                for case, rl, pd in zip(
                    effort["cases"], effort["peak_actuator_moment_n_m"], effort["pd_peak_actuator_moment_n_m"], strict=True
                )
            )
            rows.append(
                (
                    "scales its peak actuator moment with the command, at most PD's on the smallest step",
                    f"kN m, {text}",
                    effort["holds"],
                )
            )
        for check, measured, holds in rows:
            shown = "not evaluable here" if holds is None else ("yes" if holds else "NO")
            lines.append(f"| {group} | {check} | {measured} | {shown} |")
    return [*lines, ""]


def _bias_verdict(rms: dict[str, float], pd_rms: dict[str, float], complete: bool) -> bool | None:
    """The biased-sensor check from each channel's pooled RMS and PD's: a channel that fails
    decides (a seed that never held a case gives nan, which fails); else a channel flown with
    one sign only (``complete`` False) or one whose PD never held a case leaves it undecided."""
    if any(not rms[channel] <= pd_rms[channel] for channel in rms if math.isfinite(pd_rms[channel])):
        return False
    if not complete or not all(map(math.isfinite, pd_rms.values())):
        return None
    return True


def _bias_text(bias: dict[str, Any]) -> str:
    """The biased-sensor check's measurements as one table cell. A result written before the
    check pooled the two signs (its ``rms_error_deg`` keyed by case) reads as it was written."""

    def deg(value: float | None) -> str:
        return "n/a" if value is None or not math.isfinite(value) else f"{value:.3f}"

    if "cases_rms_error_deg" not in bias:
        return "; ".join(
            f"{case.removeprefix('test/')}: RMS {deg(rms)} against PD's {deg(bias['pd_rms_error_deg'].get(case))} deg"
            for case, rms in bias["rms_error_deg"].items()
        )
    cells = []
    for channel, rms in bias["rms_error_deg"].items():
        signs = ", ".join(
            f"{case.removeprefix('test/')}: {deg(bias['cases_rms_error_deg'][case])} against"
            f" {deg(bias['cases_pd_rms_error_deg'][case])}"
            for case in BIASED_SENSOR.get(channel, ())
            if case in bias["cases_rms_error_deg"]
        )
        cells.append(f"{channel}: RMS {deg(rms)} against PD's {deg(bias['pd_rms_error_deg'][channel])} deg ({signs})")
    missing = bias.get("missing_cases") or []
    if missing:
        cells.append(f"not flown: {', '.join(case.removeprefix('test/') for case in missing)}")
    return "; ".join(cells)


def observes(controller: Any) -> str:
    """What the controller observes, for the table (its ``observes`` attribute, else the RL default)."""
    return str(getattr(controller, "observes", "the sensed observation"))


def run_benchmark(
    controllers: list[Controller],
    splits: dict[str, dict[str, dict[str, Any]]],
    n_episodes: int,
    seed: int = BENCHMARK_SEED,
    progress: bool = True,
    horizon_s: float = HORIZON_S,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Every controller on every scenario of each split; returns per-scenario summaries, per
    controller and split aggregates, and traces for the plots. Each scenario and group of
    controllers (``side_by_side_groups``, flown by ``run_side_by_side``) is one task
    (``campaign.run_tasks``): in this process with ``workers=1`` and no address, else
    on Ray; the results are the same either way (a task depends on its payload alone)."""
    from tqdm import tqdm

    from baselines.campaign import run_tasks

    results: dict[str, Any] = {
        "n_episodes": n_episodes,
        "seed": seed,
        "horizon_s": horizon_s,
        "splits": {name: list(scenarios) for name, scenarios in splits.items()},
        "scenarios": {},
        "traces": {},
        "controllers": {},
    }
    start = time.perf_counter()
    scenarios = {name: options for split in splits.values() for name, options in split.items()}
    traced = set(figure_cases().values())  # the responses plot's cases: the only traces kept
    groups = side_by_side_groups(controllers)
    cases = [(name, group) for name in scenarios for group in groups]
    payloads = [
        (group, scenarios[name], n_episodes, scenario_seed(seed, name), horizon_s, name in traced) for name, group in cases
    ]
    done: dict[int, list[tuple[dict[str, Any], dict[str, list[float]] | None]]] = {}
    bar = tqdm(total=len(cases), desc="benchmark", unit="task", disable=not progress)

    def finished(index: int, result: list[tuple[dict[str, Any], dict[str, list[float]] | None]]) -> None:
        done[index] = result
        name, group = cases[index]
        bar.set_postfix_str(f"{name} | {group[0].name}{' ...' if len(group) > 1 else ''}"[:60])

    try:
        run_tasks(benchmark_case, payloads, finished, workers=workers, ray_address=ray_address, progress=bar.update)
    finally:
        bar.close()
    for index, (name, group) in enumerate(cases):
        for controller, (summary, trace) in zip(group, done[index], strict=True):  # bands over the case's episodes
            results["scenarios"].setdefault(name, {})[controller.name] = summary
            if trace is not None:
                results["traces"].setdefault(name, {})[controller.name] = trace
    order = [controller.name for controller in controllers]  # the table's order: the controllers', whatever the groups
    for name in scenarios:
        results["scenarios"][name] = {key: results["scenarios"][name][key] for key in order}
        if name in results["traces"]:
            results["traces"][name] = {key: results["traces"][name][key] for key in order if key in results["traces"][name]}
    for controller in controllers:
        results["controllers"][controller.name] = {
            "observes": observes(controller),
            "horizon_s": horizon_s,
            **{
                split: aggregate({name: results["scenarios"][name] for name in names}, controller.name)
                for split, names in results["splits"].items()
            },
        }
    results["wall_time_s"] = time.perf_counter() - start
    return results


def side_by_side_groups(controllers: Sequence[Controller]) -> list[tuple[Controller, ...]]:
    """The controllers that fly each case in one batch (``run_side_by_side``): the seeds of one
    RL group (``rl_run_policy``'s ``group``) together, everything else together; in the order of
    each group's first member."""
    groups: dict[str, list[Controller]] = {}
    for controller in controllers:
        groups.setdefault(str(getattr(controller, "group", "")), []).append(controller)
    return [tuple(members) for members in groups.values()]


def benchmark_case(
    payload: tuple[Sequence[Controller], dict[str, Any], int, int, float, bool],
) -> list[tuple[dict[str, Any], dict[str, list[float]] | None]]:
    """Controllers side by side on one scenario (a benchmark task): per controller its summary,
    and its decimated trace where the case is a figure case."""
    controllers, options, n_episodes, seed, horizon_s, keep_trace = payload
    batches = run_side_by_side(controllers, options, n_episodes, seed, horizon_s, keep_trace=keep_trace)
    return [(summarise(batch), (_decimated(batch.trace) if keep_trace else None)) for batch in batches]


_STEP_MAX_DEG = TRAINING_DISTRIBUTION["random_step_max_deg"]
_INSIDE = sum(registry.inside_training_support(dict(options)) for options in registry.split("test").values())
_ONSET_MAX_S, _DISPERSION = TaskConfig().random_onset_max_s, TRAINING_DISTRIBUTION["dispersion"]
RATIONALE = f"""\
## The splits, and why

**train** is all that training may draw from: the 24 cases of the matrix {{rigid, flexible,
flexible + sloshing (the paper's lowered-stiffness method), flexible + spring-mass sloshing}} x
{{ideal centre-of-mass sensors, gyros at the vehicle file's 21.5 m}} x {{no, moderate (1.73 m/s),
severe (6 m/s) turbulence}}, each with random steps (uniform +/-{_STEP_MAX_DEG:g} deg, onsets 0-{_ONSET_MAX_S:g} s) on
a pool of 16 dispersed models (dispersion {_DISPERSION:g}: qbar +/-20 %, thrust +/-10 %, C_Na +/-10 %, C_ma +/-20 %,
Young's moduli +/-20 %, servo frequency +/-10 %, structural damping x2^+/-1; pool seed 0).
A training config may command the same draws as a staircase (``random_step_every_s``: a
new level every few seconds, each within +/-{_STEP_MAX_DEG:g} deg of zero and of the last, as the shipped PPO
and SAC configs do); the test split's doublet (3 s levels) and ramp (0.05 s stairs) stay outside it.
Training's periodic evaluation, on which a policy is chosen, flies these cases on seeds of its
own: the validation part of train. Here the train split measures in-distribution performance.
The steps reach +/-{_STEP_MAX_DEG:g} deg so that the test split's 4 and 5 deg steps lie inside the draws
rather than at their edge. Neither PD nor the LQG holds a fixed {_STEP_MAX_DEG:g} deg step on every
matrix case: the LQG fails some with the paper's sloshing, PD fails every one, so the train
split is harder for the classical controllers than the test split.

**test** holds cases training never flies as such, for 60 s: what a flight-control engineer
checks before trusting a law tuned on the train set, on the default vehicle (flexible,
spring-mass sloshing, gyros at 21.5 m, moderate turbulence, nominal model) unless a case says
otherwise. {_INSIDE} of them lie inside the support of training's draws: the paper's 2 deg step on
its figure cases (Figs. 8, 9, 10, 13, 15) and the steps of +0.5, +1, +4, +5, -2 and -4 deg,
fixed steps within training's +/-{_STEP_MAX_DEG:g} deg on the nominal model, which every training pool
holds as member 0 (drawn on 1 reset in 16); they measure what the old fixed-step table measured,
over 60 s: precision and small-signal limit cycles (0.5, 1 deg), saturation (4, 5 deg) and
symmetry (-2, -4 deg). All other test cases lie outside it:
- command shapes: a 2 deg/s ramp to 4 deg (a guidance-like command, as a 0.1 deg staircase) and
  a +/-2 deg doublet (a reversal);
- sensor placement: gyros at 12, 17 and 25 m, where the bending modes' slopes, and so the phase
  of the bending the gyros feed back, differ from 21.5 m;
- turbulence of sigma_w 3.5 m/s (between moderate and severe) and 9 m/s (1.5x severe);
- sensor errors, channel by channel: a 0.5 deg angle bias (misalignment) and a 0.1 deg/s rate
  bias (gyro drift), each of either sign (a designer does not know which; RL's bias check reads
  the two together), 0.1 deg angle noise and 0.1 deg/s rate noise;
- model error: a dispersion pool of other draws (seed 101) and one 1.5x wider (seed 202), each
  with the nominal model as member 0;
- the actuator: a 30 deg/s rate limit (nominal 100 deg/s) with a 4 deg step, so the limit is reached.

Every episode lasts 60 s (10 s hid a policy that diverges at 40 s).
"""

TRACE_EVERY = 10  # traces kept at 10 Hz (of the 100 Hz steps) as percentile bands, 4 significant digits


def scenario_seed(seed: int, name: str) -> int:
    """The first episode's seed of a case: from its name, so a case flies the same episodes
    whichever split or selection it runs in (``--split test`` or ``--quick`` as in a full run)."""
    return seed + 1000 * (zlib.crc32(name.encode()) % 100_000)


BAND_PERCENTILES = (10.0, 50.0, 90.0)


def nan_percentile_rows(values: np.ndarray, percentile: float) -> np.ndarray:
    """``np.nanpercentile(values, percentile, axis=1)``, equal to it bit for bit, without its
    one call per row: the rows with k finite values as one ``np.percentile`` over their k
    smallest (nan sorts last), for each k; nan where a row has none."""
    ordered = np.sort(values, axis=1)
    counts = np.count_nonzero(~np.isnan(values), axis=1)
    result = np.full(values.shape[0], math.nan)
    for count in np.unique(counts[counts > 0]):
        rows = counts == count
        result[rows] = np.percentile(ordered[rows, :count], percentile, axis=1)
    return result


def _decimated(trace: dict[str, Any]) -> dict[str, Any]:
    """The traces as the plots read them: time, then per signal the median over the episodes
    still flying of the sampled value, the 10th percentile of each window's minimum and the 90th
    of its maximum (4 significant digits; None where none flies), the flying fraction, and the
    actuator limits."""
    import warnings

    alive = np.isfinite(trace["theta_deg"])
    bands: dict[str, Any] = {
        "time_s": [float(f"{value:.4g}") for value in trace["time_s"][:, 0]],
        "flying": [round(float(value), 3) for value in alive.mean(axis=1)],
        "limits": trace["limits"],
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-nan samples: every episode has ended
        for key in TRACED:
            low = nan_percentile_rows(trace[f"{key}:min"], BAND_PERCENTILES[0])
            mid = nan_percentile_rows(trace[key], BAND_PERCENTILES[1])
            high = nan_percentile_rows(trace[f"{key}:max"], BAND_PERCENTILES[2])
            bands[key] = {
                name: [None if not math.isfinite(value) else float(f"{value:.4g}") for value in values]
                for name, values in (("p10", low), ("p50", mid), ("p90", high))
            }
    return bands


SHOWN = ("rms_error_deg", "overshoot_pct", "peak_actuator_moment_n_m", "peak_deflection_mm", "rate_limit_time_s")


def markdown_table(results: dict[str, Any], metrics: tuple[str, ...] = SHOWN) -> str:
    """The benchmark as Markdown: per split, each controller's aggregate, then every case."""
    horizon = results["horizon_s"]
    lines = [
        f"# flexlaunch benchmark: {horizon:g} s episodes, {results['n_episodes']} seeded episodes per case",
        "",
        "Success: neither diverged nor broke up within the horizon (k/n, Wilson 95 % interval). Score: the mean "
        "per-step cost of the RL reward over the horizon, each step after a failure at the cost of the divergence "
        "bound (lower is better). Metrics: mean +/- 95 % CI over the successful episodes (n of them). A deterministic "
        "case (no turbulence, no noise, one model) runs once: no interval. Linear: the linear controllers' "
        "unlimited closed loop on the nominal model, and on the models of the case's dispersion pool.",
        "",
        RATIONALE,
    ]
    if "test" in results["splits"]:  # the verdicts the run stored (the JSON's), else computed from it
        lines += verdicts_markdown(results.get("rl_verdicts") or rl_verdicts(results))
    for split, names in results["splits"].items():
        lines += [
            f"## {split} split ({len(names)} cases)",
            "",
            "| controller | observes | success | score, IQM [95 % CI] |",
            "|---|---|---|---|",
        ]
        for controller, summary in results["controllers"].items():
            part = summary[split]
            low, high = part["success_ci95"]
            score_low, score_high = part["score"]["ci95"]
            lines.append(
                f"| {controller} | {summary['observes']} | {part['successes']}/{part['episodes']} = "
                f"{part['success_rate']:.3f} [{low:.3f}, {high:.3f}] | {part['score']['iqm']:.3g} "
                f"[{score_low:.3g}, {score_high:.3g}] |"
            )
        lines += [
            "",
            "| case | controller | success | score | linear | " + " | ".join(METRICS[m] for m in metrics) + " |",
            "|---|---|---|---|---|" + "---:|" * len(metrics),
        ]
        for name in names:
            for controller, summary in results["scenarios"][name].items():
                lines.append(f"| {name} | {controller} | " + " | ".join(_case_cells(summary, metrics)) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def _case_cells(summary: dict[str, Any], metrics: tuple[str, ...]) -> list[str]:
    k, n = summary["successes"], summary["episodes"]
    if summary["success_ci95"] is None:
        success = f"{k}/{n} (deterministic)"
    else:
        low, high = summary["success_ci95"]
        success = f"{k}/{n} [{low:.2f}, {high:.2f}]"
    if k < n:
        failures = ", ".join(f"{count} {kind}" for kind, count in summary["failures"].items() if count)
        success += f"; {failures}, median at {summary['median_failure_time_s']:.1f} s"
    linear = summary["linear"]
    linear_text = (
        "-"
        if linear is None
        else (
            ("stable" if linear["nominal"] else "UNSTABLE")
            + (f", {linear['stable_models']}/{linear['models']} models" if linear["models"] > 1 else "")
        )
    )
    cells = [success, _format_cell(summary["score"]), linear_text]
    cells += [_format_cell(summary[m]) + (f" (n {summary[m]['n']})" if summary[m]["n"] != n else "") for m in metrics]
    return cells


def _format_cell(value: dict[str, float]) -> str:
    if value["mean"] is None or math.isnan(value["mean"]):
        return "-"
    if value["ci95"] is None or math.isnan(value["ci95"]):
        return f"{value['mean']:.3g}"
    return f"{value['mean']:.3g} +/- {value['ci95']:.2g}"


def write_outputs(results: dict[str, Any], out_dir: Path, json_path: Path | None = None) -> list[Path]:
    from baselines import benchmark_plots

    out_dir.mkdir(parents=True, exist_ok=True)
    shown = set(benchmark_plots.shown_controllers(results))  # the figures' controllers: the only traces kept
    results = {**results, "traces": {case: {c: t for c, t in by.items() if c in shown} for case, by in results["traces"].items()}}
    (out_dir / "benchmark.md").write_text(markdown_table(results))
    json_file = json_path if json_path is not None else out_dir / "benchmark.json"
    json_file.parent.mkdir(parents=True, exist_ok=True)
    json_file.write_text(json.dumps(_finite(results), indent=1) + "\n")
    return [out_dir / "benchmark.md", json_file, *benchmark_plots.write_plots(results, out_dir)]


def rewrite_outputs(json_path: Path, out_dir: Path) -> list[Path]:
    """benchmark.md and the plots again from a benchmark JSON (no episode flown)."""
    return write_outputs(json.loads(json_path.read_text()), out_dir, json_path)


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_finite(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
