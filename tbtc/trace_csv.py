"""Reading a CSV trace in bounded memory (LANGUAGE.md §7), for :mod:`tbtc.trace_io`.

The file is read a piece of about :data:`PIECE` bytes at a time (a piece ends after a
newline), and each piece is parsed, checked by the sample rules and copied into one float64
table before the next is read: what a trace costs in memory is its bytes and 8 bytes a cell,
whatever its cells hold, and a bad cell in the last row of a 10⁷-row file is reported
after one pass, not after holding every cell as a Python string.

A piece goes through numpy's C parser; one that it cannot read, or whose values break a
rule, is parsed again in parts of :data:`SMALL` characters, and a part that fails is read
cell by cell (:mod:`csv`, then :func:`tbtc.trace_data.validated_columns`), which names the
exact line and cell, so every message is the one that the cell-by-cell reading of the
whole file gives.  A file with a quote character or a lone carriage return
(where lines and CSV rows may differ) is read cell by cell throughout, :data:`BATCH` rows
at a time.
"""
from __future__ import annotations

import csv
import io
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.trace_data import Trace, validated_columns

__all__ = ["read_csv", "pieces", "refuse_size", "no_samples", "MAX_SAMPLES", "MAX_CELLS",
           "PIECE", "SMALL", "BATCH"]

MAX_SAMPLES = 10_000_000
"""Rows of one trace file (a trace's memory grows by a few hundred bytes a row)."""
MAX_CELLS = 50_000_000
"""Rows times columns of one CSV trace file (8 bytes each once read)."""
PIECE = 1 << 20
"""Bytes of a CSV file parsed at once (more when one line is longer)."""
SMALL = 1 << 14
"""Characters of the part of a piece read cell by cell when numpy's parser cannot read it."""
BATCH = 1 << 16
"""Rows of a CSV file checked at once when it is read cell by cell."""

_BOM = b"\xef\xbb\xbf"
Pieces = Iterator[tuple[int, str]]


def refuse_size(source: str, rows: int, columns: int) -> None:
    """A TraceError, before parsing, when a file holds more than :data:`MAX_SAMPLES` rows or
    :data:`MAX_CELLS` cells."""
    if rows > MAX_SAMPLES or rows * columns > MAX_CELLS:
        raise TraceError(f"has about {rows:,} rows of {columns:,} columns; at most "
                         f"{MAX_SAMPLES:,} rows and {MAX_CELLS:,} cells are read", file=source,
                         hint="split the trace into shorter files (a folder of them is "
                         "evaluated episode by episode), or drop unused columns")


def no_samples(source: str) -> TraceError:
    """The error of a trace file with a header (or keys) but no sample."""
    return TraceError("has no samples", file=source,
                      hint="a trace file needs at least one sample after its header")


def _header(row: list[str], source: str) -> list[str]:
    names = [c.strip() for c in row]
    seen: set[str] = set()
    for k, name in enumerate(names):
        if not name:
            raise TraceError(f"header cell {k + 1} is empty", file=source, row=1,
                             hint="the first line names the columns, e.g. t,x,y")
        if name in seen:
            raise TraceError("appears twice in the header", file=source, row=1, column=name,
                             hint="give every column its own name")
        seen.add(name)
    return names


def pieces(data: bytes, source: str) -> Pieces:
    """``(line number of its first line, text)`` of consecutive pieces of ``data``."""
    pos, line, size = (len(_BOM) if data.startswith(_BOM) else 0), 1, len(data)
    while pos < size:
        cut = pos + PIECE
        end = size if cut >= size else data.find(b"\n", cut - 1) + 1 or size
        try:
            text = data[pos:end].decode("utf-8")
        except UnicodeDecodeError as err:
            at = pos + err.start
            row = data.count(b"\n", 0, at) + 1
            raise TraceError(f"is not UTF-8 text (byte {at} on line {row})", file=source,
                             row=row, hint="save the trace as UTF-8") from None
        yield line, text
        line += text.count("\n")
        pos = end


class _Table:
    """The float64 cells of a trace, filled a piece at a time; a column that is not numeric
    in one piece (an undeclared label column) is dropped, as :func:`validate` drops it."""

    def __init__(self, names: list[str], rows: int) -> None:
        self.names, self.kept, self.length = names, set(names), 0
        self.cells = np.empty((rows, len(names)))     # pages are touched as rows arrive

    def add(self, columns: dict[str, np.ndarray], length: int) -> None:
        for k, name in enumerate(self.names):
            if name in columns and name in self.kept:
                self.cells[self.length:self.length + length, k] = columns[name]
            else:
                self.kept.discard(name)
        self.length += length

    def trace(self, source: str) -> Trace:
        if not self.length:
            raise no_samples(source)
        n = self.length
        return Trace({name: self.cells[:n, k] for k, name in enumerate(self.names)
                      if name in self.kept}, n, source)


