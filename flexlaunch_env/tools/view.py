"""``flexlaunch view``: record controllers flying one scenario into one rerun recording.

Each controller is its own entity tree (``/<controller>/ep000/...``) in the same recording,
so the viewer shows them side by side on one time axis.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2


def entity_name(controller_name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", controller_name.lower()).strip("_")


def record_episode(controller: Any, recording: Any, prefix: str, seed: int, **options: Any) -> dict[str, float]:
    """Fly one episode of ``controller`` under ``options`` and record it under ``prefix``."""
    from flexlaunch_env.env import bind_controller
    from flexlaunch_env.tools.rerun_recorder import RerunRecorder

    env = RerunRecorder(gym.make("FlexLaunch-v2", **options), recording=recording, prefix=prefix)
    controller = bind_controller(controller, env)
    observation, _ = env.reset(seed=seed)
    state, start = None, np.array([True])
    terminated = truncated = False
    info: dict[str, float] = {}
    while not (terminated or truncated):
        action, state = controller.predict(observation, state, start)
        start = np.array([False])
        observation, _, terminated, truncated, info = env.step(action)
    env.close()
    return info


def record_controllers(controllers: list[Any], options: dict[str, Any], path: Path | None, spawn: bool, seed: int = 0) -> None:
    import rerun as rr

    from flexlaunch_env.tools.rerun_recorder import blueprint

    recording = rr.RecordingStream("flexlaunch")
    names = [entity_name(controller.name) for controller in controllers]
    layout = rr.blueprint.Blueprint(rr.blueprint.Tabs(*[blueprint(name).root_container for name in names]))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        recording.save(path, default_blueprint=layout)
    elif spawn:
        recording.spawn(default_blueprint=layout)
    for controller, name in zip(controllers, names, strict=True):
        info = record_episode(controller, recording, name, seed, **options)
        outcome = info.get("termination", "completed")
        print(
            f"  {controller.name}: {outcome}, theta = {np.degrees(info['theta_rad']):.2f} deg at t = {info['time_s']:.2f} s",
            flush=True,
        )
    recording.flush()
    recording.disconnect()
