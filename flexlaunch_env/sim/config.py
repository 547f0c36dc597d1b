"""The env's options in three parts: the plant, the task, and how the batch runs (no gymnasium).

As dm_control separates a Physics from the Task that reads it, an ``EnvConfig`` is a
``PlantConfig`` (the vehicle and its model, actuator, sensors, turbulence, dispersion, control
rate), a ``TaskConfig`` (command, episode length, reward, episode end, observation), and the
backend and rendering settings. Users pass the options flat (``gym.make("FlexLaunch-v2",
sensor="ideal", episode_length_s=60)``); ``make_config`` sorts each into its part and every
part validates its own. Each option has exactly one default, here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexlaunch_env.model.statespace import ModelConfig
from flexlaunch_env.sim.scenarios import presets
from flexlaunch_env.sim.threads import AUTO, check_threads
from flexlaunch_env.sim.turbulence import sigma_w_for

SENSORS = ("ideal", "gyro")
OBSERVATIONS = ("sensed", "full")
COMMAND_KINDS = ("step", "random_step", "schedule")
BACKENDS = ("compiled", "numpy")
DEFAULT_DISPERSION_POOL = 16
MAX_DIVERGENCE_DEG = 90.0
MAX_DISPERSION = 1.5  # scale of plant.DISPERSION_RANGES at which every draw still builds a model


@dataclass(frozen=True)
class RewardWeights:
    """r = exp(-c) with the dimensionless cost

        c = w_track (e / e_ref)^2 + w_effort a^2 + w_rate (a - a_prev)^2
            + w_load (f / f_ref)^2 + w_actuator (M_e / M_ref)^2

    e: pitch error theta_cmd - theta (rad), e_ref = 1 deg; a: normalised swivel command;
    f: structural load fraction |M| / M_yield, f_ref = 0.1; M_e = I_e eps_ddot, the
    actuation moment of Fig. 11, M_ref = 10 kN m. The load weight is small on purpose: holding
    a pitch command at max q needs angle of attack, whose static aerodynamic bending moment
    (f ~ 0.05 for 2 deg) no controller can avoid; a large weight teaches the agent to refuse
    the command (seen in training: it held 1 deg of a 2 deg step). The reward lies in (0, 1] per step, so
    flying on always beats ending the episode (a negative per-step cost would teach an agent
    to diverge on purpose); on termination ``termination_penalty`` is subtracted once.

    Every field but ``termination_penalty`` is a cost weight or reference: ``cost_weights``
    passes them, in declaration order, to ``task.step_cost``, which unpacks them in that order;
    the compiled step reads them as one packed block (``packing.COST_WEIGHTS``). A new cost
    term is a field here and a term in ``task.step_cost``.
    """

    tracking: float = 1.0
    effort: float = 0.01
    rate: float = 0.1
    load: float = 0.1
    actuator: float = 4.0
    error_reference_rad: float = math.radians(1.0)
    load_fraction_reference: float = 0.1
    actuator_moment_reference_n_m: float = 1.0e4
    termination_penalty: float = 100.0

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(f"reward.{item.name} must be a finite non-negative number, got {value!r}")
        for name in ("error_reference_rad", "load_fraction_reference", "actuator_moment_reference_n_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"reward.{name} must be positive, got {getattr(self, name)!r}")

    @classmethod
    def cost_fields(cls) -> tuple[str, ...]:
        """The names of ``cost_weights``, in ``task.step_cost``'s order."""
        return tuple(item.name for item in dataclasses.fields(cls) if item.name != "termination_penalty")

    @property
    def cost_weights(self) -> tuple[float, ...]:
        """The weights and references of ``task.step_cost``, in its order."""
        return tuple(float(getattr(self, name)) for name in self.cost_fields())


