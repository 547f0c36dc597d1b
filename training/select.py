"""Which training run ships: a rule fixed before any test-split result is seen.

Each run of ``flexlaunch train`` evaluates its policy periodically on the validation part of
the train split (the train cases on seeds of their own; ``EvalCallback`` writes
``evaluations.npz`` and keeps ``best_model.zip``). Validation scores the benchmark's score
whatever the training reward (``train.VALIDATION_REWARD``: an episode's return is minus its steps
times its score), so the best model is the one of lowest mean validation score. The run that
ships is the one whose best validation mean return is highest; its ``best_model.zip`` is the
shipped policy. Ties go to the lower training seed. Between configs (runs of other histories,
say), ``choose_config`` decides first, on the revalidated mean and the precision once settled
(``precise_plants``), and where a rule names them, the plants held without a limit cycle or
chatter (``still_plants``). The test split plays no part.
"""

from __future__ import annotations

import json
import math
import numbers
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

from training.algorithms import algorithm_class
from training.policy import check_control_period, history_of


def validation_return(run_dir: Path) -> float:
    """The best mean return over the run's validation evaluations (EvalCallback's evaluations.npz)."""
    path = Path(run_dir) / "evaluations.npz"
    if not path.is_file():
        raise ValueError(f"{path} is missing: not a finished flexlaunch train run")
    results = np.load(path)["results"]  # (n_evaluations, n_episodes)
    return float(np.max(results.mean(axis=1)))


def _metadata(run_dir: Path) -> dict:
    path = Path(run_dir) / "metadata.json"
    if not path.is_file():
        raise ValueError(f"{path} is missing: {run_dir} is not a finished flexlaunch train run (a folder with metadata.json)")
    return dict(json.loads(path.read_text()))


def training_seed(run_dir: Path) -> int:
    return int(_metadata(run_dir)["seed"])


def _validation_kind(run_dir: Path) -> str:
    """What a run's validation scored: "score", or the env's reward for runs from before the key."""
    return str(_metadata(run_dir).get("validation_reward", "env"))


def choose(run_dirs: list[Path]) -> Path:
    """The run to ship: the highest best validation return; ties to the lower seed."""
    if not run_dirs:
        raise ValueError("no training runs to choose from")
    kinds = {_validation_kind(run) for run in run_dirs}
    if len(kinds) > 1:  # an exp(-c) return and minus a score are not on one scale
        raise ValueError(f"the runs were validated on different rewards ({sorted(kinds)}): choose among runs of one kind")
    lengths = {_metadata(run).get("validation_episode_steps") for run in run_dirs}
    if len(lengths) > 1:  # a return is minus the steps times the score: episodes of other lengths do not compare
        raise ValueError(f"the runs' validation episodes differ in length ({sorted(map(str, lengths))} steps)")
    histories = {json.dumps(history_of(_metadata(run)), sort_keys=True) for run in run_dirs}
    if len(histories) > 1:  # runs of two configs: choose_config decides between configs, then this among one's seeds
        raise ValueError(
            f"the runs read different histories (frame stack, tail, error integral: {sorted(histories)}): choose among"
            " the runs of one config; select.choose_config decides between configs"
        )
    digests = {_metadata(run).get("validation_cases") for run in run_dirs}
    if len(digests) > 1:  # e.g. runs from before and after the train split's steps widened
        raise ValueError(
            f"the runs validated on different cases (train.validation_cases_digest: {sorted(map(str, digests))}):"
            " compare them with python -m training.select --revalidate, which flies each on today's validation episodes"
        )
    return max(run_dirs, key=lambda run: (validation_return(run), -training_seed(run)))


