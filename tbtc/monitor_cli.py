"""``tbtc monitor``: one answer per row of a live trace, as each row arrives.

Output (``--output-format``): CSV with a header line (``k,rho``; ``k,t,rho`` when the rows
carry a time; ``,verdict,lo,hi`` with ``--verdict``), or JSON lines, one object per row
``{"k", "t", "rho", "verdict", "interval": [lo, hi]}`` (infinities as "inf"/"-inf").
``k`` is the index of the sample the row is; with ``--on-gap hold`` a row after a gap
comes after its held samples, so k skips them (JSON: ``"held": n``).  ``--summary`` ends
the stream with the final verdict, the first sample whose verdict is "violated" and the
lowest ρ seen: on stderr after CSV, as a last object ``{"summary": {...}}`` in JSON.

``--checkpoint FILE --every N`` saves the monitor (:meth:`tbtc.online.Monitor.state`, an
``.npz``) atomically every N samples and at the end of the stream, and resumes from FILE
when it exists: the rows then go on from where the saved monitor stopped.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from tbtc.api import monitor as make_monitor
from tbtc.cli_help import json_number, positive_int, shown
from tbtc.errors import TraceError
from tbtc.online.checkpoint import load_checkpoint, save_checkpoint
from tbtc.online.clock import GAP_RULES
from tbtc.stream import FORMATS, read_timed_rows

__all__ = ["monitor_options", "run_monitor"]


def monitor_options(m: argparse.ArgumentParser) -> None:
    m.add_argument("trace", metavar="TRACE", nargs="?", default="-",
                   help="CSV or JSON lines file, or - for standard input (default)")
    m.add_argument("--format", choices=FORMATS,
                   help="input format (default: jsonl for .jsonl/.ndjson files, else csv)")
    m.add_argument("--output-format", choices=FORMATS, default="csv",
                   help="csv (default: a header line, then k,ρ per row) or jsonl (one object "
                        "per row: k, t, rho, verdict, interval)")
    m.add_argument("--verdict", action="store_true",
                   help="also print the verdict and the interval [lo, hi] of possible final "
                        "values: k,ρ,verdict,lo,hi")
    m.add_argument("--summary", action="store_true",
                   help="at the end: final verdict, first violated sample, min ρ (stderr after "
                        "CSV, a last {\"summary\": ...} object in JSON lines)")
    m.add_argument("--on-gap", choices=GAP_RULES, default="error",
                   help="a t/time column stepping by more than the spec's period: an error "
                        "(default), or hold: repeat the last sample at each missing instant")
    m.add_argument("--checkpoint", metavar="FILE",
                   help="save the monitor to FILE (.npz, atomically) every --every samples and "
                        "at the end; resume from FILE when it exists")
    m.add_argument("--every", metavar="N", type=positive_int, default=1000,
                   help="samples between checkpoints (default 1000)")
    m.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept values outside the declared signal bounds")


def _time(t: float) -> str:
    """The shortest text that reads back as ``t`` (``17``, not ``17.0``)."""
    return str(int(t)) if t.is_integer() and abs(t) < 1e15 else repr(t)


class _Csv:
    def __init__(self, verdict: bool) -> None:
        self.verdict, self.started = verdict, False

    def row(self, k: int, t: float | None, value: float, mon, held: int) -> None:
        if not self.started:
            self.started = True
            print(",".join(["k"] + (["t"] if t is not None else []) + ["rho"]
                           + (["verdict", "lo", "hi"] if self.verdict else [])))
        if t is None and not self.verdict:          # the common line, spelt out
            print(f"{k},{shown(value)}", flush=True)
            return
        cells = [str(k)] + ([_time(t)] if t is not None else []) + [shown(value)]
        if self.verdict:
            lo, hi = mon.interval()
            cells += [mon.verdict, shown(lo), shown(hi)]
        print(",".join(cells), flush=True)

    def summary(self, s: dict) -> None:
        first = "none" if s["first_violation"] is None else s["first_violation"]
        print(f"summary: {s['samples']} samples, verdict {s['verdict']}, first violated "
              f"sample {first}, min rho {shown(s['min_rho'])}", file=sys.stderr)


class _Jsonl:
    def row(self, k: int, t: float | None, value: float, mon, held: int) -> None:
        lo, hi = mon.interval()
        obj = {"k": k, "t": t, "rho": json_number(value), "verdict": mon.verdict,
               "interval": [json_number(lo), json_number(hi)]}
        if held:
            obj["held"] = held
        print(json.dumps(obj, allow_nan=False), flush=True)

    def summary(self, s: dict) -> None:
        print(json.dumps({"summary": dict(s, min_rho=json_number(s["min_rho"]))}, allow_nan=False),
              flush=True)


def run_monitor(spec, args, source: str, stream) -> int:
    options = dict(allow_out_of_bounds=args.allow_out_of_bounds, on_gap=args.on_gap,
                   keep_samples=False)
    first, low, resumed = None, math.inf, None
    saved = None if args.checkpoint is None else \
        load_checkpoint(spec, args.checkpoint, args.tree, **options)
    if saved is None:
        mon = make_monitor(spec, args.tree, **options)
    else:
        mon, extra = saved
        resumed = mon.time
        if extra.get("first_violation", -1) >= 0:
            first = int(extra["first_violation"])
        low = extra.get("min_rho", math.inf)
    fmt = args.format or ("jsonl" if source.endswith((".jsonl", ".ndjson")) else "csv")
    out = _Jsonl() if args.output_format == "jsonl" else _Csv(args.verdict)
    rows = since = 0
    track = args.summary or args.checkpoint is not None    # a resumed run may want it
    with stream:
        for rows, (row, sample, t) in enumerate(read_timed_rows(
                stream, fmt, spec.signals, source, args.allow_out_of_bounds), 1):
            if resumed is not None and t is not None and t <= resumed:
                continue                      # taken before the checkpoint: a replay
            before = mon.length
            try:
                value = mon.update(sample, t=t)
            except TraceError as err:
                if err.row is not None:
                    raise
                where = f"column {err.column!r}: " if err.column is not None else ""
                message = err.message[len(where):] if err.message.startswith(where) \
                    else err.message
                hint = err.hint and err.hint.replace('on_gap="hold"', "--on-gap hold")
                raise TraceError(message, source, row, err.column, hint) from None
            k = mon.length - 1
            since += k + 1 - before
            if track:
                low = min(low, value)
                if first is None and mon.verdict == "violated":
                    first = k
            out.row(k, t, value, mon, k - before)
            if args.checkpoint is not None and since >= args.every:
                _save(mon, args.checkpoint, first, low)
                since = 0
    if rows == 0:
        where = "on stdin" if source == "<stdin>" else f"in {source}"
        raise TraceError(f"no samples {where}", None, hint="send a header line, then one row "
                         "per sample" if fmt == "csv" else "send one JSON object per line")
    if args.checkpoint is not None and since:
        _save(mon, args.checkpoint, first, low)
    if args.summary:
        out.summary({"samples": mon.length, "verdict": mon.verdict, "first_violation": first,
                     "min_rho": low})
    return 0


def _save(mon, path: str, first: int | None, low: float) -> None:
    save_checkpoint(mon, path, {"first_violation": -1 if first is None else first,
                                "min_rho": low})