@dataclass(frozen=True)
class PlantConfig:
    """The vehicle and how it is modelled, actuated, sensed, disturbed and sampled."""

    n_bending_modes: int = 4
    sloshing: str = "mechanical"
    convention: str = "physical"
    structural_damping_ratio: float | None = None
    vehicle_file: str | None = None
    sensor: str = "gyro"
    x_gyro_m: float | None = None  # None: the vehicle file's sensors.gyro_x_m
    sensor_angle_noise_rad: float = 0.0  # standard deviation of the pitch angle's noise
    sensor_rate_noise_rad_s: float = 0.0  # of the pitch rate's (drawn apart from the angle's)
    sensor_angle_bias_rad: float = 0.0
    sensor_rate_bias_rad_s: float = 0.0
    max_deflection_deg: float | None = None  # None: the vehicle file's engine limits
    max_rate_deg_s: float | None = None
    turbulence: str | float = "moderate"
    control_rate_hz: float = 100.0
    substeps: int = 10
    dispersion: float = 0.0
    dispersion_pool: int = DEFAULT_DISPERSION_POOL
    dispersion_seed: int = 0
    # The pool's dispersed members one per seed (each its own draw), in place of dispersion_pool
    # and dispersion_seed: a Monte Carlo flight's model, rebuilt from its seed alone.
    dispersion_seeds: tuple[int, ...] | None = None
    # None: each reset draws the env's member; an int: every env flies that member of the pool
    # (0 is the nominal); one int per env: env j flies member j's entry. The draw is made either
    # way, so an env's random stream does not depend on this option.
    dispersion_member: int | tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        _check_choice("sensor", self.sensor, SENSORS)
        self._check_dispersion_pool()
        _require_positive("control_rate_hz", self.control_rate_hz)
        _require_count("substeps", self.substeps)
        _require_count("dispersion_pool", self.dispersion_pool)
        if isinstance(self.dispersion_seed, bool) or not isinstance(self.dispersion_seed, int):
            raise ValueError(f"dispersion_seed must be an integer, got {self.dispersion_seed!r}")
        for name in ("sensor_angle_noise_rad", "sensor_rate_noise_rad_s", "dispersion"):
            _require_non_negative(name, getattr(self, name))
        if self.dispersion > MAX_DISPERSION:
            raise ValueError(
                f"dispersion = {self.dispersion:g} must lie in [0, {MAX_DISPERSION:g}]: beyond it some draws give a centre"
                " of pressure no aerodynamic fit reaches (every corner of the ranges at the maximum builds; a test holds it)"
            )
        for name in ("sensor_angle_bias_rad", "sensor_rate_bias_rad_s"):
            _require_finite(name, getattr(self, name))
        if self.x_gyro_m is not None:
            _require_finite("x_gyro_m", self.x_gyro_m)
        for name in ("max_deflection_deg", "max_rate_deg_s"):
            if getattr(self, name) is not None:
                _require_positive(name, getattr(self, name))
        self.model_config(gyro_x_m=0.0)  # validates n_bending_modes, sloshing, damping and the convention
        sigma_w_for(self.turbulence)

    def _check_dispersion_pool(self) -> None:
        for name in ("dispersion_seeds", "dispersion_member"):
            value = getattr(self, name)
            if isinstance(value, list | np.ndarray):  # frozen and hashable: kept as a tuple
                object.__setattr__(self, name, tuple(int(v) if isinstance(v, np.integer) else v for v in value))
        if self.dispersion_seeds is not None:
            seeds = self.dispersion_seeds
            if not isinstance(seeds, tuple) or not seeds or not all(_is_int(seed) and seed >= 0 for seed in seeds):
                raise ValueError(f"dispersion_seeds must be a non-empty list of non-negative integers, got {seeds!r}")
            if self.dispersion_pool != DEFAULT_DISPERSION_POOL or self.dispersion_seed != 0:
                raise ValueError(
                    "dispersion_seeds gives the pool (the nominal and one member per seed): leave dispersion_pool"
                    f" and dispersion_seed unset, got dispersion_pool = {self.dispersion_pool}, dispersion_seed ="
                    f" {self.dispersion_seed}"
                )
            if self.dispersion <= 0.0:
                raise ValueError(
                    f"dispersion_seeds draws dispersed members: dispersion must be positive, got {self.dispersion!r}"
                )
        member = self.dispersion_member
        if member is None:
            return
        entries = member if isinstance(member, tuple) else (member,)
        if not entries or not all(_is_int(entry) and 0 <= entry < self.pool_size for entry in entries):
            raise ValueError(
                f"dispersion_member must be None, a member index or one index per env, each in [0, {self.pool_size})"
                f" (the pool has {self.pool_size} member(s)), got {member!r}"
            )

    @property
    def pool_size(self) -> int:
        """Members of the dispersion pool (``plant.build_members``): the nominal, then the draws."""
        if self.dispersion == 0.0:
            return 1
        return 1 + len(self.dispersion_seeds) if self.dispersion_seeds is not None else self.dispersion_pool

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def sensor_noisy(self) -> bool:
        """Whether a step draws sensor noise (two normals, angle then rate)."""
        return self.sensor_angle_noise_rad > 0.0 or self.sensor_rate_noise_rad_s > 0.0

    def model_config(self, gyro_x_m: float) -> ModelConfig:
        """The plant's ModelConfig; ``gyro_x_m`` is the vehicle file's gyro station, used
        unless the ``x_gyro_m`` option overrides it (``vehicle.Vehicle.gyro_x_m``)."""
        station = gyro_x_m if self.x_gyro_m is None else self.x_gyro_m
        return ModelConfig(
            n_bending_modes=self.n_bending_modes,
            sloshing=self.sloshing,
            servo=True,
            structural_damping_ratio=self.structural_damping_ratio,
            x_gyro_m=station if self.sensor == "gyro" else None,
            convention=self.convention,
        )


