"""``tbtc eval`` and ``tbtc repair`` over many episodes: a Minari dataset or a folder.

The input is ``minari:ID`` (a local Minari dataset; ``--signals module:function`` names
the signal map) or a folder of trace files; the work runs on ``--engine local`` (``--jobs``
worker processes, the default) or ``--engine ray`` (``--address`` of a cluster, else a
local Ray instance of ``--jobs`` CPUs).  The driver reads one episode at a time, ships
its columns, and writes each result as it returns, in input order, so the output is the
same on every engine and memory stays flat in the number of episodes.  A repaired dataset
(``--out minari:NEW_ID``) appears whole when the run ends, or not at all (Ctrl-C, an
error); repaired files are written one by one, each atomically.  A progress bar goes to
stderr, one line per episode and then a summary table to stdout; the exit status is the
worst of the episodes' (:func:`tbtc.repair_cli.batch_status`).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from array import array
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tbtc.check import read_spec
from tbtc.cli_help import json_number, positive_int, shown, to_flags
from tbtc.data.minari_io import MinariWriter, minari_episodes, open_dataset
from tbtc.data.repair_set import repair_metadata
from tbtc.engine import ENGINES, Episode, EpisodeResult, make_engine, stream
from tbtc.episode_jobs import EvalJob, RepairJob
from tbtc.errors import TbtError, UsageError
from tbtc.exit_status import ExitStatus
from tbtc.file_runner import _Progress, check_tasks
from tbtc.repair_cli import batch_status, trace_files
from tbtc.trace import SUFFIXES, Trace, load_trace, write_trace

__all__ = ["engine_options", "is_many", "minari_only", "run_eval_many", "run_repair_many", "Tally",
           "load_callable"]

MINARI = "minari:"


def engine_options(p: argparse.ArgumentParser, repair: bool) -> None:
    """The options of a run over many episodes (added to ``eval`` and ``repair``)."""
    p.add_argument("--engine", choices=ENGINES, default="local",
                   help="where the episodes of a folder or dataset run: local worker "
                        "processes (--jobs), or ray: a Ray cluster (--address), else a local "
                        "Ray instance of --jobs CPUs (pip install 'tbtc[ray]') "
                        "(default local)")
    p.add_argument("--address", metavar="ADDR",
                   help="the Ray cluster to use, as `ray start --head` prints it")
    if not repair:
        p.add_argument("--jobs", type=positive_int, default=None, metavar="N",
                       help="worker processes for a folder or dataset (default: one per "
                            "CPU)")
        p.add_argument("--out", metavar="minari:NEW_ID",
                       help="for minari:ID, also write a copy of the dataset with each "
                            "episode's robustness and verdict in its metadata")
    p.add_argument("--signals", metavar="MODULE:FUNCTION",
                   help="for minari:ID, the signal map (obs, info, env) -> {signal: value} "
                        "(default: a Dict observation's keys)")
    if repair:
        p.add_argument("--inverse", metavar="MODULE:FUNCTION",
                       help="for --out minari:NEW_ID, (obs, sample) -> obs: writes repaired "
                            "signals back into the observations (without it they are kept "
                            "in infos['tbtc'] only)")
    p.add_argument("--batch", type=positive_int, default=None, metavar="K",
                   help="episodes per task sent to a worker (default: as many as make "
                        "about a second of work, from the episodes so far, fewer for the "
                        "last tasks)")


def is_many(inp: str) -> bool:
    return inp.startswith(MINARI) or Path(inp).is_dir()


def minari_only(args: argparse.Namespace) -> None:
    """--signals and --inverse map a Minari dataset's observations: an error for files."""
    for flag in ("signals", "inverse"):
        if getattr(args, flag, None) is not None:
            raise UsageError(f"--{flag} maps the observations of a minari:ID dataset; the "
                             f"trace files of {args.trace!r} have their signals as columns",
                             None, f"drop --{flag}, or name the columns as the spec's signals")


