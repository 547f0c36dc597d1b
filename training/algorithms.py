"""The training algorithms, in one registry: names, where their classes live, how they learn.

Light on purpose (no torch, numba or SB3 at import): the CLI reads the names from here.
"""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple


class Algorithm(NamedTuple):
    module: str  # the package that holds the class
    class_name: str
    on_policy: bool  # learns in whole rollouts of n_steps x envs
    replay: bool  # off-policy: a checkpoint keeps the replay buffer


ALGORITHM_SPECS = {
    "ppo": Algorithm("stable_baselines3", "PPO", on_policy=True, replay=False),
    "sac": Algorithm("stable_baselines3", "SAC", on_policy=False, replay=True),
    "trpo": Algorithm("sb3_contrib", "TRPO", on_policy=True, replay=False),  # tried in SAC's place (training/runs/README.md)
    "tqc": Algorithm("sb3_contrib", "TQC", on_policy=False, replay=True),  # the same
}
ALGORITHMS = tuple(ALGORITHM_SPECS)
ON_POLICY = tuple(name for name, spec in ALGORITHM_SPECS.items() if spec.on_policy)
REPLAY = tuple(name for name, spec in ALGORITHM_SPECS.items() if spec.replay)


def check_algorithm(algo: str) -> Algorithm:
    """``algo``'s entry; an unknown name is refused with the valid ones."""
    if algo not in ALGORITHM_SPECS:
        raise ValueError(f"algo = {algo!r}; choose one of {ALGORITHMS}")
    return ALGORITHM_SPECS[algo]


def algorithm_class(algo: str) -> Any:
    """The Stable-Baselines3 class of ``algo`` (TRPO and TQC from sb3-contrib); its models load with ``.load``."""
    spec = check_algorithm(algo)
    try:
        module = importlib.import_module(spec.module)
    except ModuleNotFoundError as error:
        if (error.name or "").split(".")[0] != spec.module:  # another module missing inside it: its own error
            raise
        package = spec.module.replace("_", "-")
        raise ModuleNotFoundError(f"{spec.class_name} needs {package}: pip install 'flexlaunch[rl]'", name=error.name) from error
    return getattr(module, spec.class_name)