def runs_table(run_dirs: list[Path]) -> str:
    """A markdown table of training runs: seed, wall time, steps, training reward, the best
    validation return and what it says per episode (the mean validation score, for runs whose
    validation scored the benchmark's score), and which one ships by ``choose``."""
    shipped = choose(run_dirs)
    lines = [
        "| run | seed | steps | wall time (s) | training reward | best validation return | as a mean score | ships |",
        "|---|---:|---:|---:|---|---:|---:|---|",
    ]
    for run in sorted(run_dirs, key=training_seed):
        metadata = _metadata(run)
        best = validation_return(run)
        steps = metadata.get("validation_episode_steps")
        as_score = f"{-best / steps:.3g}" if _validation_kind(run) == "score" and steps else "-"
        lines.append(
            f"| {Path(run).name} | {metadata['seed']} | {metadata['timesteps']} | {metadata['wall_time_s']:.0f} |"
            f" {metadata.get('reward', 'env')} | {best:.4g} | {as_score} | {'yes' if run == shipped else ''} |"
        )
    return "\n".join(lines)


def settled_table(run_dirs: list[Path], step_deg: float | None = None) -> str:
    """A markdown table of ``settled_motion`` per run (on ``step_deg``, default the cases' 2 deg),
    one column per calm train case: the settled error (deg), and where the loop still moves, the
    limit cycle's frequency and the actuator moment's RMS ("0.35 deg, 0.9 Hz, 0.27 kN m");
    "failed" where it did not hold. Below it, the runs' ``precise_plants`` and ``still_plants``
    as one config's."""
    rows = {run: settled_motion(run, step_deg=step_deg) for run in run_dirs}
    cases = list(next(iter(rows.values())))
    lines = [
        f"| run | seed | {' | '.join(cases)} |",
        "|---|---:|" + "---:|" * len(cases),
    ]
    for run, motions in rows.items():
        cells = [motion.describe() for motion in (motions[case] for case in cases)]
        lines.append(f"| {run} | {training_seed(run)} | {' | '.join(cells)} |")
    errors = [{case: motion.error_deg for case, motion in motions.items()} for motions in rows.values()]
    moments = [{case: motion.moment_rms_kn_m for case, motion in motions.items()} for motions in rows.values()]
    step = "the cases' 2 deg step" if step_deg is None else f"a {step_deg:g} deg step (the precision bound is the 2 deg step's)"
    lines.append(
        f"\nas one config, on {step}: {precise_plants(errors)} precise plants (median settled error <="
        f" {PRECISION_DEG:g} deg), {still_plants(moments)} still plants (median actuator-moment RMS < {CYCLE_MOMENT_KN_M:g} kN m)"
    )
    return "\n".join(lines)


class Revalidation(NamedTuple):
    scores: np.ndarray  # per validation episode, the benchmark's score
    failed: np.ndarray  # per episode, whether it ended before its last step (diverged or broke up)


