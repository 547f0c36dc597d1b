"""The LQG baseline (baselines/lqg.py): its linear analysis is the controller that flies, its
loop is stable where the benchmark says so, its limits hold, and it flies what PD cannot."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.lqg import LQGController, broken_loop, closed_loop_spectral_radius, input_margins
from baselines.pd import PDController
from flexlaunch_env.env import FlexLaunchVectorEnv, bind_controller
from flexlaunch_env.model.layout import SensedObservation
from flexlaunch_env.sim.scenarios import matrix_cases

COMBINATIONS = {name: options for name, options in matrix_cases().items() if options["turbulence"] == "none"}


def _bound(**options):
    env = FlexLaunchVectorEnv(num_envs=1, **options)
    return bind_controller(LQGController(), env), env.core


def test_the_linear_analysis_is_the_controller_that_flies():
    """``predict`` against the exact discrete plant (below every limit, theta_cmd = 0) steps the
    loop state (plant, predicted estimate, integral, previous command) exactly as the closed-loop
    matrix of ``broken_loop`` says: the margins and the stability verdicts describe this controller."""
    controller, core = _bound(preset="fig15_calm")
    gains = controller.gains
    phi, gamma, C = core.simulator.phi, core.simulator.gamma[:, 0], core.model.C
    A, b, command = broken_loop(gains, phi, gamma, C)
    closed = A + np.outer(b, command)
    plant = np.random.default_rng(0).normal(scale=1e-5, size=phi.shape[0])
    memory = np.zeros((1, phi.shape[0] + 3))
    for _ in range(50):
        loop_state = np.concatenate([plant, memory[0, :-1]])
        measured = C @ plant
        observation = np.zeros((1, len(SensedObservation)))
        observation[0, SensedObservation.THETA_ERROR_RAD] = -measured[0]
        observation[0, SensedObservation.Q_MEAS_RAD_S] = measured[1]
        action, memory = controller.predict(observation, memory)
        plant = phi @ plant + gamma * float(action[0, 0]) * gains.max_deflection_rad
        np.testing.assert_allclose(np.concatenate([plant, memory[0, :-1]]), closed @ loop_state, rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("name", sorted(COMBINATIONS))
def test_the_linear_loop_is_stable_on_the_nominal_and_dispersed_models(name):
    """Every vehicle/sensor combination: stable on the nominal model, and on at least 15 of the
    16 models of the default dispersion pool (measured: 16/16 everywhere but spring-mass
    sloshing with gyros, 15/16; the design was tuned on another pool, dispersion_seed 777)."""
    controller, core = _bound(**COMBINATIONS[name])
    gains = controller.gains
    assert closed_loop_spectral_radius(gains, core.simulator.phi, core.simulator.gamma[:, 0], core.model.C) < 1.0
    pool = FlexLaunchVectorEnv(num_envs=1, dispersion=1.0, **COMBINATIONS[name]).core
    stable = [closed_loop_spectral_radius(gains, m.simulator.phi, m.simulator.gamma[:, 0], m.model.C) < 1.0 for m in pool.members]
    assert sum(stable) >= 15


def test_disk_margins_are_inside_the_classical_ones():
    """The symmetric disk margin is a guaranteed simultaneous gain and phase variation, so its
    gain and phase parts never exceed the classical (one at a time) margins."""
    controller, core = _bound(preset="fig13_calm")
    margins = input_margins(controller.gains, core.simulator.phi, core.simulator.gamma[:, 0], core.model.C)
    assert 0.0 < margins.disk_margin < 2.0
    assert margins.disk_gain_margin_db <= margins.gain_margin_db + 1e-6
    assert margins.disk_gain_margin_db <= -margins.gain_reduction_margin_db + 1e-6
    assert margins.disk_phase_margin_deg <= margins.phase_margin_deg + 1e-6


def test_the_command_stays_inside_the_limits_and_the_integral_waits():
    """Pitch measured 20 deg below a zero command: the command moves by at most the rate limit per
    period and stops at the deflection limit; the integral does not grow while the command is
    limited (anti-windup)."""
    controller, _ = _bound()
    gains = controller.gains
    observation = np.zeros((3, len(SensedObservation)))
    observation[:, SensedObservation.THETA_ERROR_RAD] = np.radians(20.0)  # theta_meas = -20 deg
    state, previous = None, np.zeros(3)
    n = gains.phi.shape[0]
    for _ in range(60):
        action, state = controller.predict(observation, state)
        sent = action[:, 0].astype(float) * gains.max_deflection_rad
        assert np.all(np.abs(sent - previous) <= gains.max_step_rad * (1 + 1e-6))
        assert np.all(np.abs(action) <= 1.0)
        previous = sent
    assert np.allclose(np.abs(action), 1.0)
    assert np.all(state[:, n] == 0.0)  # limited from the first step on: nothing integrated


def test_an_unbound_controller_raises():
    with pytest.raises(ValueError, match="not bound to an env"):
        LQGController().predict(np.zeros(4))


def _survivors(controller, episodes: int, seconds: float, **options) -> int:
    env = FlexLaunchVectorEnv(num_envs=episodes, episode_length_s=seconds, **options)
    controller = bind_controller(controller, env)
    observation, _ = env.reset(seed=5)
    state, start = None, np.ones(episodes, dtype=bool)
    alive, survived = np.ones(episodes, dtype=bool), np.ones(episodes, dtype=bool)
    for _ in range(env.config.max_steps):
        action, state = controller.predict(observation, state, start)
        start[:] = False
        observation, _, terminated, truncated, _ = env.step(action)
        survived &= ~(terminated & alive)
        alive &= ~(terminated | truncated)
    return int(survived.sum())


def test_lqg_holds_what_pd_loses():
    """Gyros with the paper's sloshing on dispersed models, 40 s: the PD diverges in every
    episode, the LQG holds all; and a 5 deg step at a 30 deg/s rate limit (the reference
    governor keeps the unstable airframe inside the actuator's authority)."""
    options = {"preset": "fig15_paper_sloshing", "dispersion": 1.0}
    assert _survivors(LQGController(), 6, 40.0, **options) == 6
    assert _survivors(PDController(), 6, 40.0, **options) == 0
    assert _survivors(LQGController(), 6, 40.0, preset="fig15", pitch_command_deg=5.0, max_rate_deg_s=30.0) == 6


def test_the_lqg_takes_its_limits_rate_and_sensors_from_the_env():
    """Fair information: the deflection limit, the control period and the gyro station of the
    env it flies reach the LQG's gains (a design for 100 Hz at 6 deg would fly 50 Hz wrongly)."""
    controller, core = _bound(preset="fig13_calm", max_deflection_deg=3.0, control_rate_hz=50.0, x_gyro_m=15.0)
    gains = controller.gains
    assert gains.dt_s == pytest.approx(0.02) and gains.max_deflection_rad == pytest.approx(np.radians(3.0))
    np.testing.assert_array_equal(gains.output, core.model.C)
    default, _ = _bound(preset="fig13_calm")
    assert not np.allclose(default.gains.output, gains.output)


def test_the_view_command_offers_every_benchmark_controller():
    from baselines.runner import CONTROLLER_KEYS
    from flexlaunch_env.tools.cli import _parser

    view = _parser()._subparsers._group_actions[0].choices["view"]
    choices = next(action.choices for action in view._actions if action.dest == "controllers")
    assert tuple(choices) == CONTROLLER_KEYS
