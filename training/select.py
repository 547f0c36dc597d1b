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


def training_seed(run_dir: Path) -> int:
    return int(json.loads((Path(run_dir) / "metadata.json").read_text())["seed"])


def _validation_kind(run_dir: Path) -> str:
    """What a run's validation scored: "score", or the env's reward for runs from before the key."""
    return str(json.loads((Path(run_dir) / "metadata.json").read_text()).get("validation_reward", "env"))


def choose(run_dirs: list[Path]) -> Path:
    """The run to ship: the highest best validation return; ties to the lower seed."""
    if not run_dirs:
        raise ValueError("no training runs to choose from")
    kinds = {_validation_kind(run) for run in run_dirs}
    if len(kinds) > 1:  # an exp(-c) return and minus a score are not on one scale
        raise ValueError(f"the runs were validated on different rewards ({sorted(kinds)}): choose among runs of one kind")
    return max(run_dirs, key=lambda run: (validation_return(run), -training_seed(run)))


def _episode_steps(metadata: dict) -> int:
    """The steps of one validation episode of a run: its config's episode length over dt."""
    from flexlaunch_env.sim.core import make_config
    from training.train import load_config

    config = load_config(Path(metadata["config"]), metadata["algo"])
    return int(make_config(**config["env_kwargs"]).max_steps)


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
        metadata = json.loads((Path(run) / "metadata.json").read_text())
        best = validation_return(run)
        as_score = f"{-best / _episode_steps(metadata):.3g}" if metadata.get("validation_reward") == "score" else "-"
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
