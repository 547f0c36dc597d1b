"""One registry of scenarios: the paper's figure presets and the benchmark's two splits.

As dm_control's ``suite.SUITE`` collects every task in one place, ``REGISTRY`` holds every
named scenario of this project: a name, the env options that make it (``config.EnvConfig``), the
sets it belongs to and the paper figure it stands for. ``gym.make("FlexLaunch-v2", preset=...)``
takes the ``preset`` set. The benchmark has two splits that share no scenario:
- ``train``: all that training may draw from. The 24 cases of the matrix {rigid, flexible,
  + sloshing (paper's method), + sloshing (spring-mass)} x {ideal sensors, gyros} x {no,
  moderate, severe turbulence}, each with random steps of up to +/-6 deg and a pool of
  dispersed models (``TRAINING_DISTRIBUTION``, ``training_mixture``). Training's periodic
  evaluation (the validation part, on which a policy is chosen) flies these with seeds of its own.
- ``test``: cases training never flies as such: fixed commands for 60 s. Eleven of them lie
  inside the support of training's draws (``inside_training_support``): the paper's 2 deg step
  on its figure cases and steps of +0.5, +1, +4, +5, -2 and -4 deg, all on the nominal model,
  which is member 0 of every training pool and drawn on 1 reset in 16. The others lie outside
  it: a ramp and a doublet, gyros at 12, 17 and 25 m, sigma_w 3.5 and 9 m/s, sensor bias and
  noise, a pool of other draws and one 1.5x wider (each still with the nominal model as member
  0), and a slower servo that reaches its rate limit.
No gymnasium here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from flexlaunch_env.model.vehicle import load_vehicle

PRESET, TRAIN, TEST = "preset", "train", "test"
SPLITS = (TRAIN, TEST)


@dataclass(frozen=True)
class Scenario:
    """A named set of env options; ``sets`` names the collections it belongs to."""

    name: str
    options: Mapping[str, Any]
    sets: frozenset[str]
    figure: str | None = None  # the paper's figure it reproduces
    title: str = field(default="", compare=False)  # how plots label it

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))
        if isinstance(self.sets, str) or not all(isinstance(name, str) for name in self.sets):
            raise ValueError(f"scenario {self.name!r}: sets must be a collection of set names, got {self.sets!r}")
        object.__setattr__(self, "sets", frozenset(self.sets))


_REGISTRY: dict[str, Scenario] = {}
REGISTRY: Mapping[str, Scenario] = MappingProxyType(_REGISTRY)  # read-only; add with register()


def register(scenario: Scenario) -> Scenario:
    """Add a scenario; its sets (``preset``, ``benchmark``, ...) reach gym.make and the commands."""
    if scenario.name in _REGISTRY:
        raise ValueError(f"scenario {scenario.name!r} is registered twice")
    _REGISTRY[scenario.name] = scenario
    return scenario


def scenario_set(name: str) -> dict[str, dict[str, Any]]:
    """The options of every scenario in set ``name``, in registration order."""
    chosen = {key: dict(scenario.options) for key, scenario in REGISTRY.items() if name in scenario.sets}
    if not chosen:
        known = sorted({tag for scenario in REGISTRY.values() for tag in scenario.sets})
        raise ValueError(f"no scenario set {name!r}; sets: {known}")
    return chosen


# --------------------------------------------------------------------------------------
# The paper's cases (Section VI, Figs. 8-16). The sloshing cases use the spring-mass model,
# which reproduces Table 4 (two slosh modes at 7.3 and 8.7 rad/s, bending modes raised as the
# paper's are); each has a ``*_paper_sloshing`` twin with the paper's own lowered-stiffness
# method, which reproduces only its tuned 7.0 rad/s (``reproduce`` report, Table 4 rows).
# Figs. 10-12 show one simulated case, as do Figs. 13-14 and Figs. 15-16: those presets are
# equal. Any preset takes ``convention="paper"`` for the paper's sign reading.

_FIGURES: dict[str, tuple[str, dict[str, Any]]] = {
    "fig8": ("Fig. 8", {"n_bending_modes": 0, "sloshing": "none", "sensor": "ideal", "turbulence": "moderate"}),
    "fig9": ("Fig. 9", {"n_bending_modes": 4, "sloshing": "none", "sensor": "ideal", "turbulence": "severe"}),
    "fig10": ("Fig. 10", {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "ideal", "turbulence": "severe"}),
    "fig11": ("Fig. 11", {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "ideal", "turbulence": "severe"}),
    "fig12": ("Fig. 12", {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "ideal", "turbulence": "severe"}),
    "fig13": ("Fig. 13", {"n_bending_modes": 4, "sloshing": "none", "sensor": "gyro", "turbulence": "moderate"}),
    "fig14": ("Fig. 14", {"n_bending_modes": 4, "sloshing": "none", "sensor": "gyro", "turbulence": "moderate"}),
    "fig15": ("Fig. 15", {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "gyro", "turbulence": "moderate"}),
    "fig16": ("Fig. 16", {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "gyro", "turbulence": "moderate"}),
}
CALM_TWINS = ("fig8", "fig13", "fig15")  # *_calm: the same case without turbulence


def _register_figure_presets() -> None:
    for name, (figure, options) in _FIGURES.items():
        register(Scenario(name, options, frozenset({PRESET}), figure))
    for name in CALM_TWINS:
        figure, options = _FIGURES[name]
        register(Scenario(f"{name}_calm", {**options, "turbulence": "none"}, frozenset({PRESET}), figure))
    for name, (figure, options) in _FIGURES.items():
        if options["sloshing"] == "mechanical":
            register(Scenario(f"{name}_paper_sloshing", {**options, "sloshing": "paper"}, frozenset({PRESET}), figure))
    figure, options = _FIGURES["fig15"]
    calm_paper = {**options, "turbulence": "none", "sloshing": "paper"}
    register(Scenario("fig15_calm_paper_sloshing", calm_paper, frozenset({PRESET}), figure))


# --------------------------------------------------------------------------------------
# The matrix: {rigid, flexible, + sloshing (paper's method), + sloshing (spring-mass)}
# x {ideal sensors, gyros} x {no, moderate, severe turbulence}. Gyros sit where the vehicle file
# puts them (sensors.gyro_x_m); the label says where. The train split flies it with random steps
# and dispersed models.

GYRO_LABEL = f"gyro@{load_vehicle().gyro_x_m:g}m"
_VEHICLES: dict[str, dict[str, Any]] = {
    "rigid": {"n_bending_modes": 0, "sloshing": "none"},
    "flexible": {"n_bending_modes": 4, "sloshing": "none"},
    "flexible+slosh(paper)": {"n_bending_modes": 4, "sloshing": "paper"},
    "flexible+slosh(spring-mass)": {"n_bending_modes": 4, "sloshing": "mechanical"},
}
_SENSORS: dict[str, dict[str, Any]] = {"ideal": {"sensor": "ideal"}, GYRO_LABEL: {"sensor": "gyro"}}
_TURBULENCE = ("none", "moderate", "severe")
# Random steps of up to +/-6 deg (onsets 0-2 s; the env's own default is 4) on dispersion pool 0.
# 6 deg puts the test split's 4 and 5 deg steps inside the draws, not at their edge: on +/-4 deg,
# PPO failed some +5 deg steps in every seed and some -4 deg ones in two of five. The LQG holds
# fixed +6 deg steps in 66 and -6 deg steps in 58 of 72 episodes over the 24 matrix cases (4
# seeded episodes each, 1 without turbulence; nominal models; its failures all with the paper's
# sloshing), so the wider draws ask nothing a controller here cannot do.
TRAINING_DISTRIBUTION = {"command": "random_step", "random_step_max_deg": 6.0, "dispersion": 1.0}


def matrix_cases() -> dict[str, dict[str, Any]]:
    """The 24 (vehicle, sensor, turbulence) cases, bare (the paper's 2 deg step, nominal model), by name."""
    return {
        f"{vehicle}/{sensor}/{turbulence}": {**vehicle_options, **sensor_options, "turbulence": turbulence}
        for vehicle, vehicle_options in _VEHICLES.items()
        for sensor, sensor_options in _SENSORS.items()
        for turbulence in _TURBULENCE
    }


def _register_train_split() -> None:
    for name, options in matrix_cases().items():
        register(Scenario(f"train/{name}", {**options, **TRAINING_DISTRIBUTION}, frozenset({TRAIN})))


# --------------------------------------------------------------------------------------
# The test split. Unless a case says otherwise: the default vehicle (flexible, spring-mass
# sloshing, gyros at the vehicle file's station), moderate turbulence, the nominal model.

_BASE = {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "gyro", "turbulence": "moderate"}
RAMP_DEG_S, RAMP_TO_DEG, RAMP_STAIR_S = 2.0, 4.0, 0.05  # a ramp as a staircase of 0.1 deg every 0.05 s
_RAMP = tuple(
    (round(k * RAMP_STAIR_S, 6), round((k + 1) * RAMP_DEG_S * RAMP_STAIR_S, 6))
    for k in range(round(RAMP_TO_DEG / (RAMP_DEG_S * RAMP_STAIR_S)))
)
# The paper's figure cases in the test split, each with its plot title.
_TEST_FIGURES = {
    "fig8": ("Fig. 8", "Fig. 8 (rigid, moderate)"),
    "fig9": ("Fig. 9", "Fig. 9 (flexible, severe)"),
    "fig10": ("Fig. 10", "Fig. 10 (+ spring-mass sloshing, severe)"),
    "fig13": ("Fig. 13", f"Fig. 13 ({GYRO_LABEL.replace('@', ' ')}, moderate)"),
    "fig15": ("Fig. 15", "Fig. 15 (gyro + spring-mass sloshing, moderate)"),
}


def _test_cases() -> dict[str, dict[str, Any]]:
    cases: dict[str, dict[str, Any]] = {}
    for amplitude in (0.5, 1.0, 4.0, 5.0, -2.0, -4.0):
        cases[f"step {amplitude:+g} deg"] = {**_BASE, "pitch_command_deg": amplitude}
    cases[f"ramp {RAMP_DEG_S:g} deg/s to {RAMP_TO_DEG:g} deg"] = {**_BASE, "command": "schedule", "command_schedule": _RAMP}
    cases["doublet +/-2 deg"] = {**_BASE, "command": "schedule", "command_schedule": ((0.0, 2.0), (3.0, -2.0), (6.0, 0.0))}
    for station in (12.0, 17.0, 25.0):
        cases[f"gyro@{station:g}m"] = {**_BASE, "x_gyro_m": station}
    for sigma in (3.5, 9.0):
        cases[f"sigma_w {sigma:g} m/s"] = {**_BASE, "turbulence": sigma}
    for sign in (1.0, -1.0):  # a bias of either sign: the designer does not know which (benchmark.BIASED_SENSOR)
        cases[f"angle bias {sign * 0.5:g} deg"] = {**_BASE, "sensor_angle_bias_rad": math.radians(sign * 0.5)}
    for sign in (1.0, -1.0):
        cases[f"rate bias {sign * 0.1:g} deg/s"] = {**_BASE, "sensor_rate_bias_rad_s": math.radians(sign * 0.1)}
    cases["angle noise 0.1 deg"] = {**_BASE, "sensor_angle_noise_rad": math.radians(0.1)}
    cases["rate noise 0.1 deg/s"] = {**_BASE, "sensor_rate_noise_rad_s": math.radians(0.1)}
    cases["dispersion, unseen pool"] = {**_BASE, "dispersion": 1.0, "dispersion_seed": 101}
    cases["dispersion x1.5"] = {**_BASE, "dispersion": 1.5, "dispersion_seed": 202}
    cases["rate limit 30 deg/s, 4 deg step"] = {**_BASE, "max_rate_deg_s": 30.0, "pitch_command_deg": 4.0}
    return cases


def _register_test_split() -> None:
    for preset, (figure, title) in _TEST_FIGURES.items():
        register(Scenario(f"test/{preset}", _FIGURES[preset][1], frozenset({TEST}), figure, title))
    for name, options in _test_cases().items():
        register(Scenario(f"test/{name}", options, frozenset({TEST})))


_register_figure_presets()
_register_train_split()
_register_test_split()


def presets() -> dict[str, dict[str, Any]]:
    """Options of every ``gym.make(..., preset=name)``."""
    return scenario_set(PRESET)


def split(name: str) -> dict[str, dict[str, Any]]:
    """The scenarios of a benchmark split, ``train`` or ``test``, or ``all`` of both."""
    if name == "all":
        return {**scenario_set(TRAIN), **scenario_set(TEST)}
    if name not in SPLITS:
        raise ValueError(f"split = {name!r}; choose one of {(*SPLITS, 'all')}")
    return scenario_set(name)


def inside_training_support(options: dict[str, Any]) -> bool:
    """Whether a case's episodes could be drawn in training: a fixed step within training's
    random steps (``TRAINING_DISTRIBUTION["random_step_max_deg"]``) on the nominal model of a matrix
    case (vehicle, sensor at the file's station, named turbulence level), no sensor error, the
    default servo."""
    from flexlaunch_env.sim.config import TaskConfig  # config reads the registry: imported here

    defaults = TaskConfig()
    step_max_deg = TRAINING_DISTRIBUTION["random_step_max_deg"]
    plant_keys = {"n_bending_modes", "sloshing", "sensor", "turbulence"}
    on_matrix = any({key: options.get(key) for key in plant_keys} == case for case in matrix_cases().values()) and set(
        options
    ) <= plant_keys | {"pitch_command_deg", "command"}
    step = (
        options.get("command", "step") == "step"
        and abs(options.get("pitch_command_deg", defaults.pitch_command_deg)) <= step_max_deg
    )
    return on_matrix and step


def figure_cases() -> dict[str, str]:
    """Plot title -> test-split scenario name, for the cases that stand for a paper figure, in
    figure order."""
    chosen = [scenario for scenario in REGISTRY.values() if TEST in scenario.sets and scenario.figure]
    chosen.sort(key=lambda scenario: int(str(scenario.figure).split()[-1]))
    return {scenario.title: scenario.name for scenario in chosen}


def training_mixture(dispersion: float = 1.0, **extra: Any) -> list[dict[str, Any]]:
    """The train split's cases (random steps, dispersed models; ``dispersion`` scales the pool),
    for one policy that flies all; ``extra`` options apply to every case."""
    return [{**options, "dispersion": dispersion, **extra} for options in scenario_set(TRAIN).values()]
