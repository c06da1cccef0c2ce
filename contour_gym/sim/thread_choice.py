"""Parallel or serial, by measurement: the batched loop's choice of kernel, call by call.

A parallel region ends when its slowest thread does. When another process keeps one of the
cores busy, the thread that shares that core runs at a fraction of its speed, and the
parallel kernel can take longer than the serial one (measured on 2 cores: 64 stages of
Randomized-v1 with one core busy stepped at 0.8x the serial kernel's rate with 2 threads).
No schedule cures that for a batch split evenly, and the machine's load changes while a run
goes on, so the batch measures both: it runs the kernel that has been faster per
stage-sample (an exponential average of its recent calls) and, every ``probe_every``-th
call, the other one, whose figure the probe replaces (its old average is stale), so a
change of load is noticed within one or two probes. The probes
cost at most 1/probe_every of the gap between the two. Both kernels give bit-identical
results (each stage is advanced by the same code, in its own order), so the choice never
changes a trajectory.
"""
import time
from typing import Callable, Dict


class ThreadChoice:
    """Picks the parallel (True) or the serial (False) kernel for each call and learns from its time."""

    def __init__(self, probe_every: int = 32, smoothing: float = 0.3) -> None:
        if probe_every < 2:
            raise ValueError(f"probe_every = {probe_every!r} must be at least 2")
        self.probe_every = int(probe_every)
        self.smoothing = float(smoothing)
        #: the exponential average of seconds per stage-sample of each kernel (None: not yet run)
        self.cost: Dict[bool, float] = {True: None, False: None}
        self.calls = 0
        self.chosen = {True: 0, False: 0}

    def pick(self) -> bool:
        self.calls += 1
        for mode in (True, False):  # each is measured once before any comparison
            if self.cost[mode] is None:
                return mode
        best = self.cost[True] <= self.cost[False]
        return (not best) if self.calls % self.probe_every == 0 else best

    def record(self, parallel: bool, seconds: float, stage_samples: int) -> None:
        if stage_samples <= 0:
            return
        c = seconds / stage_samples
        old, other = self.cost[parallel], self.cost[not parallel]
        probe = old is not None and other is not None and old > other  # the one not in use
        self.cost[parallel] = c if old is None or probe else old + self.smoothing * (c - old)
        self.chosen[parallel] += 1

    def run(self, parallel_kernel: Callable[[], None], serial_kernel: Callable[[], None], stage_samples: int) -> bool:
        """Run one of the kernels (closures over the same arguments); returns whether it was the parallel one."""
        parallel = self.pick()
        t0 = time.perf_counter()
        (parallel_kernel if parallel else serial_kernel)()
        self.record(parallel, time.perf_counter() - t0, stage_samples)
        return parallel
