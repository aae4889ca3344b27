"""Engines: run one job over many episodes, in this process, a local process pool, or Ray.

An episode travels as compact arrays (:class:`Episode`: an index, a label and a dict of
float64 columns); a *job* is a picklable callable ``job(episode) -> EpisodeResult`` that
compiles its spec once per worker process (:mod:`tbtc.episode_jobs`).  Episodes are sent
in batches (one task or pool submission each, so a task's fixed cost is shared): of
``batch`` episodes when it is given, else sized as the run goes so that a task holds about
:data:`TASK_SECONDS` of work (from the seconds the episodes so far took; at most
:data:`MOST_PER_TASK` episodes).  At most ``window`` batches are in flight, so the driver
holds O(window · batch) episodes whatever the size of the dataset.  Results come back in
input order, which makes every engine's output identical to the in-process one.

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
import contextlib
import itertools
import multiprocessing
import os
import signal
import socket
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator, Mapping

import numpy as np

from tbtc.errors import UsageError
from tbtc.file_runner import _stop

__all__ = ["Episode", "EpisodeResult", "LocalEngine", "RayEngine", "make_engine", "stream", "ENGINES",
           "local_priority", "WORKER_DIED"]

ENGINES = ("local", "ray")
WORKER_DIED = "worker process died"
_CONTEXT = multiprocessing.get_context("spawn")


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


def _echo(ep: Episode) -> EpisodeResult:
    return EpisodeResult(ep.index, ep.label, "ok")


def _died(ep: Episode) -> EpisodeResult:
    return EpisodeResult(ep.index, ep.label, "failed", error=WORKER_DIED,
                         error_type=BrokenProcessPool)


def run_batch(job: Job, batch: list[Episode]) -> list[EpisodeResult]:
    """``job`` on every episode of ``batch`` (what a pool worker or a Ray task runs)."""
    return [job(ep) for ep in batch]


TASK_SECONDS = 0.25
MOST_PER_TASK = 512


class _Sizer:
    """Episodes per task: ``fixed``, or (``None``) enough for about :data:`TASK_SECONDS`
    of work at the mean seconds per episode seen so far (2 until a result is back)."""

    def __init__(self, fixed: int | None) -> None:
        self.fixed = None if fixed is None else max(1, int(fixed))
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
            return 2
        per = self.seconds / self.count
        return MOST_PER_TASK if per <= 0 else max(1, min(MOST_PER_TASK,
                                                        round(TASK_SECONDS / per)))


def _batches(episodes: Iterable[Episode], sizer: _Sizer) -> Iterator[list[Episode]]:
    it = iter(episodes)
    while batch := list(itertools.islice(it, sizer.size)):
        yield batch


class LocalEngine:
    """``jobs`` spawned worker processes (``jobs == 1``: in this process)."""

    name = "local"

    def __init__(self, jobs: int = 1, batch: int | None = None,
                 window: int | None = None) -> None:
        self.jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
        self.batch, self.window = batch, window or 4 * self.jobs

    @property
    def workers(self) -> int:
        return self.jobs

    def run(self, job: Job, episodes: Iterable[Episode]) -> Iterator[EpisodeResult]:
        """Each episode's result, in input order."""
        if self.jobs == 1:
            for ep in episodes:
                yield job(ep)
            return
        sizer = _Sizer(self.batch)
        source = _batches(episodes, sizer)
        pool = self._pool(self.jobs)
        pending: collections.deque = collections.deque()
        try:
            while True:
                while len(pending) < self.window and (batch := next(source, None)):
                    pending.append((batch, pool.submit(run_batch, job, batch)))
                if not pending:
                    return
                batch, fut = pending.popleft()
                try:
                    results = fut.result()
                except BrokenProcessPool:
                    _stop(pool)
                    results = [r for ep in batch for r in self._alone(job, ep)]
                    pool = self._pool(self.jobs)
                    # the batches behind it died with the same pool: send them again
                    pending = collections.deque(
                        (b, f if f.done() and not f.cancelled() and f.exception() is None
                         else pool.submit(run_batch, job, b)) for b, f in pending)
                yield from sizer.saw(results)
        finally:
            _stop(pool)

    def _alone(self, job: Job, ep: Episode) -> list[EpisodeResult]:
        pool = self._pool(1)
        try:
            return pool.submit(run_batch, job, [ep]).result()
        except BrokenProcessPool:
            return [_died(ep)]
        finally:
            _stop(pool)

    @staticmethod
    def _pool(workers: int) -> ProcessPoolExecutor:
        # spawn, not fork: a solver's thread pool (HiGHS) does not survive a fork
        return ProcessPoolExecutor(max_workers=workers, mp_context=_CONTEXT,
                                   initializer=_ignore_sigint)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; the driver stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)