def _batches(reader, names: list[str], source: str, base: int
             ) -> Iterator[tuple[dict[str, list[str]], list[int]]]:
    """The rows of ``reader`` as columns of at most :data:`BATCH` cells, with their lines."""
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        for row in reader:
            if not row:
                continue
            if len(row) != len(names):
                raise TraceError(f"has {len(row)} cells but the header has {len(names)} "
                                 "columns", file=source, row=base + reader.line_num)
            rows.append(row)
            lines.append(base + reader.line_num)
            if len(rows) == BATCH:
                yield dict(zip(names, map(list, zip(*rows)))), lines
                rows, lines = [], []
    except csv.Error as err:
        raise TraceError(f"is not valid CSV: {err}", file=source,
                         row=base + reader.line_num) from None
    if rows:
        yield dict(zip(names, map(list, zip(*rows)))), lines


class _Reader:
    def __init__(self, source: str, names: list[str], signals: Sequence[ir.SignalDecl],
                 allow: bool, rows: int) -> None:
        self.source, self.names, self.signals, self.allow = source, names, signals, allow
        self.table = _Table(names, rows)

    def cell_by_cell(self, reader, base: int) -> None:
        for cells, lines in _batches(reader, self.names, self.source, base):
            columns, length = validated_columns(cells, self.signals, self.source, self.allow,
                                                lines.__getitem__, self.table.length)
            self.table.add(columns, length)

    def piece(self, first: int, text: str, whole: bool = True) -> None:
        """One piece without quotes: numpy's parser; else (or when a rule is broken) the
        piece again in :data:`SMALL` parts, and a small part cell by cell (:mod:`csv`)."""
        fast = _parse(text, len(self.names))
        if fast is not None and len(fast):
            try:
                columns, length = validated_columns(
                    dict(zip(self.names, fast.T)), self.signals, self.source, self.allow,
                    lambda i: first + i, self.table.length)
            except TraceError:
                pass                # read again cell by cell: the exact line and message
            else:
                self.table.add(columns, length)
                return
        if fast is not None and not len(fast):
            return                  # blank lines
        if whole and len(text) > SMALL:
            for part_first, part in _parts(first, text):
                self.piece(part_first, part, False)
            return
        self.cell_by_cell(csv.reader(io.StringIO(text, newline="")), first - 1)


def _parts(first: int, text: str) -> Iterator[tuple[int, str]]:
    """``text`` in parts of about :data:`SMALL` characters, each ending after a newline."""
    pos = 0
    while pos < len(text):
        end = text.find("\n", pos + SMALL - 1) + 1 or len(text)
        yield first, text[pos:end]
        first += text.count("\n", pos, end)
        pos = end


def _parse(text: str, width: int) -> np.ndarray | None:
    """The rows of ``text`` through numpy's C parser, or None when a cell needs a closer
    look (blank lines are skipped, as :mod:`csv` skips them)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(io.StringIO(text), delimiter=",", dtype=np.float64,
                              comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape[0] and data.shape[1] != width:
        return None
    return data.reshape(-1, width)


def _first_line(chunks: Pieces, source: str) -> tuple[list[str], Pieces]:
    """The header (the first line that is not blank) and the pieces after it."""
    for line, text in chunks:
        pos = 0
        while pos < len(text):
            end = text.find("\n", pos) + 1 or len(text)
            if text[pos:end].strip("\r\n"):
                try:
                    head = next(csv.reader([text[pos:end]]))
                except csv.Error as err:
                    raise TraceError(f"is not valid CSV: {err}", file=source, row=line) \
                        from None
                return _header(head, source), _chain((line + 1, text[end:]), chunks)
            pos, line = end, line + 1
    raise TraceError("the file is empty; a CSV trace starts with a header of column names",
                     file=source, hint="e.g. t,x,y")


def _chain(first: tuple[int, str], rest: Pieces) -> Pieces:
    yield first
    yield from rest


def read_csv(path: Path, data: bytes, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    """The trace of the CSV file ``path`` whose bytes are ``data``, checked against
    ``signals`` (``allow``: values out of their bounds are kept)."""
    source = str(path)
    lines = data.count(b"\n")
    returns = data.count(b"\r")
    chunks = pieces(data, source)
    if b'"' in data or returns != data.count(b"\r\n"):
        rows = csv.reader(line for _, text in chunks for line in io.StringIO(text, newline=""))
        try:
            head = next((r for r in rows if r), None)
        except csv.Error as err:
            raise TraceError(f"is not valid CSV: {err}", file=source, row=rows.line_num) \
                from None
        if head is None:
            raise TraceError("the file is empty; a CSV trace starts with a header of column "
                             "names", file=source, hint="e.g. t,x,y")
        names = _header(head, source)
        refuse_size(source, lines, len(names))
        reader = _Reader(source, names, signals, allow, lines + returns + 1)
        reader.cell_by_cell(rows, 0)
        return reader.table.trace(source)
    names, chunks = _first_line(chunks, source)
    refuse_size(source, lines, len(names))
    reader = _Reader(source, names, signals, allow, lines + 1)
    for first, text in chunks:
        reader.piece(first, text)
    return reader.table.trace(source)
