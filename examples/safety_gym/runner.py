"""The studies' jobs through tbtc's engines (:mod:`tbtc.engine`): ``--engine local|ray``.

Each job stays its own process, ``python -m <jobs module> JOB.json`` (one torch thread,
MuJoCo and torch state per process; it writes its result file last, its checkpoints as it
goes); what an engine runs is :class:`JobProcess`, which starts that process and waits for
it.  One job is one task (``batch=1``):

- ``local``: :class:`tbtc.engine.LocalEngine`, ``--jobs`` worker processes (1: in this one);
- ``ray``: :class:`tbtc.engine.RayEngine`, Ray tasks of one CPU each, on the cluster at
  ``--address`` (every node needs this repository and ``--out`` at the same paths: a shared
  file system) or on a local Ray instance of ``--jobs`` CPUs.  What the job processes print
  (their progress lines: steps/s, ETA) is forwarded to this terminal (``log_to_driver``,
  Ray's log de-duplication off unless ``RAY_DEDUP_LOGS`` is set: the lines of two runs differ
  only in names and numbers, which it would fold together).

Results come back in the order the jobs were queued; a job that fails (non-zero exit) is
reported and the others go on.  A job process ends when the worker that started it does
(Linux: ``PR_SET_PDEATHSIG``, SIGINT: it writes no result), so stopping the study (Ctrl-C,
a Ray instance shut down) leaves no training behind.
"""
from __future__ import annotations

import ctypes
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from tbtc.engine import ENGINES, Episode, EpisodeResult, LocalEngine, RayEngine, make_engine

__all__ = ["ENGINES", "JobProcess", "engine", "run_jobs", "die_with_parent", "RAY_MISSING",
           "ROOT", "PARENT_ENV"]

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODULE = "examples.safety_gym.jobs"
PARENT_ENV = "TBTC_SG_PARENT_PID"
STOP_SECONDS = 30.0
RAY_MISSING = ("--engine ray needs Ray, which is not installed in this Python ({python}); "
               "requirements/safety_gym.lock pins it (ray==2.61.0, as requirements/lock.txt "
               "does): ./run sg-setup installs it into .venv-sg, or pip install 'ray==2.61.0' "
               "into the environment that runs the study (on a cluster, every node's); then "
               "run the study again with --engine ray")


def job_file(job: Mapping) -> Path:
    """Where the job's JSON goes (next to its result)."""
    return Path(job["result"]).with_suffix(".job.json")


def _environ() -> dict[str, str]:
    return dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONUNBUFFERED="1",
                PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                         os.environ.get("PYTHONPATH")])),
                **{PARENT_ENV: str(os.getpid())})


@dataclass(frozen=True)
class JobProcess:
    """``job(episode)`` for :mod:`tbtc.engine`: the job named ``episode.label`` (``files``:
    name → (jobs module, JOB.json)) as its own process, in the worker that runs the task."""

    files: Mapping[str, tuple[str, str]]

    def __call__(self, ep: Episode) -> EpisodeResult:
        module, path = self.files[ep.label]
        t0, host = time.perf_counter(), socket.gethostname()
        print(f"[{ep.label}] started on {host}", flush=True)
        try:
            proc = subprocess.Popen([sys.executable, "-m", module, path], cwd=ROOT,
                                    env=_environ())
        except OSError as err:
            return EpisodeResult(ep.index, ep.label, "failed", time.perf_counter() - t0,
                                 error=f"cannot start {sys.executable}: {err}",
                                 details=dict(host=host))
        try:
            rc = proc.wait()
        except KeyboardInterrupt:        # this process is the driver (one job at a time)
            _stop(proc)
            raise
        took = time.perf_counter() - t0
        if rc == 0:
            return EpisodeResult(ep.index, ep.label, "ok", took, details=dict(host=host))
        return EpisodeResult(ep.index, ep.label, "failed", took, error=f"exit {rc}",
                             details=dict(host=host, returncode=rc))


def _stop(proc: subprocess.Popen) -> None:
    """SIGINT (the job writes no result), then a kill after :data:`STOP_SECONDS`."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=STOP_SECONDS)
    except subprocess.TimeoutExpired:
        proc.kill()


def die_with_parent() -> None:
    """In a job process started by :class:`JobProcess` (Linux): SIGINT when the process that
    started it dies (a pool worker stopped, a Ray worker killed), and at once when it already
    has."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGINT), 0, 0, 0)          # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:
        raise KeyboardInterrupt


def engine(name: str, jobs: int, address: str | None = None) -> LocalEngine | RayEngine:
    """The engine ``name`` (:data:`ENGINES`) with one job per task."""
    if name == "ray":
        os.environ.setdefault("RAY_DEDUP_LOGS", "0")        # read when ray is imported
        return RayEngine(address, jobs, batch=1, log_to_driver=True)
    return make_engine(name, jobs, address, batch=1)


def where(name: str, jobs: int, address: str | None) -> str:
    """How a stage's jobs run, for the study's log."""
    if name == "ray" and address:
        return f"on the Ray cluster at {address}"
    return f"{jobs} at a time" + (" (Ray)" if name == "ray" else "")


def run_jobs(todo: list[dict], jobs: int, log: Callable[[str], None] = print,
             name: str = "local", address: str | None = None) -> list[str]:
    """Run ``todo`` through the engine ``name``; the names of the failed jobs."""
    for job in todo:
        job_file(job).write_text(json.dumps(job, indent=1) + "\n", encoding="utf-8")
    work = JobProcess({j["name"]: (j.get("module", DEFAULT_MODULE), str(job_file(j)))
                       for j in todo})
    on_term = signal.getsignal(signal.SIGTERM)

    def queued() -> Iterator[Episode]:
        # read once the engine has started: ray.init puts a handler of its own on SIGTERM
        # (a stack dump, then exit); the study's (stop the jobs, keep the results) goes back
        if on_term is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, on_term)
        for i, job in enumerate(todo):
            log(f"  queued {job['name']}")
            yield Episode(i, job["name"], {})

    failed = []
    for res in engine(name, jobs, address).run(work, queued()):
        host = res.details.get("host", "")
        if res.status == "ok":
            log(f"  done  {res.label} in {res.seconds:.0f} s ({host})")
        else:
            failed.append(res.label)
            log(f"  FAILED {res.label} ({res.error}) after {res.seconds:.0f} s"
                + (f" ({host})" if host else ""))
    return failed
