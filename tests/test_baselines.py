"""Controllers: the paper's PD reproduces its rigid step; the filtered PD meets the margin rules."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from baselines.design import DESIGN_CASES, GYRO_X_M, design_models
from baselines.filtered_pd import FilterDesign, FilteredPDController, design_margins, loop_frequency_response
from baselines.pd import PDController
from flexlaunch_env.env import bind_controller


def fly(controller, **options):
    env = gym.make("FlexLaunch-v2", **options)
    controller = bind_controller(controller, env)
    observation, _ = env.reset(seed=0)
    state, start = None, True
    terminated = truncated = False
    history = []
    while not (terminated or truncated):
        action, state = controller.predict(observation, state, np.array([start]))
        start = False
        observation, _, terminated, truncated, info = env.step(action)
        history.append(info["theta_rad"])
    return terminated, np.degrees(np.array(history))


def test_pd_reproduces_rigid_two_degree_step(vehicle):
    """Fig. 8 without turbulence: the rigid vehicle under PD follows the 2 deg step without
    diverging, and its theta(t) is the continuous closed loop's (rigid + servo, Kp 2.8,
    Kd 0.9 s) to within the sampling of the discrete controller. The slow drift pole
    (-0.108 1/s) leaves theta at ~2.17 deg after 10 s, still converging."""
    import scipy.signal

    from flexlaunch_env.model.analysis import closed_loop_matrix
    from flexlaunch_env.model.statespace import ModelConfig, build_linear_model

    terminated, theta_deg = fly(PDController(), preset="fig8_calm")
    assert not terminated
    model = build_linear_model(ModelConfig(n_bending_modes=0), vehicle)
    command_input = model.B[:, :1] * 2.8 * math.radians(2.0)
    time_s = np.arange(1, theta_deg.size + 1) * 0.01
    system = scipy.signal.StateSpace(closed_loop_matrix(model, 2.8, 0.9), command_input, np.eye(6)[1:2], np.zeros((1, 1)))
    _, reference, _ = scipy.signal.lsim(system, np.ones_like(time_s), time_s)
    np.testing.assert_allclose(theta_deg, np.degrees(reference), atol=0.1)
    assert 1.9 < theta_deg[-1] < 2.3 and np.max(theta_deg) < 2.8  # measured peak 2.67 deg


def test_pd_predict_shapes_and_gains():
    pd = PDController().for_env(gym.make("FlexLaunch-v2"))
    single, _ = pd.predict(np.array([0.01, 0.02, 0.0, 0.0], dtype=np.float32))
    assert single.shape == (1,) and single[0] == pytest.approx((2.8 * 0.01 - 0.9 * 0.02) / math.radians(6), rel=1e-6)
    batch, _ = pd.predict(np.zeros((5, 4)))
    assert batch.shape == (5, 1)


def test_filter_has_unit_dc_gain_and_its_section_lands_at_w_n():
    """Prewarped Tustin keeps the bending section's extremum at w_n (a true notch here)."""
    design = FilterDesign(notch_zero_damping=0.02, notch_pole_damping=0.5, lowpass_rad_s=300.0)
    A, B, C, D = design.discrete_filter()
    dc = (C @ np.linalg.solve(np.eye(A.shape[0]) - A, B) + D)[0, 0]
    assert dc == pytest.approx(1.0, rel=1e-9)
    omega = np.linspace(30.0, 50.0, 2001)
    gain = [abs((C @ np.linalg.solve(np.exp(1j * w * design.dt_s) * np.eye(A.shape[0]) - A, B) + D)[0, 0]) for w in omega]
    assert omega[int(np.argmin(gain))] == pytest.approx(design.notch_rad_s, abs=0.05)


def test_unbound_controllers_refuse_to_guess_the_action_scale():
    """A PD law that never saw its env would have to guess eps_max (6 deg?): it raises instead."""
    for controller in (PDController(), FilteredPDController()):
        with pytest.raises(ValueError, match=r"is not bound to an env: fly controller\.for_env\(env\)"):
            controller.predict(np.zeros(4, dtype=np.float32))