def revalidated_scores(run_dir: Path, config_path: Path | None = None, episodes_per_case: int | None = None) -> Revalidation:
    """The per-episode scores and failures of a run's ``best_model.zip`` on the validation part of the train
    split as it is now (``train.validation_env`` of the run's seed, under ``config_path``, by
    default the shipped config of the run's algorithm; ``episodes_per_case`` in place of its
    ``eval_episodes_per_scenario``), read through the run's own history (its frame stack,
    tail and error integral, from its metadata). A run's own ``evaluations.npz`` holds the split it was
    trained on, and its best of several evaluations, each on other episodes; this flies runs of
    either split on today's cases, a run of seed s on the episodes of seed s, so two configs'
    runs of one seed meet the same episodes: configs compare on validation, never on the test
    split. The run's recorded observation scale must be today's (``train.OBSERVATION_SCALE``)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from training import train

    metadata = _metadata(run_dir)
    algo = str(metadata["algo"])
    config = train.load_config(config_path or train.shipped_config(algo), algo)
    if episodes_per_case is not None:
        if isinstance(episodes_per_case, bool) or not isinstance(episodes_per_case, int) or episodes_per_case < 1:
            raise ValueError(f"episodes per case must be a positive integer, got {episodes_per_case!r}")
        config = {**config, "eval_episodes_per_scenario": episodes_per_case}
    # the episodes are the config's, the history the run's own (it is not part of the episodes' digest)
    config = {**config, **history_of(metadata)}
    recorded = np.asarray(metadata.get("observation_scale", []), dtype=float)
    if recorded.shape != train.OBSERVATION_SCALE.shape or not np.allclose(recorded, train.OBSERVATION_SCALE):
        raise ValueError(
            f"{run_dir} scaled its observations by {recorded.tolist()}, today's scale is"
            f" {train.OBSERVATION_SCALE.tolist()}: its policy would read other inputs"
        )
    env = train.validation_env(config, int(metadata["seed"]))
    dt_s = float(env.unwrapped.control_settings.dt_s)  # the validation episodes' control period
    check_control_period(str(run_dir), config["error_integral"], metadata.get("control_dt_s"), dt_s)
    model = algorithm_class(algo).load(Path(run_dir) / "best_model.zip", device="cpu")
    episodes = env.num_envs
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True)
    steps = train.validation_episode_steps(config)
    return Revalidation(-np.asarray(returns, dtype=float) / steps, np.asarray(lengths) < steps)


SETTLED_HORIZON_S, SETTLED_LAST_S = 60.0, 10.0
# Between configs (fixed before the frame-tail runs were flown): precision once settled counts
# beside the validation mean, which a failure's 900 per unflown step dominates. PRECISION_DEG is
# PD's largest settled error over the calm train plants where it settles (0.150 deg on the paper's
# sloshing with ideal sensors; 0.097-0.105 on the others; the LQG, with integral action, 1e-4 or
# less on all eight); MEAN_SCORE_SLACK (22 of 222) is 1.35 standard errors of a five-seed mean
# (the 48-frame PPO seeds' revalidated means: standard deviation 37), about one of the
# difference of two such means.
PRECISION_DEG, MEAN_SCORE_SLACK = 0.15, 0.10


def _plants_by_median(values_per_seed: list[dict[str, float]], what: str) -> dict[str, float]:
    """Per calm plant, the median over seeds of a settled quantity (a failed seed's nan or inf
    enters the median as the largest value); every seed must cover the same plants."""
    if not values_per_seed:
        raise ValueError(f"no seeds' settled {what} given")
    plants = set(values_per_seed[0])
    if any(set(values) != plants for values in values_per_seed):
        raise ValueError(f"the seeds' settled {what} cover different plants")
    return {
        plant: float(np.median([v[plant] if math.isfinite(v[plant]) else math.inf for v in values_per_seed])) for plant in plants
    }


def precise_plants(errors_per_seed: list[dict[str, float]], precision_deg: float = PRECISION_DEG) -> int:
    """How many calm train plants a config flies precisely: those on which the median over its
    seeds of ``settled_errors`` is at most ``precision_deg`` (a failed seed's inf enters the
    median as the largest error)."""
    return sum(median <= precision_deg for median in _plants_by_median(errors_per_seed, "errors").values())


def choose_config(candidates: dict[str, tuple[float, ...]], slack: float = MEAN_SCORE_SLACK) -> str:
    """The config that ships, from each config's (revalidated mean score over its seeds, then one
    or more counts, each better when larger: ``precise_plants``, or ``still_plants`` first and
    then ``precise_plants``): among the configs whose mean is within ``slack`` (a fraction) of the
    lowest, the one with the most of the first count, ties to the next count, then to the lower
    mean. Validation only."""
    if not candidates:
        raise ValueError("no configs to choose from")
    if not slack >= 0.0:
        raise ValueError(f"the slack must be a fraction >= 0, got {slack!r}")
    if any(not isinstance(value[0], numbers.Real) or not value[0] >= 0.0 for value in candidates.values()):
        raise ValueError(f"mean scores must be numbers >= 0, got {candidates}")  # a score is a mean cost: never negative
    if len({len(value) for value in candidates.values()}) > 1 or any(len(value) < 2 for value in candidates.values()):
        raise ValueError(f"every config needs its mean and the same counts, got {candidates}")
    counts = [count for value in candidates.values() for count in value[1:]]
    if any(isinstance(count, bool) or not isinstance(count, numbers.Integral) or count < 0 for count in counts):
        raise ValueError(f"the counts (precise or still plants) must be integers >= 0, got {candidates}")
    lowest = min(value[0] for value in candidates.values())
    near = {name: value for name, value in candidates.items() if value[0] <= lowest * (1.0 + slack)}
    return min(near, key=lambda name: (*(-count for count in near[name][1:]), near[name][0]))


# Below this actuator-moment RMS the settled loop is called still (no cycle named): 1/10 of the
# 0.5 deg step's peak moment under PD (2.48 kN m, docs/benchmark.md).
CYCLE_MOMENT_KN_M = 0.25


def still_plants(moments_per_seed: list[dict[str, float]], limit_kn_m: float = CYCLE_MOMENT_KN_M) -> int:
    """How many calm train plants a config flies without a limit cycle: those on which the median
    over its seeds of the settled actuator-moment RMS (``SettledMotion.moment_rms_kn_m``, kN m) is
    below ``limit_kn_m`` (the level at which ``describe`` names a cycle). A failed seed's nan
    enters the median as the largest moment."""
    if not limit_kn_m > 0.0:
        raise ValueError(f"the still plants' moment limit must be a positive number of kN m, got {limit_kn_m!r}")
    return sum(median < limit_kn_m for median in _plants_by_median(moments_per_seed, "moments").values())


class SettledMotion(NamedTuple):
    """How a loop flies once settled (``controller_settled_motion``): the largest pitch error (deg;
    inf if it failed), the dominant frequency of the pitch error's motion (Hz;
    ``dominant_frequency_hz``; nan if it failed or the window holds under 4 trace samples) and the
    actuator moment's RMS (kN m, nan if it failed)."""

    error_deg: float
    cycle_hz: float
    moment_rms_kn_m: float

    def describe(self) -> str:
        if not math.isfinite(self.error_deg):
            return "failed"
        if not self.moment_rms_kn_m >= CYCLE_MOMENT_KN_M:  # a nan moment names no cycle either
            return f"{self.error_deg:.3g} deg"
        frequency = f", {self.cycle_hz:.2g} Hz" if math.isfinite(self.cycle_hz) else ""
        return f"{self.error_deg:.3g} deg{frequency}, {self.moment_rms_kn_m:.2g} kN m"


