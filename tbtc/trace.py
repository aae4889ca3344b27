"""Traces (LANGUAGE.md §7): named float64 columns of equal length, loaders and validation.

Formats, chosen by suffix: ``.csv`` (a header of column names, extra columns
such as ``t``/``time`` are kept but not validated), ``.npz`` (one 1-D array per
column), ``.json`` (an object of lists, or a list of objects) and ``.jsonl`` /
``.ndjson`` (one object per line).  A trace with no rows is allowed: it is the
empty trace of the semantics.

Every problem is a :class:`~tbtc.errors.TraceError` naming the file, the row
and the column.  ``row`` is the row as the user finds it in the file: for CSV
and JSON lines it is the line number (the CSV header is line 1, so the first
sample is row 2); for JSON, NPZ and in-memory columns it is the 1-based
position in the list.  Messages about a value also give its ``sample`` index
(0-based, the time index of the semantics), e.g.
``trace.csv, row 3, column 'x': 'abc' is not a number (sample 1)``.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError

__all__ = ["Trace", "load_trace", "validate", "write_trace", "SUFFIXES"]

SUFFIXES = (".csv", ".npz", ".json", ".jsonl", ".ndjson")
_BOOL_WORDS = {"true": 1.0, "false": 0.0}
RowOf = Callable[[int], int]


def _position(i: int) -> int:
    return i + 1


class Trace(Mapping[str, np.ndarray]):
    """Named, read-only float64 columns of one length: σ = σ_0 … σ_{n-1}.

    A ``Mapping`` from column name to column, so ``len(trace)`` is the number of
    columns; the number of samples is :attr:`length`.

    >>> tr = Trace.from_columns({"x": [1, 2, 3], "t": [0.0, 0.1, 0.2]})
    >>> tr.length, tr.names, float(tr["x"][2])
    (3, ('x', 't'), 3.0)
    """

    __slots__ = ("_columns", "length", "source")

    def __init__(self, columns: Mapping[str, np.ndarray], length: int,
                 source: str | None = None) -> None:
        self._columns: dict[str, np.ndarray] = {}
        for name, col in columns.items():
            col = np.array(col, dtype=np.float64)     # a copy: the caller's array stays writable
            if col.shape != (length,):
                raise TraceError(f"has shape {col.shape}, expected ({length},)",
                                 file=source, column=name)
            col.setflags(write=False)
            self._columns[name] = col
        self.length: int = length
        self.source: str | None = source

    @classmethod
    def from_columns(cls, columns: Mapping[str, Any],
                     spec_signals: Sequence[ir.SignalDecl] | None = None,
                     source: str | None = None,
                     allow_out_of_bounds: bool = False) -> Trace:
        """A trace from ``{name: 1-D array or list}``; validated when ``spec_signals`` is given."""
        if spec_signals is not None:
            return validate(columns, spec_signals, source, allow_out_of_bounds)
        arrays = {n: _convert(n, c, None, source, _position) for n, c in columns.items()}
        return cls(arrays, _common_length(arrays, source, _position), source)

    @property
    def names(self) -> tuple[str, ...]:
        """Column names, in file order."""
        return tuple(self._columns)

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trace):
            return NotImplemented
        return self.length == other.length and self.names == other.names and all(
            np.array_equal(self[n], other[n]) for n in self.names)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        where = f", source={self.source!r}" if self.source else ""
        return f"Trace(length={self.length}, names={list(self.names)}{where})"


# --------------------------------------------------------------------- validation
def _describe(cell: Any) -> str:
    if isinstance(cell, (float, np.floating)):
        return "NaN" if math.isnan(cell) else ("inf" if cell > 0 else "-inf")
    return repr(cell.strip() if isinstance(cell, str) else cell)


def _parse_cell(cell: Any, boolean: bool) -> float:
    """One cell as a float, or a ValueError saying why it is not one."""
    text = cell.strip() if isinstance(cell, str) else cell
    if text is None or text == "":
        raise ValueError("empty cell")
    if boolean and isinstance(text, str) and text.lower() in _BOOL_WORDS:
        return _BOOL_WORDS[text.lower()]
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{text!r} is not a number") from None


def _error(message: str, source: str | None, row_of: RowOf, name: str, i: int,
           hint: str | None = None) -> TraceError:
    return TraceError(f"{message} (sample {i})", file=source, row=row_of(i), column=name,
                      hint=hint)


def _convert(name: str, values: Any, decl: ir.SignalDecl | None, source: str | None,
             row_of: RowOf) -> np.ndarray:
    """Bulk float64 conversion; on failure, find the offending cell to name it."""
    boolean = decl is not None and decl.type is ir.SigType.BOOL
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        cells = list(values)
        out = np.empty(len(cells))
        for i, cell in enumerate(cells):
            try:
                out[i] = _parse_cell(cell, boolean)
            except ValueError as exc:
                hint = "use 0/1 or true/false" if boolean else None
                raise _error(str(exc), source, row_of, name, i, hint) from None
        return out
    if arr.ndim != 1:
        raise TraceError(f"has shape {arr.shape}; expected one value per sample",
                         file=source, column=name)
    return arr


def _check_values(arr: np.ndarray, decl: ir.SignalDecl, values: Any, source: str | None,
                  row_of: RowOf, allow_out_of_bounds: bool) -> None:
    """Finite, of the declared type, within the declared bounds: vectorized, then located."""
    name = decl.name
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        cell = values[i] if isinstance(values, (list, tuple)) else arr[i]
        message = "empty cell" if cell is None else f"{_describe(cell)} is not allowed"
        raise _error(message, source, row_of, name, i, "a trace holds finite numbers")
    kind_checks = {
        ir.SigType.BOOL: (lambda a: (a != 0.0) & (a != 1.0), "is not a bool",
                          "use 0/1 or true/false"),
        ir.SigType.INT: (lambda a: a != np.round(a), "is not an integer",
                         f"signal {name!r} is declared int"),
    }
    if decl.type in kind_checks:
        test, what, hint = kind_checks[decl.type]
        bad = np.flatnonzero(test(arr))
        if bad.size:
            i = int(bad[0])
            raise _error(f"{float(arr[i])!r} {what}", source, row_of, name, i, hint)
    if decl.bounds is None or allow_out_of_bounds or decl.type is ir.SigType.BOOL:
        return
    lo, hi = decl.bounds
    bad = np.flatnonzero((arr < lo) | (arr > hi))
    if bad.size:
        i = int(bad[0])
        raise _error(f"{float(arr[i])!r} is outside the bounds [{lo:g}, {hi:g}] of signal "
                     f"{name!r}", source, row_of, name, i,
                     "pass allow_out_of_bounds=True to accept it")


def _common_length(arrays: Mapping[str, np.ndarray], source: str | None,
                   row_of: RowOf) -> int:
    names = list(arrays)
    if not names:
        return 0
    first = names[0]
    for name in names[1:]:
        if len(arrays[name]) != len(arrays[first]):
            short = min(len(arrays[name]), len(arrays[first]))
            raise TraceError(f"has {len(arrays[name])} samples but column {first!r} has "
                             f"{len(arrays[first])}", file=source, row=row_of(short),
                             column=name, hint="every column needs one value per sample")
    return len(arrays[first])


def validate(columns: Mapping[str, Any], signals: Sequence[ir.SignalDecl],
             source: str | None = None, allow_out_of_bounds: bool = False,
             row_of: RowOf = _position) -> Trace:
    """Check in-memory columns (``{name: list or array}``) against declared signals.

    Every declared signal must be a column of finite numbers of its type (bool:
    0/1 or true/false; int: whole numbers) within its bounds, unless
    ``allow_out_of_bounds``; all of one length.  Extra columns are kept when
    they are numeric and of that length, and otherwise dropped.  ``row_of``
    maps a sample index to the row named in errors (default: position + 1).

    >>> x = ir.SignalDecl("x", ir.SigType.REAL, 0.0, 1.0)
    >>> validate({"x": [0.5, 1.0]}, [x]).length
    2
    >>> try:
    ...     validate({"x": [0.5, 2.0]}, [x])
    ... except TraceError as e:
    ...     print(e.row, e.column, e.hint)
    2 x pass allow_out_of_bounds=True to accept it
    """
    declared: dict[str, np.ndarray] = {}
    for decl in signals:
        if decl.name not in columns:
            have = ", ".join(repr(c) for c in columns) or "none"
            raise TraceError(f"no column for signal {decl.name!r}; the trace's columns are: "
                             f"{have}", file=source, column=decl.name)
        values = columns[decl.name]
        arr = _convert(decl.name, values, decl, source, row_of)
        _check_values(arr, decl, values, source, row_of, allow_out_of_bounds)
        declared[decl.name] = arr
    length = _common_length(declared, source, row_of)
    if not declared:
        length = max((len(v) for v in columns.values()), default=0)
    out: dict[str, np.ndarray] = {}
    for name, values in columns.items():
        if name in declared:
            out[name] = declared[name]
            continue
        try:
            extra = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            continue
        if extra.shape == (length,):
            out[name] = extra
    return Trace(out, length, source)


def __getattr__(name: str):
    """``load_trace`` and ``write_trace`` live in :mod:`tbtc.trace_io`, which needs Trace:
    looked up on first use, so either module may be imported first."""
    if name in ("load_trace", "write_trace"):
        from tbtc import trace_io

        return getattr(trace_io, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
