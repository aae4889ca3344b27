"""``tbtc repair``: one trace file, or every trace file of a folder in worker processes.

A repaired trace is written in its input's format with the input's columns
(atomically; an input is never overwritten).  A folder gets a progress bar and
a summary table (repaired / unchanged / failed, median and p95 time), and exits with
the worst status of its files (:func:`batch_status`); Ctrl-C prints the files that
finished and exits 130.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from tbtc.api import load
from tbtc.cli_help import to_flags
from tbtc.errors import RepairFailed, TbtError, UsageError
from tbtc.exit_status import ExitStatus, status_of
from tbtc.file_runner import BatchInterrupted, check_tasks, repair_many, write_outcome
from tbtc.fileio import check_output
from tbtc.milp.repair import repair
from tbtc.model_syntax import parse_model
from tbtc.trace import SUFFIXES, load_trace, write_trace

__all__ = ["run_repair", "RepairWork", "batch_status", "repair_options"]


@dataclass(frozen=True)
class _Written:
    """The batch runner's outcome: a repaired trace and how to write it."""

    trace: object
    original: object
    changed: bool
    fmt: str

    def write(self, path: Path) -> None:
        write_trace(self.trace, path, like=self.original, fmt=self.fmt)


@dataclass(frozen=True)
class RepairWork:
    """A picklable job: load the spec once per process, repair one trace file."""

    spec_path: str
    params: Mapping[str, float]
    tree: str | None
    model: str
    options: Mapping[str, object]
    allow_out_of_bounds: bool = False
    include: tuple[str, ...] = ()

    def setup(self):
        cache = _CACHE.get(self)
        if cache is None:
            cache = (load(self.spec_path, dict(self.params), self.include),
                     parse_model(self.model))
            _CACHE[self] = cache
        return cache

    def run(self, path: Path):
        spec, dyn = self.setup()
        trace = load_trace(path, spec.signals, allow_out_of_bounds=self.allow_out_of_bounds)
        return trace, repair(spec, trace, dyn, tree=self.tree, **dict(self.options))

    def __call__(self, path: Path) -> _Written:
        trace, res = self.run(Path(path))
        if not res.ok:
            raise RepairFailed(f"{res.status}: {res.message}".rstrip(": "))
        return _Written(res.trace, trace, res.status == "repaired", Path(path).suffix.lower())

    def __hash__(self) -> int:
        return hash((self.spec_path, self.tree, self.model, tuple(sorted(self.params.items()))))


_CACHE: dict[RepairWork, tuple] = {}


def trace_files(folder: Path) -> list[Path]:
    """The trace files of ``folder``, by name; a :class:`UsageError` when it holds none."""
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES)
    if not files:
        raise UsageError(f"{folder} holds no trace files", None,
                         f"trace files end in {', '.join(SUFFIXES)}")
    return files


def _outputs(inp: Path, out: Path) -> list[tuple[Path, Path]]:
    if inp.is_dir():
        files = trace_files(inp)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} must be a folder when repairing the folder {inp}")
        return [(f, out / f.name) for f in files]
    if not inp.exists():
        raise UsageError(f"{inp}: no such file or folder")
    target = out / inp.name if out.is_dir() else out
    if target.suffix.lower() != inp.suffix.lower():
        raise UsageError(f"--out {out} must keep the input's format ({inp.suffix})", None,
                         f"e.g. --out repaired{inp.suffix}")
    return [(inp, target)]


def run_repair(args, params: Mapping[str, float]) -> int:
    """The subcommand; returns the exit status."""
    inp, out = Path(args.trace), Path(args.out)
    pairs = _outputs(inp, out)
    if not inp.is_dir():
        check_output(pairs[0][1])
    options = repair_options(args)
    work = RepairWork(args.spec, dict(params), args.tree, args.model, options,
                      args.allow_out_of_bounds, tuple(args.include))
    work.setup()                       # bad spec or model: one clear error before any work
    if not inp.is_dir():
        return _one(work, *pairs[0])
    try:
        summary = repair_many(pairs, work, jobs=args.jobs or 0, progress=True)
    except BatchInterrupted as stop:
        print(to_flags(stop.summary.table()))
        print(f"tbtc: interrupted after {stop.summary.total} of {stop.total} files; the "
              "others were not written", file=sys.stderr)
        return ExitStatus.INTERRUPTED
    print(to_flags(summary.table()))
    return batch_status(summary)


def repair_options(args) -> dict[str, object]:
    """The options of :func:`tbtc.milp.repair.repair` that the command line sets."""
    options = {"method": args.method, "metric": args.metric, "solver": args.solver,
               "time_limit": args.time_limit, "free_start": args.free_start}
    if args.margin is not None:
        options["margin"] = args.margin
    return options


_WORST = (ExitStatus.INTERNAL, ExitStatus.BAD_INPUT, ExitStatus.USAGE, ExitStatus.NEGATIVE)


def batch_status(summary) -> ExitStatus:
    """The worst status of a folder's files: a bug, bad input, usage, then no repair."""
    found = set()
    for r in summary.results:
        if r.status != "failed":
            continue
        kind = r.error_type
        if isinstance(kind, type) and issubclass(kind, TbtError):
            found.add(status_of(kind))
        elif kind is MemoryError:
            found.add(ExitStatus.BAD_INPUT)
        else:
            found.add(ExitStatus.INTERNAL)
    return next((s for s in _WORST if s in found), ExitStatus.OK)


def _one(work: RepairWork, inp: Path, out: Path) -> int:
    check_tasks([(inp, out)])
    trace, res = work.run(inp)
    if not res.ok:
        print(f"{inp}: {res.status}; robustness {res.robustness_before:.6g}; "
              f"{res.runtime:.3f} s"
              + (f"; {res.landmarks_tried} landmark(s) tried" if res.landmarks_tried else ""))
    else:
        head = res.describe() if res.status == "repaired" else str(res.status)
        print(f"{inp}: {head}; robustness {res.robustness_before:.6g} -> "
              f"{res.robustness_after:.6g}; cost {res.cost:.6g}; {res.runtime:.3f} s"
              + (f"; {res.landmarks_tried} landmark(s) tried" if res.landmarks_tried else ""))
    if not res.ok:
        print(f"tbtc: error: no repaired trace written: {to_flags(res.message or res.status)}",
              file=sys.stderr)
        return ExitStatus.NEGATIVE
    write_outcome(_Written(res.trace, trace, res.status == "repaired", inp.suffix.lower()),
                  out)
    print(f"written to {out}")
    return ExitStatus.OK
