"""Rows of a live trace, read as they arrive (``tbtc monitor``): CSV with a header, or JSON lines.

Each row is parsed and checked on its own so that a bad row stops the stream
with its row number, after every earlier row has been answered.
"""
from __future__ import annotations

import csv
import json
import math
from typing import IO, Iterator, Sequence

from tbtc import ir
from tbtc.errors import TraceError

__all__ = ["read_rows", "FORMATS"]

FORMATS = ("csv", "jsonl")
_TRUE, _FALSE = {"1", "true", "1.0"}, {"0", "false", "0.0"}


def _lines(stream: IO[str]) -> Iterator[str]:
    # readline, not iteration: a pipe's lines are answered as soon as each one arrives
    return iter(stream.readline, "")


def _value(cell, decl: ir.SignalDecl, source: str, row: int) -> float:
    if decl.type is ir.SigType.BOOL:
        text = str(cell).strip().lower()
        if isinstance(cell, bool):
            return 1.0 if cell else 0.0
        if text in _TRUE:
            return 1.0
        if text in _FALSE:
            return 0.0
        raise TraceError(f"{cell!r} is not a bool (0, 1, true or false)", source, row, decl.name)
    if isinstance(cell, bool):
        raise TraceError(f"{cell!r} is not a number", source, row, decl.name)
    try:
        v = float(cell)
    except (TypeError, ValueError):
        shown = "an empty cell" if str(cell).strip() == "" or cell is None else repr(cell)
        raise TraceError(f"{shown} is not a number", source, row, decl.name) from None
    if not math.isfinite(v):
        raise TraceError(f"{cell!r} is not a finite number", source, row, decl.name)
    return v


def read_rows(stream: IO[str], fmt: str, signals: Sequence[ir.SignalDecl],
              source: str = "<stdin>") -> Iterator[tuple[int, dict[str, float]]]:
    """Yield ``(row, {signal: value})`` per data row; ``row`` is the line number in the input."""
    if fmt == "csv":
        yield from _csv_rows(stream, signals, source)
    elif fmt == "jsonl":
        yield from _jsonl_rows(stream, signals, source)
    else:  # pragma: no cover - argparse restricts the choices
        raise TraceError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}", source)


def _csv_rows(stream, signals, source):
    lines = _lines(stream)
    header_line = 0
    header: list[str] | None = None
    for header_line, line in enumerate(lines, 1):
        if line.strip():
            header = [h.strip() for h in next(csv.reader([line]))]
            break
    if header is None:
        return
    missing = [d.name for d in signals if d.name not in header]
    if missing:
        raise TraceError(f"no column for signal{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(map(repr, missing))}; the header has: "
                         f"{', '.join(map(repr, header))}", source, header_line)
    where = {d.name: header.index(d.name) for d in signals}
    for row, line in enumerate(lines, header_line + 1):
        if not line.strip():
            continue
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise TraceError(f"has {len(cells)} cells but the header has {len(header)}",
                             source, row)
        yield row, {d.name: _value(cells[where[d.name]], d, source, row) for d in signals}


def _jsonl_rows(stream, signals, source):
    for row, line in enumerate(_lines(stream), 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as err:
            raise TraceError(f"not valid JSON: {err.msg} (column {err.colno})", source, row) \
                from None
        if not isinstance(obj, dict):
            raise TraceError("each line must be a JSON object of signal values", source, row)
        for d in signals:
            if d.name not in obj:
                raise TraceError(f"no value for signal {d.name!r}", source, row, d.name)
        yield row, {d.name: _value(obj[d.name], d, source, row) for d in signals}
