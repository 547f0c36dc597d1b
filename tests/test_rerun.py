"""rerun recording and the rgb_array rendering."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import flexlaunch_env  # noqa: F401 - registers FlexLaunch-v2
from baselines.pd import PDController

pytest.importorskip("rerun")
from flexlaunch_env.tools.rerun_recorder import RerunRecorder

RERUN = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
ENV = {**os.environ, "RERUN_ANALYTICS_ENABLED": "false"}


def entity_paths(path: Path) -> set[str]:
    printed = subprocess.run([RERUN, "rrd", "print", str(path)], capture_output=True, text=True, env=ENV, check=True)
    return set(re.findall(r" - (/[^ ]+) - data columns", printed.stdout))


def fly(env: gym.Env, seed: int) -> list[np.ndarray]:
    pd = PDController().for_env(env)
    observation, _ = env.reset(seed=seed)
    observations = [observation]
    terminated = truncated = False
    while not (terminated or truncated):
        observation, _, terminated, truncated, _ = env.step(pd.predict(observation)[0])
        observations.append(observation)
    return observations


def test_recorded_episode_verifies_and_holds_the_entities(tmp_path):
    path = tmp_path / "episode.rrd"
    env = RerunRecorder(gym.make("FlexLaunch-v2", episode_length_s=1.0), path=path, prefix="pd")
    fly(env, 0)
    env.close()
    verified = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, env=ENV)
    assert verified.returncode == 0, verified.stderr
    paths = entity_paths(path)
    expected = {
        "/pd/ep000/signals/pitch_deg/theta_deg",
        "/pd/ep000/signals/swivel_rate_deg_s/eps_dot_deg_s",
        "/pd/ep000/signals/modes/eta_bending_1",
        "/pd/ep000/signals/modes/eta_slosh_1",
        "/pd/ep000/signals/actuator_moment_kn_m/engine_moment_kn_m",
        "/pd/ep000/signals/deflection_mm/peak_deflection_mm",
        "/pd/ep000/signals/safety_cost/cost_load",
        "/pd/ep000/signals/reward/reward",
        "/pd/ep000/events",
        "/pd/ep000/vehicle/axis",
        "/pd/ep000/vehicle/thrust",
        "/pd/ep000/vehicle/gyro",
        "/pd/mode_shapes/bending_1",
    }
    assert expected <= paths, sorted(expected - paths)


def test_recording_does_not_change_the_episode_and_skips_episodes(tmp_path):
    plain = fly(gym.make("FlexLaunch-v2", episode_length_s=0.5), 3)
    env = RerunRecorder(gym.make("FlexLaunch-v2", episode_length_s=0.5), path=tmp_path / "r.rrd", record_every=2)
    recorded = fly(env, 3)
    np.testing.assert_array_equal(np.array(plain), np.array(recorded))
    env.reset(seed=4)  # episode 1: not recorded
    env.step(np.zeros(1, dtype=np.float32))
    assert not env.recording_this_episode and env.log._buffer == {}
    env.close()


def test_unrecorded_episodes_do_no_rerun_work(tmp_path, monkeypatch):
    """Recording off (a skipped episode) calls no rerun API at all: only a boolean test per step."""
    env = RerunRecorder(gym.make("FlexLaunch-v2", episode_length_s=0.3), path=tmp_path / "r.rrd", record_every=2)
    fly(env, 0)  # episode 0 is recorded
    env.reset(seed=1)
    env.flush()

    def forbidden(*args, **kwargs):
        raise AssertionError("rerun called while not recording")

    monkeypatch.setattr(env.rec, "log", forbidden)
    monkeypatch.setattr(env.rec, "send_columns", forbidden)
    monkeypatch.setattr(env.rec, "set_time", forbidden)
    for _ in range(30):
        env.step(np.zeros(1, dtype=np.float32))
    monkeypatch.undo()
    env.close()


def test_record_video_writes_an_mp4(tmp_path):
    """Gymnasium's RecordVideo works on render_mode="rgb_array" (needs moviepy, in the viz extra)."""
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("FlexLaunch-v2", render_mode="rgb_array", episode_length_s=0.5),
        str(tmp_path / "videos"),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    fly(env, 0)
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_recorder_rejects_ambiguous_sinks(tmp_path):
    with pytest.raises(ValueError, match="exactly one of path"):
        RerunRecorder(gym.make("FlexLaunch-v2"))


def test_rgb_array_frame_shape_and_it_bends():
    env = gym.make("FlexLaunch-v2", render_mode="rgb_array", turbulence="none")
    env.reset(seed=0)
    rest = env.render()
    assert rest.shape == (240, 640, 3) and rest.dtype == np.uint8
    for _ in range(8):
        env.step(np.array([1.0], dtype=np.float32))
    bent = env.render()
    assert np.count_nonzero(np.any(rest != bent, axis=2)) > 200


def test_view_command_records_two_controllers(tmp_path):
    from flexlaunch_env.tools.cli import main

    path = tmp_path / "view.rrd"
    assert main(["view", "--preset", "fig13_calm", "--controllers", "pd", "filtered_pd", "--out", str(path)]) == 0
    paths = entity_paths(path)
    assert any(p.startswith("/pd_paper_kp_2_8_kd_0_9_s/") for p in paths)
    assert any(p.startswith("/filtered_pd_bending_filter_low_pass/") for p in paths)