@dataclass(frozen=True)
class TaskConfig:
    """What the controller is asked to do, how it is scored, what it sees and when it ends."""

    pitch_command_deg: float = 2.0
    command: str = "step"
    command_schedule: tuple[tuple[float, float], ...] = ()
    random_step_max_deg: float = 4.0  # the env's own; the train split sets 6 (scenarios.TRAINING_DISTRIBUTION)
    random_onset_max_s: float = 2.0
    # 0: one random step per episode; > 0: a staircase, a new level (task.next_random_level) from the first
    # control step after each level has been held this long, so a level lasts this plus one control step
    random_step_every_s: float = 0.0
    episode_length_s: float = 10.0
    divergence_deg: float = 30.0
    observation: str = "sensed"
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self) -> None:
        _check_choice("observation", self.observation, OBSERVATIONS)
        _check_choice("command", self.command, COMMAND_KINDS)
        for name in ("episode_length_s", "divergence_deg", "random_step_max_deg"):
            _require_positive(name, getattr(self, name))
        _require_non_negative("random_onset_max_s", self.random_onset_max_s)
        _require_non_negative("random_step_every_s", self.random_step_every_s)
        if self.random_step_every_s > 0 and self.command != "random_step":
            raise ValueError(
                f"random_step_every_s = {self.random_step_every_s:g} s is read only with command = 'random_step',"
                f" not {self.command!r}"
            )
        _require_finite("pitch_command_deg", self.pitch_command_deg)
        if not isinstance(self.reward, RewardWeights):
            raise ValueError(f"reward must be a RewardWeights, got {type(self.reward).__name__}")
        for pair in self.command_schedule:
            if len(pair) != 2 or not all(isinstance(v, int | float) and math.isfinite(v) for v in pair):
                raise ValueError(f"command_schedule entries must be finite (t_s, theta_deg) pairs, got {pair!r}")
        if self.command == "schedule" and not self.command_schedule:
            raise ValueError("command = 'schedule' needs command_schedule = ((t_s, theta_deg), ...)")
        if self.command != "schedule" and self.command_schedule:
            raise ValueError(f"command_schedule is read only with command = 'schedule', not {self.command!r}")
        if self.divergence_deg > MAX_DIVERGENCE_DEG:
            raise ValueError(
                f"divergence_deg = {self.divergence_deg:g} must lie in (0, {MAX_DIVERGENCE_DEG:g}] deg (the observation"
                " space holds pitch errors up to 180 deg; the model is linearised about level flight)"
            )
        limit = self.divergence_deg  # a command at or beyond it ends every episode at once (divergence)
        commands = {
            "pitch_command_deg": [self.pitch_command_deg] if self.command == "step" else [],
            "random_step_max_deg": [self.random_step_max_deg] if self.command == "random_step" else [],
            "command_schedule": [pair[1] for pair in self.command_schedule],
        }
        for name, values in commands.items():
            for value in values:
                if abs(value) >= limit:
                    raise ValueError(
                        f"{name} = {value:g} deg lies at or beyond divergence_deg = {limit:g} deg, where every episode"
                        f" ends at once: keep commands in (-{limit:g}, {limit:g}) deg"
                    )
        times = [pair[0] for pair in self.command_schedule]
        if times != sorted(times):
            raise ValueError(f"command_schedule times must increase, got {times}")

    @property
    def failure_step_cost(self) -> float:
        """The per-step cost c at the divergence bound (pitch error = divergence_deg): what the
        benchmark's score counts for each step after a failure, and the cap of a flying step's cost."""
        return self.reward.tracking * (math.radians(self.divergence_deg) / self.reward.error_reference_rad) ** 2


