"""The Ray engine of :mod:`tbtc.engine`: tasks of chunks of episodes on a local Ray
instance or a cluster (``tbtc eval|repair --engine ray [--address ADDR]``).

Ray is imported only when the engine is made; without it, :class:`RayEngine` raises a
:class:`~tbtc.errors.UsageError` that says how to get it (:data:`RAY_HINT`).
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import os
import socket
import time
from typing import Iterable, Iterator

from tbtc.engine_tasks import (Chunker, Episode, EpisodeResult, Job, Observer, TaskTiming,
                               _died, run_batch)
from tbtc.errors import UsageError, optional_import

__all__ = ["RayEngine", "local_priority", "RAY_HINT", "PROBE_SECONDS"]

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
    ``observe``: called with each task's clocks (:class:`~tbtc.engine_tasks.TaskTiming`).
    """

    name = "ray"

    def __init__(self, address: str | None = None, jobs: int = 0, batch: int | None = None,
                 window: int | None = None, max_retries: int = 3,
                 log_to_driver: bool = False, observe: Observer | None = None) -> None:
        self.ray = optional_import("ray", 'engine="ray" needs Ray', RAY_HINT)
        self.observe = observe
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

    def run(self, job: Job, episodes: Iterable[Episode], total: int | None = None
            ) -> Iterator[EpisodeResult]:
        """Each episode's result, in input order (``total``: how many, when known)."""
        ray = self.ray
        started = self._start()
        try:
            task = ray.remote(max_retries=self.max_retries)(run_batch)
            alone = ray.remote(max_retries=1)(run_batch)
            workers = self.workers
            window = self._window or 4 * workers
            job_ref = ray.put(job)         # sent once, not with every task
            pending: collections.deque = collections.deque()
            chunker = Chunker(self.batch, workers, total)
            source = chunker.chunks(episodes)
            while True:
                while len(pending) < window and (batch := next(source, None)):
                    t0 = time.perf_counter()
                    ref = task.remote(job_ref, batch)
                    pending.append((batch, ref, time.perf_counter() - t0))
                if not pending:
                    return
                batch, ref, submit = pending.popleft()
                t0 = time.perf_counter()
                results, timing = self._get(ref, batch, alone, job_ref)
                if self.observe is not None and timing is not None:
                    self.observe(dataclasses.replace(timing, submit=submit,
                                                     wait=time.perf_counter() - t0))
                yield from chunker.saw(results)
        finally:
            if started:
                ray.shutdown()

    def _get(self, ref, batch: list[Episode], alone, job_ref
             ) -> tuple[list[EpisodeResult], TaskTiming | None]:
        ray = self.ray
        died = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                ray.exceptions.RaySystemError)
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as err:   # jobs catch their own: the task itself
            return [_failed(ep, err) for ep in batch], None
        except died:
            results = []
            for ep in batch:               # only the episode that kills its worker fails
                try:
                    results += ray.get(alone.remote(job_ref, [ep]))[0]
                except ray.exceptions.RayTaskError as err:
                    results.append(_failed(ep, err))
                except died:
                    results.append(_died(ep))
            return results, None


def _failed(ep: Episode, err: BaseException) -> EpisodeResult:
    cause = getattr(err, "cause", None) or err
    first = str(cause).strip().splitlines()[-1] if str(cause).strip() else ""
    return EpisodeResult(ep.index, ep.label, "failed",
                         error=f"the Ray task failed: {type(cause).__name__}: {first}",
                         error_type=type(cause))
