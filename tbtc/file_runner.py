"""Run one function over many files in parallel, each output written whole or not at all.

The application layer's runner, behind ``tbtc repair SPEC DIR --out OUT``: it knows files,
workers and progress, not what the work does (the command passes the repair of one trace).

``repair_many(tasks, work, jobs=N)`` calls ``work(input_path)`` for every (input, output)
pair in a process pool; ``work`` returns an :class:`Outcome` (``changed`` and
``write(path)``), which the worker writes to a temporary file beside the output and renames
over it, so an output is either complete or absent.  One file's failure is recorded and the
others go on; a worker process that dies is retried alone, so only its own file fails.
Progress goes to stderr: updated in place on a terminal, one line per 10 % otherwise.
Ctrl-C (KeyboardInterrupt in this process; the workers ignore SIGINT) stops the workers at
once, removes their temporary files and raises :class:`BatchInterrupted` with the files
that finished.

>>> s = repair_many([], TextOutput, jobs=1, progress=False)
>>> s.total, s.failed
(0, 0)
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol, Sequence, TextIO

import numpy as np

from tbtc.errors import UsageError
from tbtc.fileio import atomic_path, remove_temporaries

_CONTEXT = multiprocessing.get_context("spawn")

__all__ = ["Outcome", "TextOutput", "FileResult", "BatchSummary", "BatchInterrupted",
           "check_tasks", "repair_many", "write_outcome"]

REPAIRED, UNCHANGED, FAILED = "repaired", "unchanged", "failed"


class Outcome(Protocol):
    """What ``work`` returns: whether the trace changed, and how to write it."""

    changed: bool

    def write(self, path: Path) -> None:
        ...


@dataclass(frozen=True)
class TextOutput:
    """An :class:`Outcome` holding the output file's text."""

    text: str
    changed: bool = True

    def write(self, path: Path) -> None:
        Path(path).write_text(self.text)


@dataclass(frozen=True)
class FileResult:
    input: Path
    output: Path
    status: str                  # repaired | unchanged | failed
    seconds: float
    error: str | None = None
    error_type: type[BaseException] | None = None     # the class of the failure, if any


@dataclass
class BatchSummary:
    results: list[FileResult] = field(default_factory=list)

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.results)

    @property
    def total(self) -> int:
        return len(self.results)

    @property
    def repaired(self) -> int:
        return self.count(REPAIRED)

    @property
    def unchanged(self) -> int:
        return self.count(UNCHANGED)

    @property
    def failed(self) -> int:
        return self.count(FAILED)

    def _times(self) -> np.ndarray:
        return np.array([r.seconds for r in self.results if r.status != FAILED])

    @property
    def median_seconds(self) -> float | None:
        t = self._times()
        return float(np.median(t)) if t.size else None

    @property
    def p95_seconds(self) -> float | None:
        t = self._times()
        return float(np.percentile(t, 95)) if t.size else None

    def table(self) -> str:
        """Counts, median and 95th-percentile time per file, then each failure."""
        def secs(v: float | None) -> str:
            return "-" if v is None else f"{v:.3f} s"
        lines = [f"{'repaired':<10}{self.repaired:>6}", f"{'unchanged':<10}{self.unchanged:>6}",
                 f"{'failed':<10}{self.failed:>6}",
                 f"{'total':<10}{self.total:>6}   median {secs(self.median_seconds)}"
                 f"   p95 {secs(self.p95_seconds)}"]
        fails = [r for r in self.results if r.status == FAILED]
        if fails:
            lines.append("failures:")
            lines += [f"  {r.input}: {r.error}" for r in fails]
        return "\n".join(lines)


def write_outcome(outcome: Outcome, path: Path) -> None:
    """``outcome.write`` to a temporary file renamed over ``path`` (:mod:`tbtc.fileio`)."""
    with atomic_path(path) as tmp:
        outcome.write(tmp)