def test_filtered_pd_resets_its_filter_at_episode_start():
    controller = FilteredPDController().for_env(gym.make("FlexLaunch-v2"))
    observation = np.array([[0.03, 0.0, 0.03, 0.0]])
    first, state = controller.predict(observation, None, np.array([True]))
    _, state = controller.predict(observation, state, np.array([False]))
    again, _ = controller.predict(observation, state, np.array([True]))
    np.testing.assert_array_equal(first, again)


MEETS = (("none", None), ("none", GYRO_X_M), ("paper", None))  # the design cases where the rules hold


@pytest.fixture(scope="module")
def margins():
    design = FilterDesign()
    models = design_models()
    filtered = {
        case: design_margins(m, design.kp, design.kd_s, design.discrete_filter(), design.dt_s)
        for case, m in zip(DESIGN_CASES, models, strict=True)
    }
    paper = {case: design_margins(m, 2.8, 0.9, None, design.dt_s) for case, m in zip(DESIGN_CASES, models, strict=True)}
    return filtered, paper


def test_filtered_pd_meets_the_requirements_where_designed(margins):
    """Rigid GM >= 6 dB (both sides), PM >= 30 deg, bending gain- or phase-stabilised, closed loop
    stable: met with no sloshing (both sensors) and the paper's sloshing with ideal sensors. With
    spring-mass sloshing and gyros the loop stays stable, but the slosh modes (7.3, 8.7 rad/s, under
    the specific force) sit at the rigid crossover and take the margins below the rules."""
    filtered, _ = margins
    for case in MEETS:
        result = filtered[case]
        assert result.meets_requirements(), (case, result)
        assert result.rigid_phase_margin_deg >= 30.0 and result.rigid_upper_gain_margin_db >= 6.0
    sloshing_gyro = filtered[("mechanical", GYRO_X_M)]
    assert sloshing_gyro.closed_loop_stable and sloshing_gyro.rigid_phase_margin_deg < 30.0


def test_paper_pd_fails_the_bending_rules_with_gyros(margins):
    """With gyros at 21.5 m the paper's PD leaves bending mode 2 within 6 dB of instability."""
    _, paper = margins
    for case in (("none", GYRO_X_M), ("mechanical", GYRO_X_M)):
        assert paper[case].closed_loop_stable and not paper[case].meets_requirements()
        assert not all(paper[case].bending_ok())


def test_no_pd_design_holds_the_two_hard_cases(margins):
    """Measured: gyros with the paper's sloshing model and ideal sensors with spring-mass sloshing
    are unstable under both PD laws (see the benchmark report)."""
    filtered, paper = margins
    for case in (("paper", GYRO_X_M), ("mechanical", None)):
        assert not filtered[case].closed_loop_stable and not paper[case].closed_loop_stable


def test_sampled_loop_response_matches_direct_evaluation(margins):
    model = design_models()[1]
    omega = np.array([1.0, 5.0, 42.0])
    fast = loop_frequency_response(model, 2.8, 0.9, None, 0.01, omega)
    from flexlaunch_env.sim.simulator import zoh

    phi, gamma = zoh(model.A, model.B[:, :1], 0.01)
    gains = np.array([[2.8, 0.9]]) @ model.C
    direct = [(gains @ np.linalg.solve(np.exp(1j * w * 0.01) * np.eye(phi.shape[0]) - phi, gamma))[0, 0] for w in omega]
    np.testing.assert_allclose(fast, direct, rtol=1e-6)


def physical_command_deg(controller, env, theta_error_rad: float) -> float:
    """The swivel angle (deg) a bound controller settles to for a held sensed pitch error at rest
    (200 control steps: the filtered PD's filter has unit DC gain)."""
    observation = np.array([theta_error_rad, 0.0, theta_error_rad, 0.0], dtype=np.float32)
    bound, state, start = bind_controller(controller, env), None, np.array([True])
    for _ in range(200):
        action, state = bound.predict(observation, state, start)
        start = np.array([False])
    return math.degrees(float(action[0]) * env.unwrapped.control_settings.action_scale_rad)


