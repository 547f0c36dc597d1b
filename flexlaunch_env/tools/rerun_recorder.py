"""Record FlexLaunch episodes to rerun (rerun-sdk): signals, modal coordinates, the vehicle.

Per recorded episode, under ``{prefix}/ep{k:03d}/``:

- ``signals/<view>/<series>``: scalar time series on the ``time`` timeline (seconds), sent once
  per episode with ``send_columns``, one view per magnitude in the paper's units (``VIEWS``:
  pitch in deg, swivel rate in deg/s, actuator moment in kN m, deflection in mm, ...), each
  series named and coloured (the controller's colour first);
- ``events``: the episode's end (completed, diverged or break-up) at its instant;
- ``vehicle/{axis,outline,thrust,gyro}``: the deformed launcher every
  ``frame_every_steps`` steps, deflection magnified (factor in the labels);

and, static, ``{static_prefix}/mode_shapes/<mode>``: each elastic mode shape phi_i(x) (one set
per scenario when several controllers share a recording). The recording's properties
(``scenario/<prefix>``) hold the env options, the controller, each episode's seed and how and
when it ended. ``blueprint`` lays out one controller; ``comparison_blueprint`` adds a tab that
overlays every controller's pitch, swivel, swivel rate, moment and deflection. Without a
display, open a recording in the browser: ``rerun --web-viewer FILE.rrd``. Needs the
``viz`` extra: ``pip install 'flexlaunch[viz]'``.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

try:
    import rerun as rr
    import rerun.blueprint as rrb
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError("recording needs rerun-sdk: pip install 'flexlaunch[viz]'") from error

# Views of series of one magnitude each, in the units the paper and the benchmark use:
# view -> ((series name, info key, factor from the info's SI unit), ...).
DEG = math.degrees(1.0)
VIEWS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "pitch_deg": (
        ("theta_deg", "theta_rad", DEG),
        ("theta_cmd_deg", "theta_cmd_rad", DEG),
        ("theta_meas_deg", "theta_meas_rad", DEG),
    ),
    "angle_of_attack_deg": (("alpha_deg", "alpha_rad", DEG), ("alpha_turb_deg", "alpha_turb_rad", DEG)),
    "pitch_rate_deg_s": (("q_deg_s", "q_rad_s", DEG), ("q_meas_deg_s", "q_meas_rad_s", DEG)),
    "swivel_deg": (("eps_deg", "eps_rad", DEG), ("eps_cmd_deg", "eps_cmd_rad", DEG)),
    "swivel_rate_deg_s": (("eps_dot_deg_s", "eps_dot_rad_s", DEG),),
    "swivel_acceleration_deg_s2": (("eps_ddot_deg_s2", "eps_ddot_rad_s2", DEG),),
    "time_on_limits_s": (
        ("on_rate_limit_s", "time_on_rate_limit_s", 1.0),
        ("on_deflection_limit_s", "time_on_deflection_limit_s", 1.0),
    ),
    "gust_m_s": (("gust_m_s", "gust_m_s", 1.0),),
    "deflection_mm": (("peak_deflection_mm", "peak_deflection_m", 1000.0),),
    "load_fraction": (("load_fraction", "load_fraction", 1.0),),
    "actuator_moment_kn_m": (("engine_moment_kn_m", "engine_moment_n_m", 1e-3),),
    "qbar_alpha_kpa_rad": (("qbar_alpha_kpa_rad", "qbar_alpha_pa_rad", 1e-3),),
    "safety_cost": (
        ("cost_load", "cost_load", 1.0),
        ("cost_rate_limit", "cost_rate_limit", 1.0),
        ("cost_deflection_limit", "cost_deflection_limit", 1.0),
    ),
    "reward": (("reward", "reward", 1.0),),
}
# The views a controller's tab shows, and those the comparison tab overlays for every controller.
TAB_VIEWS = ("pitch_deg", "swivel_deg", "swivel_rate_deg_s", "actuator_moment_kn_m", "deflection_mm", "load_fraction")
SIDE_VIEWS = ("pitch_rate_deg_s", "angle_of_attack_deg", "gust_m_s", "safety_cost", "reward", "time_on_limits_s")
COMPARED = (
    ("pitch_deg", "theta_deg"),
    ("swivel_deg", "eps_deg"),
    ("swivel_rate_deg_s", "eps_dot_deg_s"),
    ("actuator_moment_kn_m", "engine_moment_kn_m"),
    ("deflection_mm", "peak_deflection_mm"),
)
PALETTE = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75), (227, 119, 194))
SERIES_STYLE = ((31, 119, 180), (127, 127, 127), (255, 127, 14))  # first, second, third series of a view


def _view(name: str, prefix: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name.replace("_", " "), origin=f"/{prefix}", contents=f"/{prefix}/**/signals/{name}/**")


def controller_tab(prefix: str) -> rrb.Horizontal:
    """One controller: its main signals on the left, the vehicle, the other signals and the
    modal coordinates on the right."""
    return rrb.Horizontal(
        rrb.Vertical(*[_view(name, prefix) for name in TAB_VIEWS]),
        rrb.Vertical(
            rrb.Spatial2DView(name="vehicle", origin=f"/{prefix}", contents=f"/{prefix}/**/vehicle/**"),
            rrb.Tabs(*[_view(name, prefix) for name in SIDE_VIEWS]),
            _view("modes", prefix),
        ),
        name=prefix,
    )


def comparison_tab(prefixes: list[str], name: str = "compare") -> rrb.Horizontal:
    """Every recorded controller's pitch, swivel, swivel rate, actuator moment and deflection
    overlaid (one plot each), beside the vehicles side by side."""
    overlays = [
        rrb.TimeSeriesView(
            name=f"{view.replace('_', ' ')}: every controller",
            origin="/",
            contents=[f"/{prefix}/**/signals/{view}/{series}" for prefix in prefixes],
        )
        for view, series in COMPARED
    ]
    vehicles = [rrb.Spatial2DView(name=prefix, origin=f"/{prefix}", contents=f"/{prefix}/**/vehicle/**") for prefix in prefixes]
    return rrb.Horizontal(rrb.Vertical(*overlays), rrb.Vertical(*vehicles), name=name)


def blueprint(prefix: str) -> rrb.Blueprint:
    return rrb.Blueprint(controller_tab(prefix), collapse_panels=True)


def comparison_blueprint(prefixes: list[str]) -> rrb.Blueprint:
    """The comparison tab first, then one tab per controller."""
    return rrb.Blueprint(
        rrb.Tabs(comparison_tab(prefixes), *[controller_tab(prefix) for prefix in prefixes]), collapse_panels=True
    )


class EpisodeLog:
    """What one env (row ``row`` of a batch) logs: its static content once, and per recorded
    episode the buffered series, the vehicle frames, the end event and the properties."""

    def __init__(
        self,
        rec: Any,
        core: Any,
        row: int,
        prefix: str,
        label: str,
        color: tuple[int, int, int],
        static_prefix: str,
        properties: dict[str, Any],
    ) -> None:
        self.rec, self.core, self.row = rec, core, row
        self.prefix, self.label, self.color, self.static_prefix = prefix, label, color, static_prefix
        self.properties = properties
        self.episode = -1
        self._buffer: dict[str, list[float]] = {}
        self._log_static()

    @property
    def property_name(self) -> str:
        return f"scenario.{self.prefix.replace('/', '.')}"

    def _log_static(self) -> None:
        """The mode shapes under ``static_prefix`` (shared by every controller recorded on one
        scenario: logged again, they overwrite the same static entities) and the scenario as a
        recording property."""
        model = self.core.model
        x = np.linspace(0.0, model.vehicle.length_m, 200)
        if model.modes.n_modes:
            phi = model.modes.phi(x)
            for index, label in enumerate(model.modes.labels):
                shape = phi[:, index] / max(np.max(np.abs(phi[:, index])), 1e-300)
                omega = model.modes.omega_rad_s[index]
                points = np.stack([x, -3.0 * shape], axis=1)
                strip = rr.LineStrips2D([points], labels=[f"{label}: {omega:.1f} rad/s"])
                self.rec.log(f"{self.static_prefix}/mode_shapes/{label}", strip, static=True)
        options = {key: str(value) for key, value in self.core.config.options().items()}
        self.properties.setdefault("controller", self.label)
        properties = {**options, **self._property_strings()}  # the recorder's own entries win over the options
        self.rec.send_property(self.property_name, rr.AnyValues(drop_untyped_nones=True, **properties))

    def _property_strings(self) -> dict[str, str]:
        return {key: str(value) for key, value in self.properties.items()}

    def base(self) -> str:
        return f"{self.prefix}/ep{self.episode:03d}"

    def start(self, seed: Any = None) -> None:
        """A new episode: the previous one sent, the reset state's frame logged."""
        self.flush()
        self.episode += 1
        if seed is not None:
            self.properties[f"ep{self.episode:03d}_seed"] = seed

    def append(self, info: dict[str, Any], reward: float) -> None:
        model = self.core.model
        buffer = self._buffer
        if not buffer:  # first step of a recorded episode
            buffer["time_s"] = []
            buffer.update({f"{view}/{series}": [] for view, items in VIEWS.items() for series, _, _ in items})
            buffer.update({f"modes/eta_{label}": [] for label in model.modes.labels})
        buffer["time_s"].append(float(info["time_s"]))
        values = {**info, "reward": reward}
        for view, items in VIEWS.items():
            for series, key, factor in items:
                buffer[f"{view}/{series}"].append(float(values[key]) * factor)
        etas = self.core.x[self.row, model.modal_slice][1::2].tolist()
        for label, eta in zip(model.modes.labels, etas, strict=True):
            buffer[f"modes/eta_{label}"].append(eta)

    def end(self, info: dict[str, Any], terminated: bool) -> None:
        """The episode's end: an event at its instant (a text log entry on the time line) and,
        as recording properties, how and when it ended."""
        outcome = str(info.get("termination") or "diverged") if terminated else "completed"
        time_s = float(info["time_s"])
        self.rec.set_time("time", duration=time_s)
        level = rr.TextLogLevel.ERROR if terminated else rr.TextLogLevel.INFO
        self.rec.log(f"{self.base()}/events", rr.TextLog(f"{self.label}: {outcome} at t = {time_s:.2f} s", level=level))
        self.properties[f"ep{self.episode:03d}_termination"] = outcome
        self.properties[f"ep{self.episode:03d}_end_time_s"] = round(time_s, 6)
        self.rec.send_property(self.property_name, rr.AnyValues(drop_untyped_nones=True, **self._property_strings()))

    def flush(self) -> None:
        """Send the buffered episode's series as columns (one call per signal), each named and coloured."""
        if not self._buffer:
            return
        times = rr.TimeColumn("time", duration=np.array(self._buffer.pop("time_s")))
        base = self.base()
        positions: dict[str, int] = {}
        for key, values in self._buffer.items():
            view, series = key.split("/")
            position = positions.setdefault(view, 0)
            positions[view] += 1
            color = self.color if position == 0 else SERIES_STYLE[position % len(SERIES_STYLE)]
            style = rr.SeriesLines(names=[f"{self.label}: {series}"], colors=[color], widths=[2.0 if position == 0 else 1.5])
            self.rec.log(f"{base}/signals/{key}", style, static=True)
            self.rec.send_columns(f"{base}/signals/{key}", indexes=[times], columns=rr.Scalars.columns(scalars=values))
        self._buffer = {}

    def frame(self, time_s: float) -> None:
        core = self.core
        pose = core.pose(self.row)  # the same pose the rgb frames draw
        x = pose.x_m
        factor = core.config.render_exaggeration
        bent = factor * pose.deflection_m
        theta = pose.theta_rad
        rotation = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])

        def world(xs: np.ndarray, zs: np.ndarray) -> np.ndarray:
            # Image-like 2D view: x to the right, +Z (down) downwards, nose-up theta turns the nose up.
            return np.stack([xs, zs], axis=1) @ rotation.T

        self.rec.set_time("time", duration=float(time_s))
        base = f"{self.base()}/vehicle"
        radius = pose.radius_m
        self.rec.log(f"{base}/axis", rr.LineStrips2D([world(x, bent)], labels=[f"elastic axis x{factor:g}"], colors=[self.color]))
        self.rec.log(f"{base}/outline", rr.LineStrips2D([world(x, bent - radius), world(x, bent + radius)]))
        gimbal, turn = pose.x_gimbal_m, pose.thrust_angle_rad
        origin = world(np.array([gimbal]), np.array([float(np.interp(gimbal, x, bent))]))
        vector = np.array([[-4.0 * math.cos(turn), -4.0 * math.sin(turn)]]) @ rotation.T
        self.rec.log(f"{base}/thrust", rr.Arrows2D(origins=origin, vectors=vector, labels=["thrust (reversed)"]))
        x_gyro = pose.x_gyro_m
        if x_gyro is not None:
            gyro = world(np.array([x_gyro]), np.array([float(np.interp(x_gyro, x, bent))]))
            self.rec.log(f"{base}/gyro", rr.Points2D(gyro, radii=0.3, labels=[f"gyro {x_gyro} m"]))