def dominant_frequency_hz(samples: np.ndarray, dt_s: float) -> float:
    """The frequency (Hz) of the largest periodogram bin of ``samples`` spaced ``dt_s`` apart, their
    linear trend removed (a loop still closing on its command is no cycle) and the 0 Hz bin left
    out; resolution 1 / (n dt_s). Content above the Nyquist frequency 1 / (2 dt_s) folds below it.
    nan where a sample is not finite or nothing is left once the trend is removed."""
    from scipy.signal import detrend

    values = np.asarray(samples, dtype=float)
    if values.ndim != 1 or values.size < 4:
        raise ValueError(f"a dominant frequency needs at least 4 samples in one row, got shape {values.shape}")
    if not np.isfinite(values).all():
        return math.nan
    power = np.abs(np.fft.rfft(detrend(values, type="linear"))) ** 2
    if not power[1:].max() > 1e-24 * max(float(np.sum(values**2)), 1e-300):  # a straight line: no motion to name
        return math.nan
    return float(np.fft.rfftfreq(values.size, dt_s)[1 + int(np.argmax(power[1:]))])


def settled_motion(
    run_dir: Path, horizon_s: float = SETTLED_HORIZON_S, last_s: float = SETTLED_LAST_S, step_deg: float | None = None
) -> dict[str, SettledMotion]:
    """``controller_settled_motion`` of a run's best model."""
    from training.policy import SB3Policy

    policy = SB3Policy.load(Path(run_dir) / "best_model.zip").batch_invariant()
    return controller_settled_motion(policy, horizon_s, last_s, step_deg)