RAY_HINT = "pip install 'tbtc[ray]'"
_NICENESS = "RAY_worker_niceness"


@contextlib.contextmanager
def local_priority() -> Iterator[None]:
    """Inside, a Ray instance started here runs its workers at this process's priority,
    as the local pool's are (Ray's own default is nice 15: on a busy machine such workers
    get a few per cent of a core); ``RAY_worker_niceness`` set by the user wins."""
    if _NICENESS in os.environ:
        yield
        return
    os.environ[_NICENESS] = "0"
    try:
        yield
    finally:
        os.environ.pop(_NICENESS, None)


def _ray():
    try:
        import ray
    except ModuleNotFoundError as exc:
        raise UsageError(f'engine="ray" needs Ray ({exc.name} is not installed)', None,
                         RAY_HINT) from None
    return ray


_RAY_ADDRESS_HINT = ("start its head node with `ray start` (head option) and pass the address "
                     "it prints, HOST:PORT")
PROBE_SECONDS = 5.0
"""How long the driver waits for a TCP answer from the Ray address before giving up."""


def _probe(address: str) -> None:
    """A :class:`UsageError` within :data:`PROBE_SECONDS` when nothing listens at ``address``
    (HOST:PORT or ray://HOST:PORT; ``auto`` is left to Ray): ``ray.init`` itself retries a
    dead address for a minute, printing warnings all the while."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, colon, port = hostport.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(f"the Ray address {address!r} is not HOST:PORT", None, _RAY_ADDRESS_HINT)
    try:
        with socket.create_connection((host, int(port)), timeout=PROBE_SECONDS):
            pass
    except OSError as err:
        why = "no answer" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise UsageError(f"cannot reach the Ray cluster at {address!r}: {why}", None,
                         _RAY_ADDRESS_HINT) from None


_CONNECT_ENV = {"RAY_gcs_server_port_wait_time_s": "5"}
"""While connecting to a Ray address: give up on a port that answers but is no Ray head
after ~5 tries a second apart (Ray's default is 20, each with a warning).  A value the user
set wins."""


@contextlib.contextmanager
def _quick_connect() -> Iterator[None]:
    added = {k: v for k, v in _CONNECT_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


class RayEngine:
    """Ray tasks: on the cluster at ``address``, else a local Ray instance of ``jobs`` CPUs.

    A Ray instance already started in this process (``ray.init`` by the caller) is used
    as it is and left running; one this engine starts is shut down when the run ends (a
    local one runs its workers at this process's priority: :func:`local_priority`).
    A task whose worker dies is retried ``max_retries`` times, then its episodes alone.
    ``log_to_driver``: what the workers print shows in this process's output (for jobs whose
    progress lines are the user's view of a long run; off by default, as tables go there).
    """

    name = "ray"

    def __init__(self, address: str | None = None, jobs: int = 0, batch: int | None = None,
                 window: int | None = None, max_retries: int = 3,
                 log_to_driver: bool = False) -> None:
        self.ray = _ray()
        self.address, self.batch, self.max_retries = address, batch, max_retries
        self.log_to_driver = log_to_driver
        self.jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
        self._window = window

    @property
    def workers(self) -> int:
        ray = self.ray
        return int(ray.cluster_resources().get("CPU", self.jobs)) if ray.is_initialized() \
            else self.jobs

    def _start(self) -> bool:
        ray = self.ray
        if ray.is_initialized():
            return False
        if self.address:
            _probe(self.address)
        try:
            if self.address:
                with _quick_connect():
                    ray.init(address=self.address, log_to_driver=self.log_to_driver)
            else:
                with local_priority():
                    ray.init(num_cpus=self.jobs, include_dashboard=False,
                             log_to_driver=self.log_to_driver)
        except (ConnectionError, ValueError) as err:     # ValueError: a malformed address
            raise UsageError(f"cannot reach the Ray cluster at {self.address!r}: {err}", None,
                             _RAY_ADDRESS_HINT) from None
        return True


    def run(self, job: Job, episodes: Iterable[Episode]) -> Iterator[EpisodeResult]:
        """Each episode's result, in input order."""
        ray = self.ray
        started = self._start()
        try:
            task = ray.remote(max_retries=self.max_retries)(run_batch)
            alone = ray.remote(max_retries=1)(run_batch)
            window = self._window or 4 * self.workers
            job_ref = ray.put(job)         # sent once, not with every task
            pending: collections.deque = collections.deque()
            sizer = _Sizer(self.batch)
            source = _batches(episodes, sizer)
            while True:
                while len(pending) < window and (batch := next(source, None)):
                    pending.append((batch, task.remote(job_ref, batch)))
                if not pending:
                    return
                batch, ref = pending.popleft()
                yield from sizer.saw(self._get(ref, batch, alone, job_ref))
        finally:
            if started:
                ray.shutdown()

    def _get(self, ref, batch: list[Episode], alone, job_ref) -> list[EpisodeResult]:
        ray = self.ray
        died = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                ray.exceptions.RaySystemError)
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as err:   # jobs catch their own: the task itself
            return [_failed(ep, err) for ep in batch]
        except died:
            results = []
            for ep in batch:               # only the episode that kills its worker fails
                try:
                    results += ray.get(alone.remote(job_ref, [ep]))
                except ray.exceptions.RayTaskError as err:
                    results.append(_failed(ep, err))
                except died:
                    results.append(_died(ep))
            return results


def _failed(ep: Episode, err: BaseException) -> EpisodeResult:
    cause = getattr(err, "cause", None) or err
    first = str(cause).strip().splitlines()[-1] if str(cause).strip() else ""
    return EpisodeResult(ep.index, ep.label, "failed",
                         error=f"the Ray task failed: {type(cause).__name__}: {first}",
                         error_type=type(cause))


def make_engine(name: str = "local", jobs: int = 0, address: str | None = None,
                batch: int | None = None) -> LocalEngine | RayEngine:
    """The engine called ``name`` (:data:`ENGINES`); ``address`` only for Ray."""
    if name == "ray":
        return RayEngine(address, jobs, batch)
    if address is not None:
        raise UsageError("an address names a Ray cluster", None, 'add engine="ray"')
    return LocalEngine(jobs, batch)


def stream(engine: LocalEngine | RayEngine, job: Job, pairs: Iterable[tuple[Episode, object]]
           ) -> Iterator[tuple[object, Episode, EpisodeResult]]:
    """(payload, episode, result) for each (episode, payload) of ``pairs``, in order.

    The payload (what the driver needs to write the result: the source episode, a file
    name) stays in this process; only the episode is sent.  Both are held only while the
    episode is in flight.
    """
    held: collections.deque = collections.deque()

    def feed() -> Iterator[Episode]:
        for ep, payload in pairs:
            held.append((payload, ep))
            yield ep

    for res in engine.run(job, feed()):
        payload, ep = held.popleft()
        yield payload, ep, res
