"""The one scenario registry: presets, the benchmark's splits and the training mixture come from it."""

from __future__ import annotations

import gymnasium as gym
import pytest

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from flexlaunch_env.sim import scenarios
from flexlaunch_env.sim.scenarios import (
    REGISTRY,
    Scenario,
    figure_cases,
    matrix_cases,
    presets,
    register,
    split,
    training_mixture,
)

PRESET_NAMES = [
    "fig8", "fig9", "fig10", "fig11", "fig12", "fig13", "fig14", "fig15", "fig16",
    "fig8_calm", "fig13_calm", "fig15_calm",
    "fig10_paper_sloshing", "fig11_paper_sloshing", "fig12_paper_sloshing", "fig15_paper_sloshing", "fig16_paper_sloshing",
    "fig15_calm_paper_sloshing",
]  # fmt: skip
VEHICLES = ["rigid", "flexible", "flexible+slosh(paper)", "flexible+slosh(spring-mass)"]
# The names docs/benchmark.md reports, in its order.
MATRIX_NAMES = [f"{v}/{s}/{t}" for v in VEHICLES for s in ("ideal", "gyro@21.5m") for t in ("none", "moderate", "severe")]
TEST_NAMES = [
    "fig8", "fig9", "fig10", "fig13", "fig15",
    "step +0.5 deg", "step +1 deg", "step +4 deg", "step +5 deg", "step -2 deg", "step -4 deg",
    "ramp 2 deg/s to 4 deg", "doublet +/-2 deg", "gyro@12m", "gyro@17m", "gyro@25m", "sigma_w 3.5 m/s", "sigma_w 9 m/s",
    "angle bias 0.5 deg", "angle bias -0.5 deg", "rate bias 0.1 deg/s", "rate bias -0.1 deg/s",
    "angle noise 0.1 deg", "rate noise 0.1 deg/s",
    "dispersion, unseen pool", "dispersion x1.5",
    "rate limit 30 deg/s, 4 deg step",
]  # fmt: skip


def test_presets_and_split_names_are_the_documented_ones():
    assert list(presets()) == PRESET_NAMES
    assert list(matrix_cases()) == MATRIX_NAMES
    assert list(split("train")) == [f"train/{name}" for name in MATRIX_NAMES]
    assert list(split("test")) == [f"test/{name}" for name in TEST_NAMES]
    assert list(split("all")) == [*split("train"), *split("test")]
    assert split("train")["train/flexible+slosh(spring-mass)/gyro@21.5m/severe"] == {
        "n_bending_modes": 4,
        "sloshing": "mechanical",
        "sensor": "gyro",
        "turbulence": "severe",
        "command": "random_step",
        "random_step_max_deg": 6.0,
        "dispersion": 1.0,
    }
    with pytest.raises(ValueError, match=r"split = 'validation'; choose one of \('train', 'test', 'all'\)"):
        split("validation")


def test_the_splits_share_no_scenario_and_say_which_test_cases_training_could_draw():
    """No name and no set of options in common; training draws from the train split only. Of
    the test cases, exactly the eleven the docs name lie inside the support of training's draws
    (a step within +/-6 deg on the nominal model, which every training pool holds as member 0);
    every other one differs from all training draws in its command, sensor, turbulence, sensor
    error, model pool or servo."""
    train, test = split("train"), split("test")
    assert not set(train) & set(test)
    train_options = [dict(options) for options in train.values()]
    assert all(options in train_options for options in training_mixture())
    inside = {name for name, options in test.items() if scenarios.inside_training_support(dict(options))}
    assert inside == {
        "test/fig8", "test/fig9", "test/fig10", "test/fig13", "test/fig15",
        "test/step +0.5 deg", "test/step +1 deg", "test/step +4 deg", "test/step +5 deg", "test/step -2 deg",
        "test/step -4 deg",
    }  # fmt: skip
    assert all(options["random_step_max_deg"] == 6.0 for options in train.values())
    assert not scenarios.inside_training_support({**dict(test["test/fig15"]), "x_gyro_m": 12.0})
    assert not scenarios.inside_training_support({**dict(test["test/fig15"]), "pitch_command_deg": 6.5})