@pytest.mark.parametrize("controller", [PDController(), FilteredPDController()], ids=["pd", "filtered_pd"])
def test_controllers_take_the_deflection_limit_from_the_env(controller):
    """With a 3 deg limit the PD laws command the same physical swivel angle as with 6 deg until
    they saturate (the loop gain in rad/rad does not depend on the limit), then 3 deg."""
    wide, tight = gym.make("FlexLaunch-v2"), gym.make("FlexLaunch-v2", max_deflection_deg=3.0)
    assert tight.unwrapped.control_settings.action_scale_rad == pytest.approx(math.radians(3.0))
    small = math.radians(0.5)  # Kp 2.8 (filtered: 2.14) x 0.5 deg, under 3 deg
    assert physical_command_deg(controller, tight, small) == pytest.approx(
        physical_command_deg(controller, wide, small), rel=1e-6
    )
    large = math.radians(2.0)  # over 3 deg of command
    assert physical_command_deg(controller, wide, large) > 3.5
    assert physical_command_deg(controller, tight, large) == pytest.approx(3.0, rel=1e-6)


def test_filtered_pd_is_discretised_at_the_envs_control_rate():
    """At 50 Hz the filter is rebuilt for dt = 0.02 s: unit DC gain, its section still at w_n."""
    env = gym.make("FlexLaunch-v2", control_rate_hz=50.0)
    bound = bind_controller(FilteredPDController(), env)
    assert bound.design.dt_s == pytest.approx(0.02)
    A, B, C, D = bound.design.discrete_filter()
    dc = (C @ np.linalg.solve(np.eye(A.shape[0]) - A, B) + D)[0, 0]
    assert dc == pytest.approx(1.0, rel=1e-9)
    reference = FilteredPDController().design.discrete_filter()[0]
    assert A.shape == reference.shape and not np.allclose(A, reference)


def test_benchmark_binds_every_controller_to_its_scenario(tmp_path):
    """run_episodes flies the controller bound to the scenario's env: a vehicle file's gyro
    station, a tighter limit and another control rate reach it. With a 3 deg limit and a
    0.5 deg step the PD's first command is Kp x 0.5 = 1.4 deg (scaled for 6 deg it would be 0.7)."""
    from importlib import resources

    from baselines.benchmark import run_episodes

    text = resources.files("flexlaunch_env.data").joinpath("pacastro_t63.toml").read_text()
    path = tmp_path / "gyro_12m.toml"
    path.write_text(text.replace("gyro_x_m = 21.5", "gyro_x_m = 12.0"))
    seen = []

    actions = []

    class Spy(PDController):
        def for_env(self, env):
            seen.append(env.unwrapped.control_settings)
            return super().for_env(env)

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            action, state = super().predict(observation, state, episode_start, deterministic)
            actions.append(np.array(action))
            return action, state

    scenario = {
        "vehicle_file": str(path),
        "max_deflection_deg": 3.0,
        "control_rate_hz": 50.0,
        "episode_length_s": 0.2,
        "pitch_command_deg": 0.5,
        "turbulence": "none",
    }
    batch = run_episodes(Spy(), scenario, 2, seed=0)
    (settings,) = seen
    assert settings.x_gyro_m == 12.0 and settings.dt_s == pytest.approx(0.02)
    assert settings.action_scale_rad == pytest.approx(math.radians(3.0))
    assert actions[0][0, 0] * 3.0 == pytest.approx(2.8 * 0.5, rel=1e-5)  # the first command, in deg of the 3 deg limit
    assert batch.trace["eps_deg"].shape == (300, 1)  # 60 s at 50 Hz sampled every 10th step; deterministic: one episode
    assert batch.linear == {"nominal": True, "stable_models": 1, "models": 1}
