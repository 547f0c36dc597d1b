"""One registry of scenarios: the paper's figure presets, the benchmark matrix, the training mixture.

As dm_control's ``suite.SUITE`` collects every task in one place, ``REGISTRY`` holds every
named scenario of this project: a name, the env options that make it (``config.EnvConfig``), the
sets it belongs to and the paper figure it stands for. ``gym.make("FlexLaunch-v1", preset=...)``
takes the ``preset`` set, ``flexlaunch benchmark`` the ``benchmark`` set, ``flexlaunch train``
draws its mixture from the ``benchmark`` set (``training_mixture``). No gymnasium here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from flexlaunch_env.model.vehicle import load_vehicle

PRESET, BENCHMARK = "preset", "benchmark"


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
# The benchmark matrix: {rigid, flexible, + sloshing (paper's method), + sloshing (spring-mass)}
# x {ideal sensors, gyros} x {no, moderate, severe turbulence}, the paper's 2 deg step. Gyros sit
# where the vehicle file puts them (sensors.gyro_x_m); the label says where.

GYRO_LABEL = f"gyro@{load_vehicle().gyro_x_m:g}m"
_VEHICLES: dict[str, dict[str, Any]] = {
    "rigid": {"n_bending_modes": 0, "sloshing": "none"},
    "flexible": {"n_bending_modes": 4, "sloshing": "none"},
    "flexible+slosh(paper)": {"n_bending_modes": 4, "sloshing": "paper"},
    "flexible+slosh(spring-mass)": {"n_bending_modes": 4, "sloshing": "mechanical"},
}
_SENSORS: dict[str, dict[str, Any]] = {"ideal": {"sensor": "ideal"}, GYRO_LABEL: {"sensor": "gyro"}}
_TURBULENCE = ("none", "moderate", "severe")
# Benchmark cases that stand for a paper figure (the responses plot draws them).
_BENCHMARK_FIGURES = {
    "rigid/ideal/moderate": ("Fig. 8", "Fig. 8 (rigid, moderate)"),
    "flexible/ideal/severe": ("Fig. 9", "Fig. 9 (flexible, severe)"),
    "flexible+slosh(spring-mass)/ideal/severe": ("Fig. 10", "Fig. 10 (+ spring-mass sloshing, severe)"),
    f"flexible/{GYRO_LABEL}/moderate": ("Fig. 13", f"Fig. 13 ({GYRO_LABEL.replace('@', ' ')}, moderate)"),
    f"flexible+slosh(spring-mass)/{GYRO_LABEL}/moderate": ("Fig. 15", "Fig. 15 (gyro + spring-mass sloshing, moderate)"),
}


def _register_benchmark() -> None:
    for vehicle, vehicle_options in _VEHICLES.items():
        for sensor, sensor_options in _SENSORS.items():
            for turbulence in _TURBULENCE:
                name = f"{vehicle}/{sensor}/{turbulence}"
                figure, title = _BENCHMARK_FIGURES.get(name, (None, ""))
                options = {**vehicle_options, **sensor_options, "turbulence": turbulence}
                register(Scenario(name, options, frozenset({BENCHMARK}), figure, title))


_register_figure_presets()
_register_benchmark()


def presets() -> dict[str, dict[str, Any]]:
    """Options of every ``gym.make(..., preset=name)``."""
    return scenario_set(PRESET)


def benchmark_scenarios() -> dict[str, dict[str, Any]]:
    """Every (vehicle, sensor, turbulence) case with the paper's 2 deg step, by name."""
    return scenario_set(BENCHMARK)


def figure_cases() -> dict[str, str]:
    """Plot title -> benchmark scenario name, for the benchmark cases that stand for a paper figure,
    in figure order."""
    chosen = [scenario for scenario in REGISTRY.values() if BENCHMARK in scenario.sets and scenario.figure]
    chosen.sort(key=lambda scenario: int(str(scenario.figure).split()[-1]))
    return {scenario.title: scenario.name for scenario in chosen}


def training_mixture(dispersion: float = 1.0, **extra: Any) -> list[dict[str, Any]]:
    """The benchmark's cases with random steps and model dispersions, for one policy that flies all."""
    common = {"command": "random_step", "dispersion": dispersion, **extra}
    return [{**options, **common} for options in benchmark_scenarios().values()]
