"""`flexlaunch reproduce` writes the report, the JSON with every documented key, and the figures."""

from __future__ import annotations

import json

import pytest

from flexlaunch_env.tools.cli import main

CONVENTION_KEYS = {
    "pd_flex_zeta_undamped",
    "pd_flex_zeta_damped",
    "rigid_omega_with_1_mode_rad_s",
    "fig13_rate_limit_time_s",
    "fig13_rms_rate_after_3s_deg_s",
}
JSON_KEYS = {
    "mass_kg": float,
    "x_cm_m": float,
    "iyy_kg_m2": float,
    "thrust_n": float,
    "dynamic_pressure_pa": float,
    "bending_rad_s": 4,
    "sloshing_modes_rad_s": 6,
    "mechanical_slosh_rad_s": 2,
    "rigid_eigenvalues": 3,
    "pd_rigid_ideal": {"kp", "kd", "omega_rad_s", "zeta", "drift_eigenvalue"},
    "servo_open_loop": {"omega_rad_s", "zeta"},
    "pd_rigid_servo": {"kp", "kd", "omega_rad_s", "zeta", "engine_omega_rad_s", "engine_zeta", "drift_eigenvalue"},
    "pd_flex_zeta_undamped": 4,
    "pd_flex_zeta_damped": 4,
    "mechanical_sloshing_column_rad_s": 6,
    "sloshing_refit_rad_s": 6,
    "sloshing_refit_rms_residual": float,
    "convention_paper": CONVENTION_KEYS,
    "convention_physical": CONVENTION_KEYS,
    "fig12_max_deflection_mm": {"none", "mechanical", "paper"},
    "backsolve_paper_mass": {"dynamic_pressure_pa", "thrust_n", "rms_residual"},
}
FIGURES = (
    "fig1_mass_stiffness",
    "fig2_mode_shapes",
    "fig4_normal_load",
    "fig5_open_loop_eigenvalues",
    "fig6_bode_rigid",
    "fig7_bode_flexible",
    "root_locus_kp",
    "table4_sloshing_modes",
    "fig13_conventions",
)


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    json_path = out / "numbers.json"
    assert main(["reproduce", "--out", str(out), "--json", str(json_path)]) == 0
    return out, json.loads(json_path.read_text())


def test_json_has_every_documented_key(outputs):
    _, numbers = outputs
    for key, expected in JSON_KEYS.items():
        assert key in numbers, key
        if expected is float:
            assert isinstance(numbers[key], float)
        elif isinstance(expected, int):
            assert len(numbers[key]) == expected, key
        else:
            assert set(numbers[key]) == expected, key
    # Section VI's flexible trends appear only under the paper's sign reading (rigid pole up, limit cycle).
    assert numbers["convention_paper"]["rigid_omega_with_1_mode_rad_s"] > numbers["pd_rigid_servo"]["omega_rad_s"]
    assert numbers["convention_physical"]["rigid_omega_with_1_mode_rad_s"] < numbers["pd_rigid_servo"]["omega_rad_s"]
    assert numbers["convention_paper"]["fig13_rate_limit_time_s"] > 0.3
    assert numbers["convention_physical"]["fig13_rate_limit_time_s"] == 0.0
    # Fig. 12 (about 8 mm): the lowered-stiffness method deflects the vehicle more than twice as much.
    deflection = numbers["fig12_max_deflection_mm"]
    assert 5.0 < deflection["none"] < 12.0 and 5.0 < deflection["mechanical"] < 12.0
    assert deflection["paper"] > 2.0 * deflection["mechanical"]


def test_report_rows_and_figures(outputs):
    out, numbers = outputs
    report = (out / "report.md").read_text()
    # The report's model column is the JSON's number (one computation, two outputs).
    assert f"| rigid eigenvalue of A_RR (1/s) | -2.129 | {numbers['rigid_eigenvalues'][0]:.4g} |" in report
    assert f"| PD 2.8/0.9 with servo: rigid omega (rad/s) | 4.9 | {numbers['pd_rigid_servo']['omega_rad_s']:.4g} |" in report
    assert "Where the model and the paper differ" in report
    assert "| quantity | paper | model | rel. diff | paper convention | note |" in report
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_cli_reports_bad_vehicle_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nname = 'x'\n")
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--vehicle", str(bad)]) == 2
    assert "flexlaunch: error: missing required array of tables [[materials]]" in capsys.readouterr().err


