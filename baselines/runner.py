"""The ``flexlaunch benchmark`` job: choose controllers and scenarios, run, write outputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.benchmark import HORIZON_S, run_benchmark, write_outputs
from baselines.filtered_pd import FilteredPDController
from baselines.lqg import LQGController
from baselines.pd import PDController
from flexlaunch_env.sim.scenarios import SPLITS, figure_cases, split

# The final model of the shipped training run (no checkpoint selection on benchmark seeds).
SHIPPED_POLICY = Path(__file__).resolve().parent.parent / "training" / "policies" / "ppo" / "final_model.zip"
DEFAULT_EPISODES, QUICK_EPISODES = 20, 3


def controller_by_key(key: str, policy: Path | None = None) -> Any:
    """'pd', 'filtered_pd', 'lqg' or 'rl' (the shipped policy unless ``policy`` is given)."""
    if key == "pd":
        return PDController()
    if key == "filtered_pd":
        return FilteredPDController()
    if key == "lqg":
        return LQGController()
    if key == "rl":
        path = policy if policy is not None else SHIPPED_POLICY
        if not path.is_file():
            raise ValueError(f"no RL policy at {path}; train one (flexlaunch train) or leave 'rl' out")
        from training.policy import SB3Policy

        return SB3Policy.load(path)
    raise ValueError(f"controller {key!r}; choose one of {CONTROLLER_KEYS}")


CONTROLLER_KEYS = ("pd", "filtered_pd", "lqg", "rl")


def controllers(policy: Path | None, with_rl: bool) -> list[Any]:
    return [controller_by_key(key, policy) for key in CONTROLLER_KEYS if with_rl or key != "rl"]


def run_benchmark_command(
    out_dir: Path,
    json_path: Path | None,
    episodes: int | None,
    quick: bool,
    policy: Path | None,
    with_rl: bool,
    rerun_path: Path | None = None,
    split_name: str = "all",
) -> int:
    names = SPLITS if split_name == "all" else (split_name,)
    splits = {name: split(name) for name in names}  # raises on an unknown split, before any work
    if quick:  # the paper's figure cases of the test split
        splits = {"test": {name: split("test")[name] for name in figure_cases().values()}}
    n_episodes = episodes if episodes is not None else (QUICK_EPISODES if quick else DEFAULT_EPISODES)
    if n_episodes < 2:
        raise ValueError(f"--episodes must be at least 2 for a confidence interval, got {n_episodes}")
    chosen = controllers(policy, with_rl)
    cases = sum(len(scenarios) for scenarios in splits.values())
    print(
        f"benchmark: {len(chosen)} controllers x {cases} cases ({', '.join(splits)}) x {n_episodes} episodes"
        f" of {HORIZON_S:g} s -> {out_dir}",
        flush=True,
    )
    results = run_benchmark(chosen, splits, n_episodes)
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
        record_figure_cases(chosen, rerun_path)
    return 0


def record_figure_cases(chosen: list[Any], path: Path) -> None:
    """Episode 0 of every controller on the paper's figure cases, as entity trees of one recording."""
    import rerun as rr

    from flexlaunch_env.tools.view import entity_name, record_episode

    scenarios = split("test")
    recording = rr.RecordingStream("flexlaunch_benchmark")
    path.parent.mkdir(parents=True, exist_ok=True)
    recording.save(path)
    for title, name in figure_cases().items():
        for controller in chosen:
            prefix = f"{entity_name(title)}/{entity_name(controller.name)}"
            record_episode(controller, recording, prefix, 0, **scenarios[name])
    recording.flush()
    recording.disconnect()
    print(f"recorded the figure cases to {path} (open with: rerun {path})")