def _open_recording(
    path: str | Path | None, spawn: bool, connect: str | None, recording: Any, application_id: str, layout: rrb.Blueprint
) -> tuple[Any, bool]:
    """The recording to log to, and whether the recorder owns it (and so closes it)."""
    if sum((path is not None, spawn, connect is not None, recording is not None)) != 1:
        raise ValueError("give exactly one of path, spawn=True, connect or recording")
    if recording is not None:
        return recording, False
    rec = rr.RecordingStream(application_id)
    if path is not None:
        rec.save(Path(path), default_blueprint=layout)
    elif connect is not None:
        rec.connect_grpc(connect, default_blueprint=layout)
    else:
        rec.spawn(default_blueprint=layout)
    return rec, True


class RerunRecorder(gym.Wrapper):
    """A wrapper that records every ``record_every``-th episode of a FlexLaunch env.

    path: write an ``.rrd`` file (headless; the default for scripts and tests);
    spawn: open a viewer instead; connect: stream to a running viewer at this gRPC url
    (e.g. ``rerun+http://127.0.0.1:9876/proxy``); recording: share an existing
    ``rr.RecordingStream`` (e.g. several controllers as entity trees of one recording,
    ``prefix`` telling them apart). ``label`` and ``color`` name and colour the series (the
    controller), ``static_prefix`` places the mode shapes (default: ``prefix``), ``properties``
    are added to the recording's (the controller's settings). Episodes that are not recorded
    cost one boolean test per step.
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | Path | None = None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        recording: Any = None,
        prefix: str = "flexlaunch",
        record_every: int = 1,
        frame_every_steps: int = 5,
        application_id: str = "flexlaunch",
        label: str | None = None,
        color: tuple[int, int, int] = PALETTE[0],
        static_prefix: str | None = None,
        properties: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(env)
        if record_every < 1 or frame_every_steps < 1:
            raise ValueError("record_every and frame_every_steps must be positive integers")
        self.prefix = prefix.strip("/")
        self.record_every = record_every
        self.frame_every_steps = frame_every_steps
        self._step = 0
        self.rec, self._owns_recording = _open_recording(path, spawn, connect, recording, application_id, blueprint(self.prefix))
        self.log = EpisodeLog(
            self.rec,
            self.env.unwrapped.core,  # type: ignore[attr-defined]
            0,
            self.prefix,
            label if label is not None else self.prefix,
            color,
            (static_prefix if static_prefix is not None else self.prefix).strip("/"),
            dict(properties or {}),
        )

    @property
    def episode(self) -> int:
        return self.log.episode

    @property
    def recording_this_episode(self) -> bool:
        return self.log.episode >= 0 and self.log.episode % self.record_every == 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.log.start(kwargs.get("seed"))
        self._step = 0
        observation, info = self.env.reset(**kwargs)
        if self.recording_this_episode:
            self.log.frame(0.0)
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        observation, raw_reward, terminated, truncated, info = self.env.step(action)
        reward = float(raw_reward)
        if self.recording_this_episode:
            self._step += 1
            self.log.append(info, reward)
            if self._step % self.frame_every_steps == 0 or terminated or truncated:
                self.log.frame(info["time_s"])
            if terminated or truncated:
                self.log.end(info, terminated)
        return observation, reward, terminated, truncated, info

    def flush(self) -> None:
        self.log.flush()

    def close(self) -> None:
        self.log.flush()
        if self._owns_recording:
            self.rec.flush()
            self.rec.disconnect()  # finalises the .rrd (footer and manifest)
        super().close()


class VectorRerunRecorder(gym.vector.VectorWrapper):
    """Records the chosen sub-envs ``envs`` of a ``FlexLaunchVectorEnv`` (every episode of each,
    autoresets included), each under ``{prefix}/env{row:03d}``; the sinks as ``RerunRecorder``'s.
    The other sub-envs cost nothing."""

    def __init__(
        self,
        env: Any,
        envs: list[int],
        path: str | Path | None = None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        recording: Any = None,
        prefix: str = "flexlaunch",
        frame_every_steps: int = 5,
        application_id: str = "flexlaunch",
        properties: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(env)
        core = env.unwrapped.core
        rows = [int(row) for row in envs]
        if not rows or len(set(rows)) != len(rows) or not all(0 <= row < core.n_envs for row in rows):
            raise ValueError(f"envs must be distinct sub-env indices in [0, {core.n_envs}), got {envs!r}")
        if frame_every_steps < 1:
            raise ValueError("frame_every_steps must be a positive integer")
        self.frame_every_steps = frame_every_steps
        prefix = prefix.strip("/")
        names = [f"{prefix}/env{row:03d}" for row in rows]
        self.rec, self._owns_recording = _open_recording(
            path, spawn, connect, recording, application_id, comparison_blueprint(names)
        )
        self.logs = {
            row: EpisodeLog(
                self.rec, core, row, name, f"env {row}", PALETTE[index % len(PALETTE)], prefix, {**(properties or {}), "env": row}
            )
            for index, (row, name) in enumerate(zip(rows, names, strict=True))
        }
        self._steps = dict.fromkeys(rows, 0)
        self._ended = dict.fromkeys(rows, False)

    def reset(self, *, seed: Any = None, options: Any = None) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        for row, log in self.logs.items():
            if isinstance(seed, numbers.Integral):
                row_seed: Any = int(seed) + row  # as the vector env seeds its sub-envs
            else:
                row_seed = seed[row] if isinstance(seed, list | tuple | np.ndarray) else None
            log.start(row_seed)
            log.frame(0.0)
            self._steps[row], self._ended[row] = 0, False
        return observation, info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        observation, rewards, terminated, truncated, info = self.env.step(actions)
        for row, log in self.logs.items():
            if self._ended[row]:  # this step autoreset the env: a new episode from its first state
                log.start()
                log.frame(0.0)
                self._steps[row], self._ended[row] = 0, False
                continue
            row_info = {key: value[row] for key, value in info.items() if not key.startswith("_")}
            self._steps[row] += 1
            log.append(row_info, float(rewards[row]))
            ended = bool(terminated[row] or truncated[row])
            if self._steps[row] % self.frame_every_steps == 0 or ended:
                log.frame(row_info["time_s"])
            if ended:
                log.end(row_info, bool(terminated[row]))
                self._ended[row] = True
        return observation, rewards, terminated, truncated, info

    def close(self, **kwargs: Any) -> None:
        for log in self.logs.values():
            log.flush()
        if self._owns_recording:
            self.rec.flush()
            self.rec.disconnect()
        super().close(**kwargs)