def settled_errors(run_dir: Path, horizon_s: float = SETTLED_HORIZON_S, last_s: float = SETTLED_LAST_S) -> dict[str, float]:
    """Precision once settled, which the validation mean cannot see (a failed episode's 900 per
    unflown step swamps a limit cycle): per calm plant of the train split's matrix (no
    turbulence), flown on the nominal model with the paper's 2 deg step (deterministic, so one
    flight each), the largest pitch error (deg) of the run's best model at any step of the last
    ``last_s`` of ``horizon_s`` (the trace's per-window extremes), inf if it failed. The train
    split's plants only: this is validation, the test split plays no part."""
    return {name: motion.error_deg for name, motion in settled_motion(run_dir, horizon_s, last_s).items()}


def controller_settled_errors(
    controller: Any, horizon_s: float = SETTLED_HORIZON_S, last_s: float = SETTLED_LAST_S
) -> dict[str, float]:
    """``settled_errors`` of any controller (a classical law too: the reference the precision
    rule, ``PRECISION_DEG``, compares with)."""
    return {name: motion.error_deg for name, motion in controller_settled_motion(controller, horizon_s, last_s).items()}


def check_settled_step(step_deg: float) -> float:
    """A settled check's step (deg): finite and within training's random steps
    (``TRAINING_DISTRIBUTION["random_step_max_deg"]``), so the flight stays inside the train split."""
    from flexlaunch_env.sim.scenarios import TRAINING_DISTRIBUTION

    largest = float(cast(float, TRAINING_DISTRIBUTION["random_step_max_deg"]))
    if isinstance(step_deg, bool) or not isinstance(step_deg, numbers.Real) or not abs(float(step_deg)) <= largest:
        raise ValueError(f"the settled check's step must be a number in [-{largest:g}, {largest:g}] deg, got {step_deg!r}")
    return float(step_deg)


def controller_settled_motion(
    controller: Any, horizon_s: float = SETTLED_HORIZON_S, last_s: float = SETTLED_LAST_S, step_deg: float | None = None
) -> dict[str, SettledMotion]:
    """``SettledMotion`` of any controller over the last ``last_s`` of ``horizon_s``, per calm plant
    of the train split's matrix (``settled_errors``' flights), on the cases' own step (the
    paper's 2 deg) or a step of ``step_deg`` (``check_settled_step``). The frequency and the RMS
    read the trace's samples (one every TRACE_EVERY steps: 10 Hz, so cycles up to 5 Hz, resolved
    to 1 / last_s; faster ones alias below 5 Hz). A chatter at a multiple of 5 Hz is sampled at
    one phase: the period-2 (50 Hz) chatter of a policy that flips its command every step shows
    its full amplitude as the RMS (at 0 Hz), but a 25 or 10 Hz one could show anywhere from 0
    to its peak, so a still plant here does not rule out every fast chatter; the error reads
    every step's extremes."""
    from baselines.benchmark import TRACE_EVERY, run_episodes  # the benchmark's flight loop (lazy: baselines imports this)
    from flexlaunch_env.sim.scenarios import matrix_cases

    if not 0.0 < last_s <= horizon_s:
        raise ValueError(f"last_s = {last_s:g} s must lie in (0, horizon_s = {horizon_s:g}] s")
    step = {} if step_deg is None else {"pitch_command_deg": check_settled_step(step_deg)}
    motions: dict[str, SettledMotion] = {}
    for name, options in matrix_cases().items():
        if options["turbulence"] != "none":
            continue
        batch = run_episodes(controller, {**options, **step}, 1, 0, horizon_s, linear=False)
        if not batch.success[0]:
            motions[name] = SettledMotion(math.inf, math.nan, math.nan)
            continue
        trace = batch.trace
        time_s = np.asarray(trace["time_s"]).ravel()
        window = time_s > horizon_s - last_s  # trace windows ending in the last last_s
        if not window.any():
            raise ValueError(f"last_s = {last_s:g} s holds no trace window (one every {TRACE_EVERY} steps): give a longer one")
        command_deg = np.asarray(trace["theta_cmd_deg"])[window, 0]  # a step: constant within each window
        extremes_deg = [np.asarray(trace[f"theta_deg:{end}"])[window, 0] for end in ("min", "max")]  # every step's
        error_deg = float(max(np.max(np.abs(extreme - command_deg)) for extreme in extremes_deg))
        sampled_error = command_deg - np.asarray(trace["theta_deg"])[window, 0]
        moment = np.asarray(trace["actuator_moment_kn_m"])[window, 0]
        dt_s = float(np.median(np.diff(time_s))) if time_s.size > 1 else math.nan
        cycle_hz = dominant_frequency_hz(sampled_error, dt_s) if sampled_error.size >= 4 else math.nan
        motions[name] = SettledMotion(error_deg, cycle_hz, float(np.sqrt(np.mean(moment**2))))
    return motions