def _run_one(work: Callable[[Path], Outcome], inp: Path, out: Path) -> FileResult:
    t0 = time.perf_counter()
    try:
        outcome = work(inp)
        if not callable(getattr(outcome, "write", None)):
            raise TypeError(f"work returned {type(outcome).__name__}, not an Outcome")
        write_outcome(outcome, out)
        status = REPAIRED if outcome.changed else UNCHANGED
        return FileResult(inp, out, status, time.perf_counter() - t0)
    except Exception as e:                     # one file's failure must not stop the batch
        return FileResult(inp, out, FAILED, time.perf_counter() - t0, f"{type(e).__name__}: {e}",
                          type(e))


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`repair_many`: ``summary`` holds the files that finished (in
    input order), ``total`` how many there were; the others have no output file."""

    def __init__(self, summary: "BatchSummary", total: int) -> None:
        super().__init__(f"interrupted after {summary.total} of {total} files")
        self.summary, self.total = summary, total


class _Progress:
    """``repairing 12/50 [=====>    ] 24%``: in place on a terminal, else a line per 10 %."""

    WIDTH = 20

    def __init__(self, total: int, stream: TextIO | None, enabled: bool,
                 verb: str = "repairing") -> None:
        self.total, self.stream = total, stream if stream is not None else sys.stderr
        self.verb = verb
        self.enabled = enabled and total > 0
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self.decile = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        frac = done / self.total
        filled = int(frac * self.WIDTH)
        bar = "=" * filled + (">" if filled < self.WIDTH else "") + " " * (self.WIDTH - filled - 1)
        text = f"{self.verb} {done}/{self.total} [{bar[:self.WIDTH]}] {int(frac * 100)}%"
        if self.tty:
            self.stream.write("\r" + text + ("\n" if done == self.total else ""))
        elif int(frac * 10) > self.decile:
            self.decile = int(frac * 10)
            self.stream.write(text + "\n")
        self.stream.flush()


def check_tasks(tasks: Sequence[tuple[Path, Path]]) -> list[tuple[Path, Path]]:
    pairs = [(Path(i), Path(o)) for i, o in tasks]
    inputs = {i.resolve() for i, _ in pairs}
    seen: dict[Path, Path] = {}
    for i, o in pairs:
        ro = o.resolve()
        if ro in inputs:
            raise UsageError(f"output {str(o)!r} would overwrite an input", None,
                             "write the outputs to a folder apart from the inputs")
        if ro in seen:
            raise UsageError(f"{str(seen[ro])!r} and {str(i)!r} would both write {str(o)!r}")
        seen[ro] = i
    return pairs


def repair_many(tasks: Sequence[tuple[str | Path, str | Path]],
                work: Callable[[Path], Outcome], jobs: int = 1, progress: bool = True,
                stream: TextIO | None = None) -> BatchSummary:
    """Run ``work`` on every input and write its outcome to the paired output.

    ``jobs`` worker processes (``jobs <= 0``: one per CPU; ``1``: in this process).  ``work``
    must be picklable (a module-level function or class) when ``jobs > 1``.  Raises
    :class:`UsageError` before starting if an output equals an input or two outputs clash.
    Results are in input order.
    """
    pairs = check_tasks(tasks)
    for out in {o.parent for _, o in pairs}:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise UsageError(f"cannot create the folder {str(out)!r}: "
                             f"{err.strerror or type(err).__name__}") from None
    jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
    bar = _Progress(len(pairs), stream, progress)
    results: dict[int, FileResult] = {}
    if jobs > 1 and len(pairs) > 1:
        try:
            pickle.dumps(work)
        except Exception as e:
            raise UsageError(f"work {work!r} cannot be sent to worker processes: {e}", None,
                             "pass a module-level function, or jobs=1") from None
    try:
        _run_all(work, pairs, jobs, results, bar)
    except KeyboardInterrupt:
        for k, (_, o) in enumerate(pairs):
            if k not in results:
                remove_temporaries(o)          # a worker killed while writing leaves one
        raise BatchInterrupted(BatchSummary([results[k] for k in sorted(results)]),
                               len(pairs)) from None
    return BatchSummary([results[k] for k in range(len(pairs))])


def _run_all(work, pairs: list[tuple[Path, Path]], jobs: int,
             results: dict[int, FileResult], bar: _Progress) -> None:
    if jobs == 1 or len(pairs) <= 1:
        for k, (i, o) in enumerate(pairs):
            results[k] = _run_one(work, i, o)
            bar.update(len(results))
        return
    broken = _pool(work, pairs, range(len(pairs)), min(jobs, len(pairs)), results, bar)
    for k in broken:                           # isolate each so a crash fails only its file
        _pool(work, pairs, [k], 1, results, bar)
        if k not in results:
            i, o = pairs[k]
            results[k] = FileResult(i, o, FAILED, 0.0, "worker process died", BrokenProcessPool)
            bar.update(len(results))


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent stops the workers, which must not
    # each print a KeyboardInterrupt traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop(pool: ProcessPoolExecutor) -> None:
    """End the pool's worker processes now: terminate, then kill what does not stop (a
    worker inside a solver's C code does not run Python signal handlers)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())   # no public API in 3.11
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    deadline = time.monotonic() + 1.0
    for p in procs:
        p.join(max(deadline - time.monotonic(), 0.0))
        if p.is_alive():
            p.kill()
            p.join()


def _pool(work, pairs, indices, workers: int, results: dict[int, FileResult],
          bar: _Progress) -> list[int]:
    """Run ``indices`` in a pool; returns those lost to a dead worker process."""
    lost = []
    # spawn, not fork: a solver's thread pool (HiGHS) does not survive a fork of its process
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_CONTEXT,
                               initializer=_ignore_sigint)
    try:
        futures = {pool.submit(_run_one, work, *pairs[k]): k for k in indices}
        for fut in as_completed(futures):
            try:
                results[futures[fut]] = fut.result()
            except BrokenProcessPool:
                lost.append(futures[fut])
                continue
            bar.update(len(results))
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown()
    return sorted(lost)
