"""An engine's overhead from its tasks' own clocks (:class:`tbtc.engine.TaskTiming`).

Over a steady interval [t0, t1] of a run on ``W`` workers, the workers had ``W·(t1 − t0)``
seconds; the task bodies (timed inside the workers) used ``body`` of them; the rest is the
engine's overhead, as a share of ``body``.  It is split, per worker, into the gaps between
its consecutive tasks (what each task costs around its body: dispatch, the episodes'
and the results' serialization, the worker waiting for the driver), the time before its
first task of the interval and after its last (the run's tail: workers idle while the last
tasks finish).  A loaded machine slows the bodies and the gaps alike, so this share moves
far less than a ratio of two wall-clock totals.

>>> from tbtc.engine import TaskTiming
>>> c = Clocks()
>>> for k in range(4):              # one worker: 1 s bodies, 0.1 s apart
...     c(TaskTiming(2, "w", 10.0 + 1.1 * k, 1.0, 1.0))
>>> a = c.attribute(10.0, 14.3, 1)
>>> round(100 * a.overhead, 1), round(a.gap_ms), a.episodes
(7.5, 100, 8.0)
"""
from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from tbtc.engine import TaskTiming


@dataclass(frozen=True)
class Attribution:
    """Where a run's worker time went, in [t0, t1] (shares of the bodies' time)."""

    overhead: float      # (W·(t1 − t0) − body) / body
    between: float       # the gaps between one worker's consecutive tasks, / body
    ends: float          # before a worker's first task and after its last (or no task), / body
    gap_ms: float        # mean gap between one worker's consecutive tasks, ms
    body_ms: float       # body seconds per episode, ms
    cpu_share: float     # the bodies' CPU seconds / their wall seconds (< 1: preempted)
    per_task: float      # episodes per task
    submit_ms: float     # driver seconds per episode to submit the tasks, ms
    wait_ms: float       # driver seconds per episode blocked on results, ms
    episodes: float      # episodes whose bodies ran in [t0, t1] (pro rata)


class Clocks:
    """An engine's ``observe``: keeps every task's clocks."""

    def __init__(self) -> None:
        self.tasks: list[TaskTiming] = []

    def __call__(self, timing: TaskTiming) -> None:
        self.tasks.append(timing)

    def attribute(self, t0: float, t1: float, workers: int) -> Attribution:
        """The :class:`Attribution` of [t0, t1] (``time.time`` values) on ``workers``."""
        spans = [t for t in self.tasks if t.inside(t0, t1) > 0]
        body = sum(t.inside(t0, t1) for t in spans)
        share = {id(t): t.inside(t0, t1) / t.body for t in spans}
        episodes = sum(t.episodes * share[id(t)] for t in spans)
        cpu = sum(t.cpu * share[id(t)] for t in spans)
        by_worker = collections.defaultdict(list)
        for t in spans:
            by_worker[t.worker].append(t)
        between, gaps = 0.0, 0
        for ts in by_worker.values():
            ts.sort(key=lambda t: t.start)
            for a, b in zip(ts, ts[1:]):
                between += max(0.0, min(b.start, t1) - max(a.start + a.body, t0))
                gaps += 1
        total = workers * (t1 - t0)
        ends = total - body - between
        submit = sum(t.submit * share[id(t)] for t in spans)
        wait = sum(t.wait * share[id(t)] for t in spans)
        per_ep = 1e3 / max(episodes, 1e-12)
        return Attribution((total - body) / body, between / body, ends / body,
                           1e3 * between / max(gaps, 1), body * per_ep,
                           cpu / body, episodes / max(sum(share.values()), 1e-12),
                           submit * per_ep, wait * per_ep, episodes)


def summary(values: list[float], fmt: str = "+.1f", scale: float = 100.0) -> str:
    """``median (worst)`` of ``values`` (worst: the largest), scaled."""
    v = [scale * x for x in values]
    return f"{float(np.median(v)):{fmt}} ({max(v):{fmt}})"
