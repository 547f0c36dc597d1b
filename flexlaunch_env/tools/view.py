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


def scenario_entity_name(title: str) -> str:
    """A scenario's entity name with figure numbers zero-padded, so "Fig. 8" sorts before "Fig. 10"."""
    return re.sub(r"fig_(\d+)", lambda number: f"fig_{number.group(1).zfill(2)}", entity_name(title))


def controller_properties(controller: Any) -> dict[str, str]:
    """What a recording says about a controller: its name, what it observes, and its scalar
    settings (gains, filter frequencies, design weights) where it is a dataclass."""
    import dataclasses

    properties = {"controller": str(getattr(controller, "name", type(controller).__name__))}
    if hasattr(controller, "observes"):
        properties["observes"] = str(controller.observes)
    if dataclasses.is_dataclass(controller):
        for item in dataclasses.fields(controller):
            value = getattr(controller, item.name)
            if isinstance(value, int | float | str) and item.name not in properties:
                properties[f"controller.{item.name}"] = str(value)
            elif dataclasses.is_dataclass(value) and not isinstance(value, type):
                for inner in dataclasses.fields(value):
                    inner_value = getattr(value, inner.name)
                    if isinstance(inner_value, int | float | str):
                        properties[f"controller.{item.name}.{inner.name}"] = str(inner_value)
    return properties


def record_episode(
    controller: Any,
    recording: Any,
    prefix: str,
    seed: int,
    color: tuple[int, int, int] | None = None,
    static_prefix: str | None = None,
    **options: Any,
) -> dict[str, float]:
    """Fly one episode of ``controller`` under ``options`` and record it under ``prefix``."""
    from flexlaunch_env.env import fly_episode
    from flexlaunch_env.tools.rerun_recorder import PALETTE, RerunRecorder

    env = RerunRecorder(
        gym.make("FlexLaunch-v2", **options),
        recording=recording,
        prefix=prefix,
        label=str(getattr(controller, "name", prefix)),
        color=color if color is not None else PALETTE[0],
        static_prefix=static_prefix,
        properties=controller_properties(controller),
    )
    info = fly_episode(controller, env, seed)
    env.close()
    return info


def record_controllers(controllers: list[Any], options: dict[str, Any], path: Path | None, spawn: bool, seed: int = 0) -> None:
    import rerun as rr

    from flexlaunch_env.tools.rerun_recorder import PALETTE, comparison_blueprint

    recording = rr.RecordingStream("flexlaunch")
    names = [entity_name(controller.name) for controller in controllers]
    layout = comparison_blueprint(names)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        recording.save(path, default_blueprint=layout)
    elif spawn:
        recording.spawn(default_blueprint=layout)
    recording.send_recording_name(f"flexlaunch view: {', '.join(controller.name for controller in controllers)}")
    for index, (controller, name) in enumerate(zip(controllers, names, strict=True)):
        color = PALETTE[index % len(PALETTE)]
        info = record_episode(controller, recording, name, seed, color, "", **options)  # one set of mode shapes
        outcome = info.get("termination", "completed")
        print(
            f"  {controller.name}: {outcome}, theta = {np.degrees(info['theta_rad']):.2f} deg at t = {info['time_s']:.2f} s",
            flush=True,
        )
    recording.flush()
    recording.disconnect()