def main(arguments: list[str] | None = None) -> int:
    """``python -m training.select RUN...``: the runs table and the run that ships;
    ``--revalidate [--episodes N] [--config YAML] RUN...``: each run's best model on today's
    validation episodes (N per case, default the config's; those of YAML, default each run's
    shipped ALGO.yaml), with the failures among them; ``--settled [--step-deg X] RUN...``: each
    run's ``settled_motion`` on the train split's calm plants (on an X deg step)."""
    import argparse

    from flexlaunch_env.tools.cli import _positive_int  # the flexlaunch commands' own check

    parser = argparse.ArgumentParser(prog="python -m training.select", description=main.__doc__)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--revalidate", action="store_true")
    parser.add_argument(
        "--settled",
        action="store_true",
        help="each run's largest pitch error over the last 10 of 60 s on the train split's calm plants (nominal, the"
        " paper's 2 deg step or --step-deg), and where the loop still moves, its cycle's frequency and actuator-moment RMS",
    )
    parser.add_argument(
        "--step-deg",
        type=float,
        help="with --settled: fly this step instead of the cases' 2 deg (within training's random steps)",
    )
    parser.add_argument("--episodes", type=_positive_int, help="with --revalidate: validation episodes per train case")
    parser.add_argument(
        "--config",
        type=Path,
        help="with --revalidate: the config whose validation episodes to fly (default: the shipped ALGO.yaml)",
    )
    options = parser.parse_args(arguments)
    for name in ("episodes", "config"):
        if getattr(options, name) is not None and not options.revalidate:
            parser.error(f"--{name} goes with --revalidate")
    if options.settled and options.revalidate:
        parser.error("--settled and --revalidate are two reports: give one")
    if options.step_deg is not None:
        if not options.settled:
            parser.error("--step-deg goes with --settled")
        try:
            check_settled_step(options.step_deg)
        except ValueError as error:
            parser.error(str(error))
    flies = options.revalidate or options.settled
    needed = ("metadata.json", "best_model.zip") if flies else ("metadata.json", "evaluations.npz")
    for run in options.runs:  # every argument checked before any run is flown
        missing = [name for name in needed if not (run / name).is_file()]
        if missing:
            wanted = " and ".join(needed)
            parser.error(f"{run} is not a finished flexlaunch train run (a folder with {wanted}; missing {', '.join(missing)})")
    if options.settled:
        print(settled_table(options.runs, options.step_deg))
        return 0
    if not options.revalidate:
        print(runs_table(options.runs))
        print(f"\nships: {choose(options.runs)}")
        return 0
    print("| run | seed | episodes | mean validation score (today's split) | median | failed |\n|---|---:|---:|---:|---:|---:|")
    for run in options.runs:
        scores, failed = revalidated_scores(run, options.config, episodes_per_case=options.episodes)
        print(
            f"| {run} | {training_seed(run)} | {scores.size} | {scores.mean():.4g} | {np.median(scores):.4g} | {failed.sum()} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
