"""Campaigns on a local Ray of 2 CPUs (baselines/campaign.py): the same flights as the serial
in-process run bit for bit, a worker killed mid-campaign has its task retried with every flight
exactly once, and an unreachable cluster fails before any work."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")  # the [dist] extra; the README's install has it

from baselines.campaign import run_tasks  # noqa: E402
from baselines.montecarlo import Campaign, run_campaign  # noqa: E402

TASK_TITLE = "ray::_in_worker"  # the process title of a Ray worker running a campaign task


@pytest.fixture(scope="module")
def local_ray():
    from baselines.campaign import start_local_ray

    start_local_ray(2)
    yield
    ray.shutdown()


def test_local_ray_workers_run_at_normal_priority(local_ray):
    """Protects campaign speed on a busy machine: Ray renices its workers to 15 by default,
    and a worker then ran a loop 7x slower than the driver while another process was busy."""
    niceness: dict[int, int] = {}
    run_tasks(os.nice, [0, 0], niceness.__setitem__, workers=2)  # os.nice(0) reads a process's niceness
    assert niceness == {0: 0, 1: 0}


def _equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[key], b[key], equal_nan=True) for key in a)


def test_tasks_on_ray_return_what_they_return_in_process(local_ray):
    """Every payload's result reaches on_result once, under its own index (workers import the
    task function by name, so it is a library function here, not one of this test module)."""
    results: dict[int, int] = {}
    run_tasks(abs, [-index for index in range(7)], results.__setitem__, workers=2)
    assert results == {index: index for index in range(7)}


def test_a_campaign_on_ray_equals_the_serial_run(local_ray, tmp_path):
    """Protects 'same seeds, same results': 2 Ray workers and chunks of 4 give the flights of
    one in-process chunk, bit for bit."""
    common = {"samples": 10, "horizon_s": 3.0, "models": 4}
    serial = run_campaign(Campaign("lqg", chunk_flights=10, **common), tmp_path / "serial", workers=1, progress=False)
    on_ray = run_campaign(Campaign("lqg", chunk_flights=4, **common), tmp_path / "ray", workers=2, progress=False)
    assert _equal(serial, on_ray)


def _task_workers() -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                title = (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
            except OSError:
                continue
            if title.startswith(TASK_TITLE):
                found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker process through /proc")
def test_a_killed_worker_has_its_task_retried(local_ray, tmp_path):
    """Protects fault tolerance: SIGKILL one worker while it flies a chunk; Ray re-runs the
    task, and the campaign holds every flight exactly once, equal to the serial run."""
    common = {"samples": 24, "horizon_s": 60.0, "models": 2}  # 8 chunks of 3 flights, about a second each
    serial = run_campaign(Campaign("pd", chunk_flights=24, **common), tmp_path / "serial", workers=1, progress=False)
    outcome: dict[str, object] = {}

    def campaign() -> None:
        try:
            outcome["flights"] = run_campaign(
                Campaign("pd", chunk_flights=3, **common), tmp_path / "ray", workers=2, progress=False
            )
        except BaseException as error:  # reported below
            outcome["error"] = error

    runner = threading.Thread(target=campaign)
    runner.start()
    killed = None
    deadline = time.monotonic() + 120.0
    while killed is None and runner.is_alive() and time.monotonic() < deadline:
        workers = _task_workers()
        if workers:
            time.sleep(0.1)  # inside the task (a chunk takes about a second)
            if workers[0] in _task_workers():  # still running a task: killed mid-task
                os.kill(workers[0], signal.SIGKILL)
                killed = workers[0]
        time.sleep(0.05)
    runner.join(timeout=300.0)
    assert killed is not None, "no worker was seen running a task"
    assert "error" not in outcome, outcome.get("error")
    flights = outcome["flights"]
    assert isinstance(flights, dict)
    assert flights["flight"].tolist() == list(range(24))
    assert _equal(serial, flights)


def test_an_unreachable_cluster_fails_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="no Ray cluster reachable"):
        run_campaign(Campaign("pd", samples=4), tmp_path / "campaign", ray_address="127.0.0.1:1", progress=False)
    assert not (tmp_path / "campaign").exists()


def test_the_benchmark_on_ray_equals_the_in_process_run(local_ray):
    """Protects `flexlaunch benchmark --ray-address/--workers`: the (scenario, controller) tasks
    on Ray give the in-process summaries and traces exactly."""
    from baselines.benchmark import run_benchmark
    from baselines.lqg import LQGController
    from baselines.pd import PDController
    from flexlaunch_env.sim.scenarios import split

    test = split("test")
    splits = {"test": {name: test[name] for name in list(test)[:3]}}
    kwargs = {"n_episodes": 2, "progress": False, "horizon_s": 2.0}
    here = run_benchmark([PDController(), LQGController()], splits, workers=1, **kwargs)
    there = run_benchmark([PDController(), LQGController()], splits, workers=2, **kwargs)
    assert here["scenarios"] == there["scenarios"] and here["traces"] == there["traces"]
    assert here["controllers"] == there["controllers"]


def test_training_seeds_run_as_ray_tasks_on_one_thread(local_ray, tmp_path):
    """Protects `flexlaunch train --seeds`: each seed is one Ray task writing its own run folder,
    on one torch thread, and equals the in-process run of that seed on one thread."""
    import torch
    from stable_baselines3 import PPO
    from test_training import tiny_config  # tests/ is on the path (rootdir conftest)

    from training.train import train, train_seeds

    config = tiny_config(tmp_path, "ppo")
    runs = train_seeds("ppo", config, [1, 2], tmp_path / "runs", timesteps=400, workers=2)
    assert [run["seed"] for run in runs] == [1, 2] and all(run["cpu_threads"] == 1 for run in runs)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        here = train("ppo", config, 2, tmp_path / "here", timesteps=400, progress=False)
    finally:
        torch.set_num_threads(threads)
    assert here["timesteps"] == runs[1]["timesteps"]
    a = PPO.load(tmp_path / "runs" / "ppo_seed2" / "final_model.zip").policy.state_dict()
    b = PPO.load(tmp_path / "here" / "final_model.zip").policy.state_dict()
    assert all(torch.equal(a[key], b[key]) for key in a)
