"""What the engines of :mod:`tbtc.engine` send and get back: episodes, results, and tasks
(chunks of episodes), their sizes and their clocks.

A *task* is one chunk of episodes run by one worker (:func:`run_batch`); its size comes
from :class:`Chunker`: fixed, or about :data:`TASK_SECONDS` of work at the mean seconds
per episode seen so far and, when the number of episodes is known, at most the episodes
not yet sent over :data:`CHUNKS_PER_WORKER` per worker, but not under
:data:`LEAST_TASK_SECONDS` of work.  So each worker gets several chunks, the last chunks
shrink and the workers finish together, and a task's fixed cost (a round trip between
the driver and the worker: a few ms on a quiet machine, 15-40 ms on a loaded one, see
benchmarks/README.md) stays small against its work.  Each task reports its clocks (:class:`TaskTiming`), taken in the
worker around its body and in the driver around its submission and its wait: an
engine's overhead is the worker time not spent in task bodies.

>>> ch = Chunker(None, workers=2, total=200)
>>> ch.size                     # nothing measured yet
2
>>> _ = ch.saw([EpisodeResult(0, "a", "ok", 0.01)] * 2)
>>> ch.size                     # 1 s of work would be 100: at most 200 / (2 * 2) ...
50
>>> ch.sent = 180
>>> ch.size                     # ... and at the end 0.1 s of work, not 20 / (2 * 2)
10
"""
from __future__ import annotations

import itertools
import math
import os
import socket
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator, Mapping

import numpy as np

__all__ = ["Episode", "EpisodeResult", "TaskTiming", "Chunker", "run_batch", "WORKER_DIED",
           "TASK_SECONDS", "LEAST_TASK_SECONDS", "MOST_PER_TASK", "CHUNKS_PER_WORKER"]

WORKER_DIED = "worker process died"


@dataclass(frozen=True)
class Episode:
    """One episode as shipped to a worker: its position, a label and its columns."""

    index: int
    label: str
    columns: Mapping[str, np.ndarray]
    error: str | None = None            # the driver could not read it: it fails as it is


@dataclass(frozen=True)
class EpisodeResult:
    """What a job returns for one episode (``columns``: the new trace, when it changed)."""

    index: int
    label: str
    status: str
    seconds: float = 0.0
    robustness_before: float = float("nan")
    robustness_after: float = float("nan")
    cost: float = float("nan")
    columns: Mapping[str, np.ndarray] | None = None
    error: str | None = None
    error_type: type[BaseException] | None = None
    details: Mapping[str, object] = field(default_factory=dict)

    @property
    def input(self) -> str:             # the summary table names an episode by its label
        return self.label


Job = Callable[[Episode], EpisodeResult]


@dataclass(frozen=True)
class TaskTiming:
    """One task's clocks.  Worker side: where it ran, when its body began (``time.time``)
    and how long the body took, in wall and in the worker process's CPU seconds.  Driver
    side: the seconds spent submitting it (serializing its episodes, for Ray) and blocked
    on its result (and deserializing it).  In-process runs report each episode as a task."""

    episodes: int
    worker: str
    start: float
    body: float
    cpu: float
    submit: float = 0.0
    wait: float = 0.0

    def inside(self, t0: float, t1: float) -> float:
        """Seconds of the body between the wall-clock times ``t0`` and ``t1``."""
        return max(0.0, min(self.start + self.body, t1) - max(self.start, t0))


Observer = Callable[[TaskTiming], None]


def _echo(ep: Episode) -> EpisodeResult:
    return EpisodeResult(ep.index, ep.label, "ok")


def _died(ep: Episode) -> EpisodeResult:
    return EpisodeResult(ep.index, ep.label, "failed", error=WORKER_DIED,
                         error_type=BrokenProcessPool)


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_batch(job: Job, batch: list[Episode]) -> tuple[list[EpisodeResult], TaskTiming]:
    """``job`` on every episode of ``batch`` (what a pool worker or a Ray task runs), and
    the task's worker-side clocks."""
    start, t0, c0 = time.time(), time.perf_counter(), time.process_time()
    results = [job(ep) for ep in batch]
    return results, TaskTiming(len(batch), _worker(), start, time.perf_counter() - t0,
                               time.process_time() - c0)


def in_process(job: Job, episodes: Iterable[Episode], observe: Observer | None
               ) -> Iterator[EpisodeResult]:
    """``job`` on each episode here, each timed as a task of one when ``observe``."""
    if observe is None:
        yield from map(job, episodes)
        return
    for ep in episodes:
        results, timing = run_batch(job, [ep])
        observe(timing)
        yield results[0]


TASK_SECONDS = 1.0
LEAST_TASK_SECONDS = 0.1
MOST_PER_TASK = 512
CHUNKS_PER_WORKER = 2


class Chunker:
    """Episodes per task: ``fixed``, or (``None``) enough for about :data:`TASK_SECONDS`
    of work at the mean seconds per episode seen so far (2 until a result is back; at most
    :data:`MOST_PER_TASK`); with ``total`` known, also at most the episodes not yet sent
    over :data:`CHUNKS_PER_WORKER` × ``workers``, but not under :data:`LEAST_TASK_SECONDS`
    of work (and at least 1)."""

    def __init__(self, fixed: int | None, workers: int = 1, total: int | None = None) -> None:
        self.fixed = None if fixed is None else max(1, int(fixed))
        self.workers, self.total, self.sent = max(1, workers), total, 0
        self.seconds, self.count = 0.0, 0

    def saw(self, results: list[EpisodeResult]) -> list[EpisodeResult]:
        self.seconds += sum(r.seconds for r in results)
        self.count += len(results)
        return results

    @property
    def size(self) -> int:
        if self.fixed is not None:
            return self.fixed
        if not self.count:
            size, least = 2, 1
        else:
            per = self.seconds / self.count
            size, least = ((MOST_PER_TASK, MOST_PER_TASK) if per <= 0 else
                           (round(TASK_SECONDS / per), math.ceil(LEAST_TASK_SECONDS / per)))
            size = max(1, min(MOST_PER_TASK, size))
        if self.total is not None:
            left = max(0, self.total - self.sent)
            size = min(size, max(least, math.ceil(left / (CHUNKS_PER_WORKER * self.workers))))
        return max(1, size)

    def chunks(self, episodes: Iterable[Episode]) -> Iterator[list[Episode]]:
        """``episodes`` in chunks of :attr:`size` at the time each is cut."""
        it = iter(episodes)
        while batch := list(itertools.islice(it, self.size)):
            self.sent += len(batch)
            yield batch
