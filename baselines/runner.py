"""The ``flexlaunch benchmark`` job: choose controllers and scenarios, run, write outputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.benchmark import HORIZON_S, algorithm_aggregate, rl_verdicts, run_benchmark, write_outputs
from baselines.filtered_pd import FilteredPDController
from baselines.lqg import LQGController
from baselines.pd import PDController
from flexlaunch_env.sim.scenarios import SPLITS, figure_cases, split

# The shipped run's best model on validation (training/select.py), never chosen on the test split.
POLICIES = Path(__file__).resolve().parent.parent / "training" / "policies"
SHIPPED_POLICY = POLICIES / "ppo" / "best_model.zip"
SHIPPED_POLICIES = {"rl": SHIPPED_POLICY, "rl_sac": POLICIES / "sac" / "best_model.zip"}  # each algorithm's chosen run
DEFAULT_EPISODES, QUICK_EPISODES = 20, 3


def controller_by_key(key: str, policy: Path | None = None) -> Any:
    """'pd', 'filtered_pd', 'lqg', 'rl' (the shipped PPO policy unless ``policy`` is given) or
    'rl_sac' (the shipped SAC policy unless ``policy`` is given). A trained policy comes in its
    row-exact form (``SB3Policy.batch_invariant``): a row's action does not depend on its batch."""
    if key == "pd":
        return PDController()
    if key == "filtered_pd":
        return FilteredPDController()
    if key == "lqg":
        return LQGController()
    if key in SHIPPED_POLICIES:
        path = policy if policy is not None else SHIPPED_POLICIES[key]
        if not path.is_file():
            raise ValueError(f"no RL policy at {path}; train one (flexlaunch train) or leave 'rl' out")
        from training.policy import SB3Policy

        return SB3Policy.load(path).batch_invariant()  # row-exact float32 layers: 2.8-3.4x faster a call than the float64 einsum
    raise ValueError(f"controller {key!r}; choose one of {CONTROLLER_KEYS}")


CONTROLLER_KEYS = ("pd", "filtered_pd", "lqg", "rl", "rl_sac")


def controllers(policy: Path | None, with_rl: bool, rl_runs: list[Path] | None = None) -> list[Any]:
    """The classical controllers, then the RL policy: the shipped one (or ``policy``), or one per
    training run in ``rl_runs`` (each run's best_model.zip, named by algorithm and seed, grouped
    by algorithm for the statistics over seeds)."""
    if rl_runs and (policy is not None or not with_rl):
        raise ValueError("--rl-runs flies the runs' policies: it cannot go with --policy or --no-rl")
    chosen = [controller_by_key(key, policy) for key in CONTROLLER_KEYS if key not in SHIPPED_POLICIES]
    if rl_runs:
        chosen += [rl_run_policy(run) for run in rl_runs]
        from training.select import choose

        for members in rl_groups(chosen).values():  # runs one group cannot rank (mixed validations) fail here, before any flight
            choose([member.run for member in members])
    elif with_rl:
        chosen.append(controller_by_key("rl", policy))
    return chosen


def rl_run_policy(run: Path) -> Any:
    """A training run's best_model.zip (chosen on validation), named 'RL (ALGO) seed N'."""
    import json

    from training.policy import SB3Policy

    metadata_path = run / "metadata.json"
    if not metadata_path.is_file():
        raise ValueError(f"{run} is not a flexlaunch train run (no metadata.json)")
    metadata = json.loads(metadata_path.read_text())
    variant = Path(metadata["config"]).stem  # a run of another config than the shipped ALGO.yaml is named by it
    algo = metadata["algo"].upper()
    group = f"RL ({algo})" if variant == metadata["algo"] else f"RL ({algo}, {variant})"
    policy = SB3Policy.load(run / "best_model.zip", name=f"{group} seed {metadata['seed']}").batch_invariant()
    policy.group = group  # type: ignore[attr-defined]
    policy.run = run  # type: ignore[attr-defined]
    return policy


