"""Run a campaign's independent tasks on Ray, or in this process (no home-made job system).

A campaign is a list of tasks, each a picklable payload for one module-level function; the
function's result depends on its payload alone, so the results do not depend on where, in which
order or on how many workers the tasks run. ``run_tasks`` hands each finished result to the
caller's ``on_result`` in the driver (which writes it: a resumed campaign skips what was
written), in completion order.

- ``workers == 1`` and no address: in this process, one task after another, no Ray.
- Otherwise Ray: the cluster at ``ray_address`` (``ray start --head`` prints it; "auto" finds
  a local one), or a local Ray started with ``workers`` CPUs (default: this machine's), its
  workers at normal priority (Ray renices them to 15 by default, and on a busy machine a
  campaign then crawls: a loop ran 7x slower in a worker than in the driver). Each task
  takes one CPU and runs its numba step and torch on one thread. At most ``workers`` tasks are
  in flight. A worker that dies mid-task has the task retried (``MAX_RETRIES``, Ray's system
  failure retries); a task that raises fails the campaign with the task's error.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Callable, Sequence
from typing import Any

MAX_RETRIES = 3  # re-runs of a task whose worker died (Ray: max_retries, system failures only)
CONNECT_TIMEOUT_S = 5.0


def check_workers(workers: int | None) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"--workers must be a positive integer, got {workers!r}")


def check_ray_address(address: str | None) -> None:
    """Fail before any work when a cluster address cannot be reached: 'auto', HOST:PORT or
    ray://HOST:PORT (a TCP connection to the port is tried, CONNECT_TIMEOUT_S)."""
    if address is None or address == "auto":
        return
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--ray-address {address!r}: expected 'auto', HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as error:
        raise ValueError(
            f"--ray-address {address!r}: no Ray cluster reachable there ({error}); start one with"
            " 'ray start --head' and pass the address it prints"
        ) from None


WORKER_NICENESS = "0"  # Ray's default renices its workers to 15: on a busy machine they starve (7x slower, measured)


def start_local_ray(cpus: int | None) -> None:
    """A local Ray of ``cpus`` CPUs (default: this machine's) whose workers run at normal
    priority (``RAY_worker_niceness``, unless the environment sets it)."""
    import ray

    os.environ.setdefault("RAY_worker_niceness", WORKER_NICENESS)
    ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False)


def require_ray() -> Any:
    """The ray module, or a clear error naming the extra that installs it."""
    try:
        import ray
    except ModuleNotFoundError:
        raise ValueError("Ray is not installed: pip install -e '.[dist]', or run in this process with --workers 1") from None
    return ray


def uses_ray(workers: int | None, ray_address: str | None) -> bool:
    return ray_address is not None or workers != 1


def single_threaded() -> None:
    """One thread for this task's numba step and torch (the task holds one CPU). Ray starts a
    one-CPU task's worker with OMP_NUM_THREADS=1, which torch reads when it is imported; one
    imported already is set here. numba's pool size (NUMBA_NUM_THREADS) is left alone: the
    compiled step's cache is keyed on it."""
    import numba

    numba.set_num_threads(1)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _in_worker(function: Callable[[Any], Any], payload: Any) -> Any:
    single_threaded()
    return function(payload)


def run_tasks(
    function: Callable[[Any], Any],
    payloads: Sequence[Any],
    on_result: Callable[[int, Any], None],
    workers: int | None = None,
    ray_address: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Run ``function(payload)`` for every payload and call ``on_result(index, result)`` in the
    driver as each finishes; ``progress(n)`` after every n finished tasks."""
    check_workers(workers)
    if not uses_ray(workers, ray_address):
        for index, payload in enumerate(payloads):
            on_result(index, function(payload))
            if progress is not None:
                progress(1)
        return
    ray = require_ray()
    check_ray_address(ray_address)
    started_here = not ray.is_initialized()
    if started_here:
        if ray_address is not None:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            start_local_ray(workers)
    try:
        limit = workers if workers is not None else max(int(ray.cluster_resources().get("CPU", 1)), 1)
        remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_in_worker)
        function_ref = ray.put(function)
        pending: dict[Any, int] = {}
        queue = list(enumerate(payloads))
        queue.reverse()
        while queue or pending:
            while queue and len(pending) < limit:
                index, payload = queue.pop()
                pending[remote.remote(function_ref, payload)] = index
            done, _ = ray.wait(list(pending), num_returns=1)
            for reference in done:
                on_result(pending.pop(reference), ray.get(reference))
                if progress is not None:
                    progress(1)
    finally:
        if started_here:
            ray.shutdown()


__all__ = ["MAX_RETRIES", "check_ray_address", "check_workers", "require_ray", "run_tasks", "start_local_ray", "uses_ray"]
