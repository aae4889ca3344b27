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
import math
from typing import IO, Iterator, Sequence

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.samples import SampleReader, json_values
from tbtc.trace_data import TIME_COLUMNS

__all__ = ["read_rows", "read_timed_rows", "FORMATS", "MAX_LINE"]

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
              source: str = "<stdin>", allow_out_of_bounds: bool = False
              ) -> Iterator[tuple[int, dict[str, float]]]:
    """Yield ``(row, {signal: value})`` per data row; ``row`` is the line number in the input."""
    for row, sample, _ in read_timed_rows(stream, fmt, signals, source, allow_out_of_bounds):
        yield row, sample


def read_timed_rows(stream: IO[str], fmt: str, signals: Sequence[ir.SignalDecl],
                    source: str = "<stdin>", allow_out_of_bounds: bool = False
                    ) -> Iterator[tuple[int, dict[str, float], float | None]]:
    """:func:`read_rows` with each row's time: its ``t`` or ``time`` column (CSV) or key
    (JSON lines) when that is not a signal's name, else ``None``."""
    reader = SampleReader(signals, allow_out_of_bounds)
    if fmt == "csv":
        yield from _csv_rows(stream, signals, source, reader)
    elif fmt == "jsonl":
        yield from _jsonl_rows(stream, signals, source, reader)
    else:  # pragma: no cover - argparse restricts the choices
        raise TraceError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}", source)


def _time_key(keys, signals) -> str | None:
    names = {d.name for d in signals}
    return next((c for c in TIME_COLUMNS if c in keys and c not in names), None)


def _time(value, source: str, row: int, column: str) -> float:
    try:
        t = float(value)
    except (TypeError, ValueError):
        t = math.nan
    if isinstance(value, bool) or not math.isfinite(t):
        raise TraceError(f"the time {value!r} is not a finite number", source, row, column)
    return t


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


def _csv_rows(stream, signals, source, reader):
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
    clock = _time_key(index, signals)
    tj = None if clock is None else index[clock]
    for k, (row, line) in enumerate(_numbered(lines, header_line + 1)):
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise TraceError(f"has {len(cells)} cells but the header has {len(header)}",
                             source, row)
        vals = reader.values([cells[j] for j in where], k, source, row)
        t = None if tj is None else _time(cells[tj].strip(), source, row, clock)
        yield row, dict(zip(names, vals)), t


def _numbered(lines: Iterator[str], first: int) -> Iterator[tuple[int, str]]:
    for row, line in enumerate(lines, first):
        if line.strip():
            yield row, line


def _jsonl_rows(stream, signals, source, reader):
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
        sample = dict(zip(names, reader.values(obj, k, source, row)))
        clock = _time_key(obj, signals)
        yield row, sample, None if clock is None else _time(obj[clock], source, row, clock)
