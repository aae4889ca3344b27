"""Engines: run one job over many episodes, in this process, a local process pool, or Ray.

An episode travels as compact arrays (:class:`Episode`: an index, a label and a dict of
float64 columns); a *job* is a picklable callable ``job(episode) -> EpisodeResult`` that
compiles its spec once per worker process (:mod:`tbtc.episode_jobs`).  Episodes are sent
in chunks (one task or pool submission each, so a task's fixed cost is shared): of
``batch`` episodes when it is given, else sized as the run goes so that a task holds about
:data:`TASK_SECONDS` of work (from the seconds the episodes so far took; at most
:data:`MOST_PER_TASK` episodes) and, when the run is told how many episodes there are, so
that the last chunks shrink and the workers finish together (:class:`Chunker`).  At most
``window`` chunks are in flight, so the driver holds O(window · batch) episodes whatever
the size of the dataset.  Results come back in input order, which makes every engine's
output identical to the in-process one.  An engine's ``observe`` sees each task's clocks
(:class:`TaskTiming`: its body in the worker, its submission and wait in the driver).

Failures: a job catches its own episode's error (``status == "failed"``, the others go
on).  A worker process that dies takes its batch with it; the batch is retried (Ray:
``max_retries``; the pool: in a fresh pool), then each of its episodes alone, so only the
episode that kills its worker fails ("worker process died").

>>> eng = LocalEngine(jobs=1)
>>> [r.status for r in eng.run(_echo, [Episode(0, "a", {})])]
['ok']
"""
from __future__ import annotations

import collections
import dataclasses
import multiprocessing
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Iterable, Iterator

from tbtc.engine_ray import PROBE_SECONDS, RAY_HINT, RayEngine, local_priority
from tbtc.engine_tasks import (CHUNKS_PER_WORKER, LEAST_TASK_SECONDS, MOST_PER_TASK,
                               TASK_SECONDS, WORKER_DIED, Chunker, Episode, EpisodeResult, Job,
                               Observer, TaskTiming, _died, _echo, in_process, run_batch)
from tbtc.errors import UsageError
from tbtc.file_runner import _stop

__all__ = ["Episode", "EpisodeResult", "TaskTiming", "LocalEngine", "RayEngine", "make_engine",
           "stream", "ENGINES", "local_priority", "WORKER_DIED", "RAY_HINT", "PROBE_SECONDS",
           "TASK_SECONDS", "LEAST_TASK_SECONDS", "MOST_PER_TASK", "CHUNKS_PER_WORKER",
           "Chunker", "run_batch"]

ENGINES = ("local", "ray")
_CONTEXT = multiprocessing.get_context("spawn")


class LocalEngine:
    """``jobs`` spawned worker processes (``jobs == 1``: in this process).  ``observe``:
    called with each task's clocks (:class:`TaskTiming`; in this process, each episode's)."""

    name = "local"

    def __init__(self, jobs: int = 1, batch: int | None = None, window: int | None = None,
                 observe: Observer | None = None) -> None:
        self.jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
        self.batch, self.window = batch, window or 4 * self.jobs
        self.observe = observe

    @property
    def workers(self) -> int:
        return self.jobs

    def run(self, job: Job, episodes: Iterable[Episode], total: int | None = None
            ) -> Iterator[EpisodeResult]:
        """Each episode's result, in input order (``total``: how many, when known)."""
        if self.jobs == 1:
            yield from in_process(job, episodes, self.observe)
            return
        chunker = Chunker(self.batch, self.jobs, total)
        source = chunker.chunks(episodes)
        pool = self._pool(self.jobs)
        pending: collections.deque = collections.deque()
        try:
            while True:
                while len(pending) < self.window and (batch := next(source, None)):
                    pending.append((batch, *_submit(pool, job, batch)))
                if not pending:
                    return
                batch, fut, submit = pending.popleft()
                t0 = time.perf_counter()
                try:
                    results, timing = fut.result()
                except BrokenProcessPool:
                    _stop(pool)
                    results, timing = [r for ep in batch for r in self._alone(job, ep)], None
                    pool = self._pool(self.jobs)
                    # the batches behind it died with the same pool: send them again
                    pending = collections.deque(
                        (b, f, s) if f.done() and not f.cancelled() and f.exception() is None
                        else (b, *_submit(pool, job, b)) for b, f, s in pending)
                if self.observe is not None and timing is not None:
                    self.observe(dataclasses.replace(timing, submit=submit,
                                                     wait=time.perf_counter() - t0))
                yield from chunker.saw(results)
        finally:
            _stop(pool)

    def _alone(self, job: Job, ep: Episode) -> list[EpisodeResult]:
        pool = self._pool(1)
        try:
            return pool.submit(run_batch, job, [ep]).result()[0]
        except BrokenProcessPool:
            return [_died(ep)]
        finally:
            _stop(pool)

    @staticmethod
    def _pool(workers: int) -> ProcessPoolExecutor:
        # spawn, not fork: a solver's thread pool (HiGHS) does not survive a fork
        return ProcessPoolExecutor(max_workers=workers, mp_context=_CONTEXT,
                                   initializer=_ignore_sigint)


def _submit(pool: ProcessPoolExecutor, job: Job, batch: list[Episode]) -> tuple:
    """(future, driver seconds to submit it)."""
    t0 = time.perf_counter()
    fut = pool.submit(run_batch, job, batch)
    return fut, time.perf_counter() - t0


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; the driver stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def make_engine(name: str = "local", jobs: int = 0, address: str | None = None,
                batch: int | None = None) -> LocalEngine | RayEngine:
    """The engine called ``name`` (:data:`ENGINES`); ``address`` only for Ray."""
    if name == "ray":
        return RayEngine(address, jobs, batch)
    if address is not None:
        raise UsageError("an address names a Ray cluster", None, 'add engine="ray"')
    return LocalEngine(jobs, batch)


def stream(engine: LocalEngine | RayEngine, job: Job, pairs: Iterable[tuple[Episode, object]],
           total: int | None = None) -> Iterator[tuple[object, Episode, EpisodeResult]]:
    """(payload, episode, result) for each (episode, payload) of ``pairs``, in order.

    The payload (what the driver needs to write the result: the source episode, a file
    name) stays in this process; only the episode is sent.  Both are held only while the
    episode is in flight.  ``total``: how many pairs there are, when known (it only
    shapes the chunks: an estimate does no harm).
    """
    held: collections.deque = collections.deque()

    def feed() -> Iterator[Episode]:
        for ep, payload in pairs:
            held.append((payload, ep))
            yield ep

    for res in engine.run(job, feed(), total):
        payload, ep = held.popleft()
        yield payload, ep, res
