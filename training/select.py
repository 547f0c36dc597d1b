"""Which training run ships: a rule fixed before any test-split result is seen.

Each run of ``flexlaunch train`` evaluates its policy periodically on the validation part of
the train split (the train cases on seeds of their own; ``EvalCallback`` writes
``evaluations.npz`` and keeps ``best_model.zip``). Validation scores the benchmark's score
whatever the training reward (``train.VALIDATION_REWARD``: an episode's return is minus its steps
times its score), so the best model is the one of lowest mean validation score. The run that
ships is the one whose best validation mean return is highest; its ``best_model.zip`` is the
shipped policy. Ties go to the lower training seed. The test split plays no part.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def validation_return(run_dir: Path) -> float:
    """The best mean return over the run's validation evaluations (EvalCallback's evaluations.npz)."""
    path = Path(run_dir) / "evaluations.npz"
    if not path.is_file():
        raise ValueError(f"{path} is missing: not a finished flexlaunch train run")
    results = np.load(path)["results"]  # (n_evaluations, n_episodes)
    return float(np.max(results.mean(axis=1)))


def _metadata(run_dir: Path) -> dict:
    return dict(json.loads((Path(run_dir) / "metadata.json").read_text()))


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


if __name__ == "__main__":  # python -m training.select RUN [RUN ...]: the table, then the run that ships
    import sys

    runs = [Path(argument) for argument in sys.argv[1:]]
    print(runs_table(runs))
    print(f"\nships: {choose(runs)}")