def test_every_test_case_builds_and_the_ramp_reaches_its_end():
    """Each test case makes an env; the ramp's staircase rises 0.1 deg every 0.05 s to 4 deg."""
    for options in split("test").values():
        gym.make("FlexLaunch-v2", **options).reset(seed=0)
    ramp = split("test")["test/ramp 2 deg/s to 4 deg"]["command_schedule"]
    assert len(ramp) == 40 and ramp[0] == (0.0, 0.1) and ramp[-1] == (1.95, 4.0)


def test_figure_presets_fly_spring_mass_sloshing_with_paper_twins():
    """Figs. 10-12 and 15-16 fly the spring-mass model (it reproduces Table 4); each has a
    *_paper_sloshing twin that differs only in the sloshing model; *_calm twins have no gusts."""
    known = presets()
    assert known["fig15"] == {"n_bending_modes": 4, "sloshing": "mechanical", "sensor": "gyro", "turbulence": "moderate"}
    for name in ("fig10", "fig11", "fig12", "fig15", "fig16"):
        assert known[name]["sloshing"] == "mechanical"
        assert known[f"{name}_paper_sloshing"] == {**known[name], "sloshing": "paper"}
    for name in ("fig8", "fig13", "fig15"):
        assert known[f"{name}_calm"] == {**known[name], "turbulence": "none"}


def test_figure_cases_and_training_mixture():
    """The responses plot draws the five figure cases of the test split in figure order;
    training draws every train case with random steps and dispersions."""
    assert figure_cases() == {
        "Fig. 8 (rigid, moderate)": "test/fig8",
        "Fig. 9 (flexible, severe)": "test/fig9",
        "Fig. 10 (+ spring-mass sloshing, severe)": "test/fig10",
        "Fig. 13 (gyro 21.5m, moderate)": "test/fig13",
        "Fig. 15 (gyro + spring-mass sloshing, moderate)": "test/fig15",
    }
    assert split("test")["test/fig15"] == presets()["fig15"]
    mixture = training_mixture(0.5, episode_length_s=5.0)
    assert len(mixture) == 24
    assert mixture[0] == {
        "n_bending_modes": 0,
        "sloshing": "none",
        "sensor": "ideal",
        "turbulence": "none",
        "command": "random_step",
        "random_step_max_deg": 6.0,
        "dispersion": 0.5,
        "episode_length_s": 5.0,
    }


def test_a_registered_scenario_reaches_gym_make(request):
    """gym.make(preset=...) reads the registry at each call; the registry itself is read-only."""
    register(Scenario("fig9_gyro_10m", {**presets()["fig9"], "sensor": "gyro", "x_gyro_m": 10.0}, {"preset"}, "Fig. 9"))
    request.addfinalizer(lambda: scenarios._REGISTRY.pop("fig9_gyro_10m"))
    env = gym.make("FlexLaunch-v2", preset="fig9_gyro_10m")
    assert env.unwrapped.control_settings.x_gyro_m == 10.0


def test_registry_rejects_duplicates_bad_sets_and_unknown_sets():
    with pytest.raises(ValueError, match="scenario 'fig8' is registered twice"):
        register(Scenario("fig8", {}, frozenset({"preset"})))
    with pytest.raises(ValueError, match="sets must be a collection of set names, got 'benchmark'"):
        Scenario("x", {}, "benchmark")
    with pytest.raises(ValueError, match=r"no scenario set 'held-out'; sets: \['preset', 'test', 'train'\]"):
        scenarios.scenario_set("held-out")
    with pytest.raises(TypeError):
        REGISTRY["fig8"].options["sloshing"] = "paper"
    with pytest.raises(TypeError):
        REGISTRY["x"] = REGISTRY["fig8"]
