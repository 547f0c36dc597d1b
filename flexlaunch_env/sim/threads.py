"""How many threads a batch's parallel step runs on: chosen by timing the step itself.

numba's parallel step is a fork-join: each thread gets an equal share of the chunks and the call
returns when the last one is done. On a quiet machine two threads nearly halve a 4096-env step.
When another process holds one of the cores, the thread the scheduler parks there finishes its
share one time slice (milliseconds) late, so the whole step waits, and two threads run several
times slower than one (measured: 10x). No load reading sees this reliably (a busy neighbour in
the hypervisor shows in no process list), so ``ThreadTuner`` measures instead. It runs the
fastest thread count, by the median of its recent step times, and now and then probes the
others. A probe of a slow count costs a slow step, so a count is probed again only after
enough steps that the probes' excess together stays under ``PROBE_BUDGET`` of the time (up to
``MAX_PROBE_INTERVAL`` steps apart); a probe that beats the leader replaces that count's older
times, so a core that frees up is taken back at its next probe. numba's thread count is one
setting per Python thread, shared by every batch: each parallel call sets it if it differs. The results do not
depend on the thread count (the kernel sums in a fixed order; tests hold it), so switching
changes nothing but the speed.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numba

AUTO = "auto"
HISTORY = 5  # step times kept per thread count; their median is robust to one hiccup
PROBE_BUDGET = 0.01  # the share of time all probes of slower counts together may cost
MIN_PROBE_INTERVAL = 16  # steps between probes of a count, at least
MAX_PROBE_INTERVAL = 8192  # and at most (a few seconds at 4096 envs), so a count that became fast is found again


def one_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """BLAS and LAPACK on one thread (threadpoolctl) for the small dense problems of model
    building and controller design (an 86-DOF generalised eigenproblem, a 30-state Riccati
    equation). OpenBLAS's thread pool costs more than it gives at these sizes, and with one core
    busy far more: an 86-DOF ``eigh`` measured 80-120 ms against 1-2 ms on one thread, a pool
    member 80 against 10 ms. The results agree with the thread pool's to rounding, amplified by
    the eigenproblem: bit-identical on one machine here, within 6e-9 of each matrix's largest
    entry on another (OpenBLAS's Haswell kernels on an AMD EPYC; a test holds 1e-7). Model
    building always runs on one thread, so a result never depends on the BLAS threads."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def usable_threads() -> int:
    """Threads numba may run here: its pool size, capped by the CPUs this process may use
    (its affinity where the platform tells it, else the CPU count)."""
    pool: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    affinity = getattr(os, "sched_getaffinity", None)
    cpus = len(affinity(0)) if affinity is not None else (os.cpu_count() or 1)
    return max(1, min(pool, cpus))


def candidate_counts(maximum: int) -> tuple[int, ...]:
    """1, 2, 4, ... up to and including ``maximum``."""
    counts = [1]
    while counts[-1] * 2 < maximum:
        counts.append(counts[-1] * 2)
    if maximum > 1:
        counts.append(maximum)
    return tuple(counts)


def check_threads(threads: Any) -> None:
    """``threads``: "auto" or a whole number in [1, usable_threads()]."""
    if threads == AUTO:
        return
    limit = usable_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= limit:
        raise ValueError(f'threads = {threads!r}; choose "auto" or a whole number in [1, {limit}] (the CPUs numba may use here)')


class ThreadTuner:
    """Runs a parallel compiled call on the thread count that is fastest now (see the module)."""

    def __init__(self, counts: Sequence[int], clock: Callable[[], float] = time.perf_counter) -> None:
        if not counts or any(count < 1 for count in counts):
            raise ValueError(f"thread counts must be positive, got {counts!r}")
        self.counts = tuple(counts)
        self.clock = clock
        self.times: dict[int, deque[float]] = {count: deque(maxlen=HISTORY) for count in self.counts}
        self.medians: dict[int, float] = dict.fromkeys(self.counts, math.inf)  # unmeasured: never the best
        self.next_probe: dict[int, int] = dict.fromkeys(self.counts, 0)
        self.steps = 0
        self.calls: dict[int, int] = dict.fromkeys(self.counts, 0)  # the first call of a count starts its threads: not timed
        self.best = self.counts[-1]

    @classmethod
    def for_setting(cls, threads: int | str, clamp: bool = False) -> ThreadTuner:
        """A tuner over 1, 2, 4, ... usable threads for "auto"; a fixed count otherwise. With
        ``clamp`` (a batch unpickled on another machine) a fixed count beyond this machine's
        usable threads runs on those, with a warning, instead of raising."""
        if clamp and threads != AUTO and isinstance(threads, int) and threads > usable_threads():
            warnings.warn(f"threads = {threads} pickled on another machine; {usable_threads()} usable here", stacklevel=2)
            threads = usable_threads()
        check_threads(threads)
        return cls(candidate_counts(usable_threads()) if threads == AUTO else (int(threads),))

    def median_s(self, count: int) -> float:
        return self.medians[count]

    def choose(self) -> int:
        """The count for the next step: one still short of samples, a probe that is due, else the best."""
        for count in self.counts:
            if len(self.times[count]) < 2:  # two timed samples each before any judgement
                return count
        best = self.best
        for count in self.counts:
            if count != best and self.steps >= self.next_probe[count]:
                return count
        return best

    def record(self, count: int, seconds: float) -> None:
        self.calls[count] += 1
        if self.calls[count] == 1:
            self.steps += 1
            return
        times = self.times[count]
        if count != self.best and self.times[self.best] and seconds < self.medians[self.best]:
            times.clear()  # a probe beat the leader: this count's older times are stale
        times.append(seconds)
        self.medians[count] = sorted(times)[len(times) // 2]
        self.steps += 1
        self.best = min(self.counts, key=self.medians.__getitem__)  # the lowest median step time
        if count != self.best:  # a probe: come back when its excess fits its share of the budget
            excess = max(self.medians[count] / self.medians[self.best] - 1.0, 0.0)
            share = PROBE_BUDGET / (len(self.counts) - 1)
            interval = min(max(int(excess / share), MIN_PROBE_INTERVAL), MAX_PROBE_INTERVAL)
            self.next_probe[count] = self.steps + interval

    def run(self, serial: Callable[..., None], parallel: Callable[..., None], *arguments: Any) -> None:
        """One step on the chosen thread count, timed: ``serial(*arguments)`` for one thread (no
        fork-join at all), else ``parallel(*arguments, count)`` with numba's thread count set to
        ``count`` (it stays so after the call)."""
        count = self.choose()
        if count == 1:
            start = self.clock()
            serial(*arguments)
            self.record(count, self.clock() - start)
            return
        if numba.get_num_threads() != count:  # numba's count is per Python thread, shared with other batches
            numba.set_num_threads(count)
        start = self.clock()
        parallel(*arguments, count)
        self.record(count, self.clock() - start)


__all__ = ["AUTO", "ThreadTuner", "candidate_counts", "check_threads", "usable_threads"]