def load_callable(ref: str | None, what: str):
    """``module:function`` imported (the current folder first on the path), or None."""
    if ref is None:
        return None
    module, colon, name = ref.partition(":")
    if not colon or not module or not name:
        raise UsageError(f"{what} {ref!r} is not MODULE:FUNCTION", None,
                         "e.g. --signals mymaps:grid_signals")
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        obj = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise UsageError(f"{what} {ref!r}: {err}", None,
                         "name an importable module and a function in it") from None
    except Exception as err:       # the user's module failed while it was imported: its bug
        raise UsageError(f"{what} {ref!r}: importing {module} raised {type(err).__name__}: "
                         f"{err}", None, "fix that module; it runs as a Python import "
                         "does, with your permissions") from None
    if not callable(obj):
        raise UsageError(f"{what} {ref!r} is not a function")
    return obj


@dataclass
class Tally:
    """Counts per status, the seconds of each finished episode and the failures: what the
    summary table needs, in memory that grows by 8 bytes an episode."""

    statuses: tuple[str, ...]
    counts: dict[str, int] = field(default_factory=dict)
    seconds: array = field(default_factory=lambda: array("d"))
    results: list[EpisodeResult] = field(default_factory=list)      # the failures

    def add(self, res: EpisodeResult) -> None:
        self.counts[res.status] = self.counts.get(res.status, 0) + 1
        if res.status == "failed":
            self.results.append(res)
        else:
            self.seconds.append(res.seconds)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def table(self) -> str:
        """Counts per status, median and 95th-percentile seconds per episode, failures."""
        t = np.frombuffer(self.seconds, dtype=np.float64) if len(self.seconds) else None
        med = "-" if t is None else f"{np.median(t):.3f} s"
        p95 = "-" if t is None else f"{np.percentile(t, 95):.3f} s"
        lines = [f"{s:<10}{self.counts.get(s, 0):>6}" for s in self.statuses]
        lines.append(f"{'total':<10}{self.total:>6}   median {med}   p95 {p95}")
        if self.results:
            lines.append("failures:")
            lines += [f"  {r.label}: {r.error}" for r in self.results]
        return "\n".join(lines)


def _spec_job(cls, args, params, include, **more):
    text = read_spec(args.spec)
    return cls(text, str(args.spec), dict(params), tuple(include), args.tree,
               args.allow_out_of_bounds, **more)


def _engine(args):
    return make_engine(args.engine, args.jobs or 0, args.address, args.batch)


def _folder(inp: Path, spec, allow: bool, failed: list) -> Iterator[tuple[Episode, object]]:
    for k, f in enumerate(trace_files(inp)):
        try:
            trace = load_trace(f, spec.signals, allow_out_of_bounds=allow)
        except TbtError as err:         # a bad file fails alone, before any worker sees it
            failed.append(EpisodeResult(k, str(f), "failed", error=f"{type(err).__name__}: "
                                        f"{err}", error_type=type(err)))
            continue
        yield Episode(k, str(f), {n: np.asarray(trace[n]) for n in trace}), (f, trace)


def _source(args, spec, failed: list) -> tuple[Iterator[tuple[Episode, object]], int, object]:
    """(episode pairs, how many, the Minari dataset or None)."""
    if args.trace.startswith(MINARI):
        dataset = open_dataset(args.trace[len(MINARI):])
        signals = load_callable(args.signals, "--signals")
        return minari_episodes(dataset, signals), dataset.total_episodes, dataset
    minari_only(args)
    inp = Path(args.trace)
    n = sum(1 for p in inp.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES)
    return _folder(inp, spec, args.allow_out_of_bounds, failed), n, None


def run_eval_many(args, params, include) -> int:
    """``tbtc eval SPEC minari:ID|DIR [--out minari:NEW_ID]``: a line per episode, the table."""
    job = _spec_job(EvalJob, args, params, include)
    spec, _ = job.setup()               # a bad spec: one clear error before any work
    if args.out is not None and not args.trace.startswith(MINARI):
        raise UsageError("tbtc eval --out writes a Minari dataset, for a minari:ID input")
    _check_out(args)
    failed: list[EpisodeResult] = []
    pairs, n, dataset = _source(args, spec, failed)
    tally = Tally(("satisfied", "violated", "failed"))
    bar = _Progress(n, None, True, verb="evaluating")
    results = stream(_engine(args), job, pairs, n)
    if args.out is not None:
        meta = repair_metadata(job.text, {}, tree=args.tree, source_dataset=dataset.spec.
                               dataset_id, spec_file=str(args.spec))
        results = _into_dataset(dataset, args.out[len(MINARI):], meta, None, results)
    for _, _, res in results:
        _eval_line(args, res)
        tally.add(res)
        bar.update(tally.total + len(failed))
    for res in failed:
        _eval_line(args, res)
        tally.add(res)
    print(to_flags(tally.table()))
    if args.out is not None:
        print(f"written to {args.out}")
    status = batch_status(tally)
    if status == ExitStatus.OK and args.check and tally.counts.get("violated"):
        return ExitStatus.NEGATIVE
    return status


