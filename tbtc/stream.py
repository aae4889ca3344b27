"""Rows of a live trace, read as they arrive (``tbtc monitor``): CSV with a header, or JSON lines.

Each row is parsed and checked on its own (the rules of :mod:`tbtc.sample_rules`,
the same as for trace files) so that a bad row stops the stream with its row
number, after every earlier row has been answered.  A line longer than
:data:`MAX_LINE` characters is an error, so an input without newlines
(``/dev/zero``) cannot fill the memory.
"""
from __future__ import annotations

import csv
import json
from typing import IO, Iterator, Sequence

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.samples import SampleReader, json_values
from tbtc.trace_data import TIME_COLUMNS

__all__ = ["read_rows", "FORMATS", "MAX_LINE"]

FORMATS = ("csv", "jsonl")
MAX_LINE = 1 << 20


def _lines(stream: IO[str], source: str) -> Iterator[str]:
    # readline, not iteration: a pipe's lines are answered as soon as each one arrives
    row = 0
    while True:
        row += 1
        try:
            line = stream.readline(MAX_LINE + 1)
        except UnicodeDecodeError:
            raise TraceError("is not UTF-8 text", source, row,
                             hint="send UTF-8 text: a CSV header and rows, or JSON lines") \
                from None
        if not line:
            return
        if len(line) > MAX_LINE:
            raise TraceError(f"is longer than {MAX_LINE} characters", source, row,
                             hint="one sample per line")
        yield line


def read_rows(stream: IO[str], fmt: str, signals: Sequence[ir.SignalDecl],
              source: str = "<stdin>", allow_out_of_bounds: bool = False,
              period: float | None = None) -> Iterator[tuple[int, dict[str, float]]]:
    """Yield ``(row, {signal: value})`` per data row; ``row`` is the line number in the input.
    With the spec's ``period``, a ``t``/``time`` column must step by it (LANGUAGE.md §11)."""
    reader = SampleReader(signals, allow_out_of_bounds)
    clock = _Clock(period, source)
    if fmt == "csv":
        yield from _csv_rows(stream, signals, source, reader, clock)
    elif fmt == "jsonl":
        yield from _jsonl_rows(stream, signals, source, reader, clock)
    else:  # pragma: no cover - argparse restricts the choices
        raise TraceError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}", source)


def _header(line: str, source: str, row: int) -> list[str]:
    header = [h.strip() for h in next(csv.reader([line.lstrip("\ufeff")]))]
    seen: set[str] = set()
    for k, name in enumerate(header):
        if not name:
            raise TraceError(f"header cell {k + 1} is empty", source, row,
                             hint="the first line names the columns, e.g. t,x,y")
        if name in seen:
            raise TraceError("appears twice in the header", source, row, name,
                             hint="give every column its own name")
        seen.add(name)
    return header


class _Clock:
    """The rule of :func:`tbtc.trace_data.check_period`, one row at a time."""

    def __init__(self, period: float | None, source: str) -> None:
        self.period, self.source, self.last = period, source, {}

    def tick(self, times: dict[str, object], k: int, row: int) -> None:
        if self.period is None:
            return
        for name, cell in times.items():
            try:
                t = float(cell)                       # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise TraceError(f"{str(cell)[:40]!r} is not a number (sample {k})",
                                 self.source, row, name) from None
            prev = self.last.get(name)
            self.last[name] = t
            if prev is not None and not abs(t - prev - self.period) <= 1e-9 * self.period:
                raise TraceError(f"{name} goes from {prev:g} to {t:g} (a step of "
                                 f"{t - prev:g} s), but the spec's period is {self.period:g} s "
                                 f"(sample {k})", self.source, row, name,
                                 hint="resample the trace at the period, or set it with "
                                 "-D period=...")


def _csv_rows(stream, signals, source, reader, clock):
    lines = _lines(stream, source)
    header_line = 0
    header: list[str] | None = None
    for header_line, line in enumerate(lines, 1):
        if line.strip():
            header = _header(line, source, header_line)
            break
    if header is None:
        return
    index = {name: k for k, name in enumerate(header)}
    missing = [d.name for d in signals if d.name not in index]
    if missing:
        raise TraceError(f"no column for signal{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(map(repr, missing))}; the header has: "
                         f"{', '.join(map(repr, header))}", source, header_line)
    where = [index[d.name] for d in signals]
    names = [d.name for d in signals]
    times = [(n, index[n]) for n in TIME_COLUMNS if n in index]
    for k, (row, line) in enumerate(_numbered(lines, header_line + 1)):
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise TraceError(f"has {len(cells)} cells but the header has {len(header)}",
                             source, row)
        vals = reader.values([cells[j] for j in where], k, source, row)
        clock.tick({n: cells[j] for n, j in times}, k, row)
        yield row, dict(zip(names, vals))


def _numbered(lines: Iterator[str], first: int) -> Iterator[tuple[int, str]]:
    for row, line in enumerate(lines, first):
        if line.strip():
            yield row, line


def _jsonl_rows(stream, signals, source, reader, clock):
    names = [d.name for d in signals]
    for k, (row, line) in enumerate(_numbered(_lines(stream, source), 1)):
        try:
            obj = json_values(line.lstrip("\ufeff") if k == 0 else line)
        except json.JSONDecodeError as err:
            raise TraceError(f"not valid JSON: {err.msg} (column {err.colno})", source, row) \
                from None
        except RecursionError:
            raise TraceError("its JSON is nested too deeply", source, row,
                             hint="each line is one object {signal: value}") from None
        if not isinstance(obj, dict):
            raise TraceError("each line must be a JSON object of signal values", source, row)
        vals = reader.values(obj, k, source, row)
        clock.tick({n: obj[n] for n in TIME_COLUMNS if n in obj}, k, row)
        yield row, dict(zip(names, vals))