def test_a_recording_holds_the_scenario_the_end_and_the_comparison_views(tmp_path):
    """Protects what issue #16 asked of a recording, read back from the file: the scenario
    (options, controller and its gains, seed, how and when each episode ended) as recording
    properties, the end as an event, one set of mode shapes, and the comparison views that
    overlay every controller; series in deg, mm and kN m."""
    from flexlaunch_env.tools.cli import main

    path = tmp_path / "view.rrd"
    assert main(["view", "--preset", "fig13_calm", "--controllers", "pd", "lqg", "--out", str(path), "--seed", "7"]) == 0
    paths = entity_paths(path)
    assert "/mode_shapes/bending_1" in paths and not any(
        p.endswith("/mode_shapes/bending_1") and p != "/mode_shapes/bending_1" for p in paths
    )
    assert "/pd_paper_kp_2_8_kd_0_9_s/ep000/events" in paths
    assert "/lqg_integral_anti_windup/ep000/signals/deflection_mm/peak_deflection_mm" in paths
    printed = subprocess.run(
        [RERUN, "rrd", "print", "-vvv", str(path)], capture_output=True, text=True, env=ENV, check=True
    ).stdout
    properties = [block for block in printed.split("Chunk(") if "/__properties/scenario.pd_paper" in block]
    assert properties, "no scenario property of the PD"
    text = "".join(properties)
    for column in (
        "controller.kp",
        "controller.kd_s",
        "pitch_command_deg",
        "ep000_seed",
        "ep000_termination",
        "ep000_end_time_s",
    ):
        assert column in text, column
    assert "completed" in text and "2.8" in text
    for view in ("pitch deg: every controller", "swivel rate deg s: every controller", "deflection mm: every controller"):
        assert view in printed, view


def test_a_vector_env_records_the_chosen_sub_envs_across_autoresets(tmp_path):
    """Protects VectorRerunRecorder (issue #16): only the chosen sub-envs are recorded, each
    episode of each (the autoreset starts the next), and recording changes no step."""
    from flexlaunch_env.env import FlexLaunchVectorEnv
    from flexlaunch_env.tools.rerun_recorder import VectorRerunRecorder

    path = tmp_path / "vector.rrd"
    plain = FlexLaunchVectorEnv(num_envs=3, episode_length_s=0.2, turbulence="severe")
    env = VectorRerunRecorder(
        FlexLaunchVectorEnv(num_envs=3, episode_length_s=0.2, turbulence="severe"), [0, 2], path, prefix="vec"
    )
    first, _ = plain.reset(seed=5)
    second, _ = env.reset(seed=5)
    for _ in range(45):  # 20-step episodes: two autoresets
        first, *_ = plain.step(np.full(3, 0.2))
        second, *_ = env.step(np.full(3, 0.2))
        np.testing.assert_array_equal(first, second)
    env.close()
    paths = entity_paths(path)
    for row in (0, 2):
        for episode in (0, 1):
            assert f"/vec/env{row:03d}/ep{episode:03d}/signals/pitch_deg/theta_deg" in paths
            assert f"/vec/env{row:03d}/ep{episode:03d}/events" in paths
    assert not any(p.startswith("/vec/env001") for p in paths)
    with pytest.raises(ValueError, match=r"distinct sub-env indices in \[0, 3\)"):
        VectorRerunRecorder(FlexLaunchVectorEnv(num_envs=3), [0, 3], tmp_path / "bad.rrd")


def test_the_benchmark_records_the_chosen_cases_and_episodes_as_it_flew_them(tmp_path, capsys):
    """Protects `flexlaunch benchmark --rerun FILE --rerun-cases ... --rerun-episodes ...`: the
    named cases and episodes, on the benchmark's own seeds and 60 s horizon (the recorded end
    time is the benchmark's), and a bad case name refused before the run."""
    from baselines.runner import record_cases
    from flexlaunch_env.tools.cli import main

    path = tmp_path / "cases.rrd"
    record_cases([PDController()], path, {"test/step +0.5 deg": "test/step +0.5 deg"}, [0, 2])
    paths = entity_paths(path)
    for episode in (0, 2):
        assert f"/test_step_0_5_deg/pd_paper_kp_2_8_kd_0_9_s/episode_{episode}/ep000/events" in paths
    printed = subprocess.run(
        [RERUN, "rrd", "print", "-vvv", str(path)], capture_output=True, text=True, env=ENV, check=True
    ).stdout
    assert "60.0" in "".join(block for block in printed.split("Chunk(") if "/__properties/" in block)  # the 60 s horizon
    assert main(["benchmark", "--quick", "--rerun", str(tmp_path / "x.rrd"), "--rerun-cases", "no such case"]) == 2
    assert "--rerun-cases: unknown case(s) ['no such case']" in capsys.readouterr().err
    assert main(["benchmark", "--quick", "--rerun-episodes", "1"]) == 2


def test_the_frame_keeps_the_thrust_vector_inside_and_has_a_legend():
    """Protects the rgb_array picture (issue #16): the thrust line at full swivel stays inside
    the frame (no orange on its border columns), the legend and caption are drawn (text pixels
    top left and top right), and edges are anti-aliased (intermediate shades, not 1-px lines)."""
    from flexlaunch_env.tools.render import THRUST_ORANGE

    env = gym.make("FlexLaunch-v2", render_mode="rgb_array", turbulence="none")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([1.0], dtype=np.float32))
    frame = env.render()
    orange = np.all(np.abs(frame.astype(int) - np.array(THRUST_ORANGE)) < 30, axis=2)
    assert orange[60:].any() and not orange[:, 0].any() and not orange[:, -1].any()
    assert (frame[:40, :200] < 200).any() and (frame[:20, -250:] < 200).any()  # legend, caption
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50  # blended edge shades