def test_cli_rejects_unknown_option():
    with pytest.raises(SystemExit):
        main(["reproduce", "--frobnicate"])


def test_speed_command_writes_json(tmp_path):
    """`flexlaunch speed` runs end to end (tiny budget) and reports every documented figure."""
    path = tmp_path / "speed.json"
    assert main(["speed", "--steps", "200", "--vector-steps", "5", "--rounds", "3", "--json", str(path)]) == 0
    results = json.loads(path.read_text())
    assert results["rounds"] == 3 and all(len(rates) == 3 for rates in results["rates_per_round"].values())
    for spread in results["ratio_spread_per_round"].values():  # per-round ratios, like machine conditions
        assert 0 < spread["min"] <= spread["median"] <= spread["max"]
    best_pendulum = max(results["rates_per_round"]["pendulum"])  # a case's speed is its best round
    assert results["pendulum_v1_steps_per_s"] == best_pendulum
    assert set(results["vector_steps_per_s"]) == {"1", "64", "1024", "4096"}
    assert results["vector4096_peak_mb"] > 0 and results["ratios"]["single_vs_pendulum"] > 0
    assert results["vector4096_peak_mb"] < 200  # memory is not timing noise: this one is a hard target
    # issue #13: the contended phase, CartPoleVectorEnv, thread settings, the machine's limits
    assert results["contended_rounds"] == 3 and len(results["contended_rates_per_round"]["vector_4096"]) == 3
    assert results["vector4096_contended_steps_per_s"] == max(results["contended_rates_per_round"]["vector_4096"])
    one_thread = results["vector4096_one_thread_steps_per_s"]
    assert results["ratios"]["contended_vs_one_thread_quiet"] == results["vector4096_contended_steps_per_s"] / one_thread
    assert results["cartpole_vector4096_steps_per_s"] > 0 and "vector4096_vs_cartpole_vector4096" in results["ratios"]
    roofline = results["roofline"]
    assert 500 < roofline["flops_per_env_step"] < 5000 and 0 < roofline["fraction_of_matmul"] < 1
    assert 0 < results["machine_two_process_scaling"]["min"] <= results["machine_two_process_scaling"]["max"] < 3
    assert set(results["targets_met"]) == set(results["targets"])


@pytest.mark.timing
def test_single_env_speed_stays_near_pendulum():
    """Regression guard, a ratio in one run (absolute timings are noise here): FlexLaunch-v2
    through gym.make runs at about 1.2x Pendulum-v1 on the 2-core machine; the numpy step ran
    at 0.12x. Below 0.4x the compiled step has fallen out of the path."""
    from flexlaunch_env.tools.speed import single_env_steps_per_s

    pendulum = single_env_steps_per_s("Pendulum-v1", 2000)
    flexlaunch = single_env_steps_per_s("FlexLaunch-v2", 2000)
    assert flexlaunch / pendulum > 0.4


@pytest.mark.parametrize("option", ["--rounds", "--steps", "--vector-steps"])
def test_speed_rejects_non_positive_counts(option):
    """No round, no timing: a zero or negative count is an argument error, not a crash later."""
    with pytest.raises(SystemExit):
        main(["speed", option, "0"])


@pytest.mark.timing
def test_vector_env_speed_stays_far_above_pendulum():
    """Regression guard, ratios within one run (absolute timings are noise here): the 1024-env
    vector env on one thread runs at 55-60x Pendulum-v1 on the 2-core machine (60 quiet, 55
    with the other core spinning), the numpy backend at about 8x. Below 30x (best of 3
    interleaved rounds) the compiled step has fallen out of
    the vector path. Timed on one thread: a busy second core stalls numba's two-thread
    fork-join by 10x and more (issue #13), which says nothing about the compiled path."""
    import gymnasium as gym

    from flexlaunch_env.tools.speed import interleaved_rates, single_env_stepper, vector_env_stepper

    cases = {
        "pendulum": (single_env_stepper(gym.make("Pendulum-v1"), 1000), 1000),
        "vector": (vector_env_stepper(1024, 100, threads=1), 1024 * 100),
    }
    rates = interleaved_rates(cases, 3)
    assert max(rates["vector"]) / max(rates["pendulum"]) > 30.0


def test_the_cli_without_a_command_prints_help_and_has_a_version(capsys):
    assert main([]) == 0
    assert "reproduce" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.startswith("flexlaunch ")