def _check_out(args) -> None:
    out = getattr(args, "out", None)
    if out is None:
        return
    if args.trace.startswith(MINARI) != out.startswith(MINARI):
        raise UsageError("a Minari dataset is written into a new one, a folder into a folder",
                         None, "e.g. --out minari:mylab/repaired-v0, or --out DIR")


def _into_dataset(dataset, new_id: str, meta: dict, inverse, results, chunk: int = 64):
    """Pass ``results`` through, writing each episode into the new dataset ``new_id``;
    the dataset is renamed into place when ``results`` is exhausted."""
    with MinariWriter(dataset, new_id, meta, inverse) as out:
        block = []
        for raw, ep, res in results:
            block.append((raw, res, ep.columns))
            if len(block) >= chunk:
                out.add(block)
                block = []
            yield raw, ep, res
        if block:
            out.add(block)
        out.close()


def _eval_line(args, res: EpisodeResult) -> None:
    if args.json:
        obj = {"episode": res.label, "status": res.status}
        if res.status != "failed":
            rho = res.robustness_before
            obj.update(robustness=json_number(rho),
                       satisfied=res.status == "satisfied")
        else:
            obj["error"] = res.error
        print(json.dumps(obj, allow_nan=False))
    elif res.status == "failed":
        print(f"{res.label}: failed: {to_flags(res.error or '')}")
    else:
        print(f"{res.label}: robustness {shown(res.robustness_before)} ({res.status})")


def run_repair_many(args, params, include, options) -> int:
    """``tbtc repair SPEC minari:ID|DIR --out minari:NEW_ID|OUT``."""
    job = _spec_job(RepairJob, args, params, include, model=args.model, options=options)
    spec, _ = job.setup()
    _check_out(args)
    failed: list[EpisodeResult] = []
    pairs, n, dataset = _source(args, spec, failed)
    tally = Tally(("repaired", "unchanged", "failed"))
    bar = _Progress(n, None, True)
    results = stream(_engine(args), job, pairs, n)
    try:
        if dataset is not None:
            inverse = load_callable(args.inverse, "--inverse")
            meta = repair_metadata(job.text, options, tree=args.tree, model=args.model,
                                   source_dataset=dataset.spec.dataset_id,
                                   spec_file=str(args.spec))
            for _, _, res in _into_dataset(dataset, args.out[len(MINARI):], meta, inverse,
                                           results):
                tally.add(res)
                bar.update(tally.total)
        else:
            _repair_folder(args, results, tally, failed, bar)
    except KeyboardInterrupt:
        print(to_flags(tally.table()))
        print(f"tbtc: interrupted after {tally.total} of {n} episodes"
              + ("; no dataset was written" if dataset is not None else ""), file=sys.stderr)
        return ExitStatus.INTERRUPTED
    print(to_flags(tally.table()))
    if dataset is not None:
        print(f"written to {args.out}")
    return batch_status(tally)


def _repair_folder(args, results, tally: Tally, failed, bar) -> None:
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} must be a folder when repairing the folder "
                         f"{args.trace}")
    files = sorted(p for p in Path(args.trace).iterdir() if p.is_file()
                   and p.suffix.lower() in SUFFIXES)
    check_tasks([(f, out / f.name) for f in files])
    out.mkdir(parents=True, exist_ok=True)
    for (path, original), _, res in results:
        if res.status != "failed":
            trace = Trace.from_columns(res.columns) if res.columns is not None else original
            try:
                write_trace(trace, out / path.name, like=original, fmt=path.suffix.lower())
            except TbtError as err:
                res = EpisodeResult(res.index, res.label, "failed", res.seconds,
                                    error=str(err), error_type=type(err))
        tally.add(res)
        bar.update(tally.total + len(failed))
    for res in failed:
        tally.add(res)