@dataclass(frozen=True)
class EnvConfig:
    """Options of ``FlexLaunch-v2`` (see the env docstring for each): the plant, the task, and
    the backend and rendering settings."""

    plant: PlantConfig = field(default_factory=PlantConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    backend: str = "compiled"
    render_exaggeration: float = 100.0
    threads: int | str = AUTO  # threads of the compiled step of a large batch: "auto" (timed, threads.py) or a count

    def __post_init__(self) -> None:
        _check_choice("backend", self.backend, BACKENDS)
        check_threads(self.threads)
        _require_positive("render_exaggeration", self.render_exaggeration)
        if self.max_steps < 1:
            raise ValueError(
                f"episode_length_s = {self.task.episode_length_s} is shorter than one control step ({self.plant.dt_s} s)"
            )
        every_s = self.task.random_step_every_s
        if 0 < every_s < self.plant.dt_s:
            raise ValueError(
                f"random_step_every_s = {every_s:g} s must be 0 (one step) or at least one control step ({self.plant.dt_s:g} s)"
            )

    @property
    def max_steps(self) -> int:
        return round(self.task.episode_length_s * self.plant.control_rate_hz)

    def options(self) -> dict[str, Any]:
        """The flat options that make this config (``make_config(**config.options())`` equals it)."""
        return {
            **{item.name: getattr(self.plant, item.name) for item in dataclasses.fields(PlantConfig)},
            **{item.name: getattr(self.task, item.name) for item in dataclasses.fields(TaskConfig)},
            "backend": self.backend,
            "render_exaggeration": self.render_exaggeration,
            "threads": self.threads,
        }


PLANT_OPTIONS = tuple(item.name for item in dataclasses.fields(PlantConfig))
TASK_OPTIONS = tuple(item.name for item in dataclasses.fields(TaskConfig))
RUN_OPTIONS = ("backend", "render_exaggeration", "threads")
OPTIONS = (*PLANT_OPTIONS, *TASK_OPTIONS, *RUN_OPTIONS)


_SPLIT = "(FlexLaunch-v2: one value no longer feeds both channels)"
RETIRED_OPTIONS = {  # name -> what replaced it, and since when
    "sensor_noise_rad": f"sensor_angle_noise_rad and sensor_rate_noise_rad_s {_SPLIT}",
    "sensor_bias_rad": f"sensor_angle_bias_rad and sensor_rate_bias_rad_s {_SPLIT}",
}


def make_config(preset: str | None = None, **options: Any) -> EnvConfig:
    """EnvConfig from an optional preset (``scenarios.presets``) plus flat options, each sorted
    into its part; unknown option names raise."""
    for name in sorted(set(options) & set(RETIRED_OPTIONS)):
        raise ValueError(f"option {name!r} is retired; use {RETIRED_OPTIONS[name]}")
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown}; known options: {sorted(OPTIONS)}")
    values: dict[str, Any] = {}
    if preset is not None:
        preset_options = presets()  # read at each call: scenarios registered later count
        if preset not in preset_options:
            raise ValueError(f"preset = {preset!r}; choose one of {sorted(preset_options)}")
        values.update(preset_options[preset])
    values.update(options)
    return EnvConfig(
        plant=PlantConfig(**{name: values[name] for name in PLANT_OPTIONS if name in values}),
        task=TaskConfig(**{name: values[name] for name in TASK_OPTIONS if name in values}),
        **{name: values[name] for name in RUN_OPTIONS if name in values},
    )


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} = {value!r}; choose one of {choices}")


def _require_finite(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _require_positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")


def _require_non_negative(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a non-negative number, got {value!r}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _require_count(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


__all__ = ["EnvConfig", "PlantConfig", "RewardWeights", "TaskConfig", "make_config"]
