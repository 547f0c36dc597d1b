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


def choose(run_dirs: list[Path]) -> Path:
    """The run to ship: the highest best validation return; ties to the lower seed."""
    if not run_dirs:
        raise ValueError("no training runs to choose from")
    return max(run_dirs, key=lambda run: (validation_return(run), -training_seed(run)))