def run_benchmark_command(
    out_dir: Path,
    json_path: Path | None,
    episodes: int | None,
    quick: bool,
    policy: Path | None,
    with_rl: bool,
    rerun_path: Path | None = None,
    split_name: str = "all",
    rl_runs: list[Path] | None = None,
    workers: int | None = None,
    ray_address: str | None = None,
    rerun_case_names: list[str] | None = None,
    rerun_episodes: list[int] | None = None,
) -> int:
    """``workers``/``ray_address``: the cases as tasks on Ray (``campaign.run_tasks``); without
    either, in this process."""
    from baselines.campaign import check_ray_address, check_workers

    check_workers(workers)
    check_ray_address(ray_address)
    if (rerun_case_names is not None or rerun_episodes is not None) and rerun_path is None:
        raise ValueError("--rerun-cases and --rerun-episodes choose what --rerun FILE records: give --rerun")
    recorded = rerun_cases(rerun_case_names)
    flown = episodes if episodes is not None else (QUICK_EPISODES if quick else DEFAULT_EPISODES)
    if rerun_episodes is not None and (not rerun_episodes or min(rerun_episodes) < 0 or max(rerun_episodes) >= flown):
        raise ValueError(f"--rerun-episodes must be episodes the benchmark flies, in [0, {flown}), got {rerun_episodes}")
    if workers is None and ray_address is None:
        workers = 1
    names = SPLITS if split_name == "all" else (split_name,)
    splits = {name: split(name) for name in names}  # raises on an unknown split, before any work
    if quick:  # the paper's figure cases of the test split
        splits = {"test": {name: split("test")[name] for name in figure_cases().values()}}
    n_episodes = episodes if episodes is not None else (QUICK_EPISODES if quick else DEFAULT_EPISODES)
    if n_episodes < 2:
        raise ValueError(f"--episodes must be at least 2 for a confidence interval, got {n_episodes}")
    chosen = controllers(policy, with_rl, rl_runs)
    cases = sum(len(scenarios) for scenarios in splits.values())
    print(
        f"benchmark: {len(chosen)} controllers x {cases} cases ({', '.join(splits)}) x {n_episodes} episodes"
        f" of {HORIZON_S:g} s -> {out_dir}",
        flush=True,
    )
    results = run_benchmark(chosen, splits, n_episodes, workers=workers, ray_address=ray_address)
    if rl_runs:
        results["algorithms"] = algorithm_summaries(results, chosen)
        if "test" in results["splits"]:
            results["rl_verdicts"] = rl_verdicts(results)  # issue #14's bar, also in benchmark.md
    paths = write_outputs(results, out_dir, json_path)
    for name in splits:
        for controller, summary in results["controllers"].items():
            part = summary[name]
            low, high = part["score"]["ci95"]
            print(
                f"{name:5s} | {controller}: success {part['successes']}/{part['episodes']}, score IQM"
                f" {part['score']['iqm']:.3g} [{low:.3g}, {high:.3g}]"
            )
    print("wrote " + ", ".join(str(path) for path in paths))
    if rerun_path is not None:
        record_cases(chosen, rerun_path, recorded, rerun_episodes or [0])
    return 0


def rerun_cases(names: list[str] | None) -> dict[str, str]:
    """Entity title -> case name of the cases to record: the paper's figure cases by default,
    else the named cases of either split (an unknown name raises, naming the known ones)."""
    if names is None:
        return dict(figure_cases())
    known = {**split("train"), **split("test")}
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"--rerun-cases: unknown case(s) {unknown}; the cases are {sorted(known)}")
    return {name: name for name in names}


def record_cases(chosen: list[Any], path: Path, cases: dict[str, str], episodes: list[int]) -> None:
    """The chosen episodes of every controller on the chosen cases, as the benchmark flew them
    (the case's seeds, its 60 s horizon), as entity trees of one recording: one tree per case
    (its number-padded title), one per controller inside, one comparison tab per case."""
    import rerun as rr
    import rerun.blueprint as rrb

    from baselines.benchmark import BENCHMARK_SEED, HORIZON_S, scenario_seed
    from flexlaunch_env.tools.rerun_recorder import PALETTE, comparison_tab
    from flexlaunch_env.tools.view import entity_name, record_episode, scenario_entity_name

    scenarios = {**split("train"), **split("test")}
    recording = rr.RecordingStream("flexlaunch_benchmark")
    path.parent.mkdir(parents=True, exist_ok=True)
    entities = {title: scenario_entity_name(title) for title in cases}
    tabs = [comparison_tab([f"{entities[title]}/{entity_name(c.name)}" for c in chosen], name=title) for title in cases]
    recording.save(path, default_blueprint=rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True))
    for title, name in cases.items():
        case = entities[title]
        options = {**scenarios[name], "episode_length_s": HORIZON_S}
        for index, controller in enumerate(chosen):
            for episode in episodes:
                prefix = f"{case}/{entity_name(controller.name)}" + (f"/episode_{episode}" if len(episodes) > 1 else "")
                seed = scenario_seed(BENCHMARK_SEED, name) + episode
                record_episode(controller, recording, prefix, seed, PALETTE[index % len(PALETTE)], case, **options)
    recording.flush()
    recording.disconnect()
    print(
        f"recorded {len(cases)} case(s) x {len(chosen)} controllers x {len(episodes)} episode(s) to {path}"
        f" (open with: rerun {path}; without a display: rerun --web-viewer {path})"
    )


def rl_groups(chosen: list[Any]) -> dict[str, list[Any]]:
    """The training runs' policies among ``chosen`` (``rl_run_policy``), by algorithm group."""
    groups: dict[str, list[Any]] = {}
    for controller in chosen:
        group = getattr(controller, "group", None)
        if group is not None:
            groups.setdefault(group, []).append(controller)
    return groups


def algorithm_summaries(results: dict[str, Any], chosen: list[Any]) -> dict[str, Any]:
    """Per RL algorithm: its seeds' names, the aggregate over seeds per split (rliable's IQM over
    the seeds x cases matrix of mean scores, cases as strata), and the run the rule ships
    (``training.select``: best validation return, never the test split)."""
    from training.select import choose

    summaries: dict[str, dict[str, Any]] = {}
    for group, members in rl_groups(chosen).items():
        names = [member.name for member in members]
        shipped = choose([member.run for member in members])  # each algorithm ships its own
        summaries[group] = {"seeds": names, "shipped_run": str(shipped)}
        for split_name, cases in results["splits"].items():
            summaries[group][split_name] = algorithm_aggregate({case: results["scenarios"][case] for case in cases}, names)
    return summaries
