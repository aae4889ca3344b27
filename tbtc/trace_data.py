"""A trace as data: named float64 columns of equal length, and their validation against the
spec's signals (:mod:`tbtc.trace` is the public module; the files are :mod:`tbtc.trace_io`'s).
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.sample_rules import SampleError, column_values
from tbtc.samples import check_columns, trace_error

__all__ = ["check_period", "Trace", "validate", "validated_columns", "split_indexed", "SUFFIXES"]

SUFFIXES = (".csv", ".npz", ".json", ".jsonl", ".ndjson")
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
        arrays = {n: _convert(n, c, source, _position) for n, c in columns.items()}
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
def _convert(name: str, values: Any, source: str | None, row_of: RowOf) -> np.ndarray:
    """An undeclared column as float64 (any float, NaN included: it is not checked)."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.ndim != 1:
        try:
            return column_values(values, (name, "real", None, None), True)
        except SampleError as err:
            row = row_of(err.index) if err.index is not None else None
            raise trace_error(err, source, row) from None
    return arr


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


def split_indexed(columns: Mapping[str, Any], signals: Sequence[ir.SignalDecl],
                  source: str | None = None) -> Mapping[str, Any]:
    """``columns`` with every 2-D array ``hx`` of shape (n, K) of a ``signal hx[K]`` split
    into the columns ``hx[0]`` … ``hx[K-1]`` (LANGUAGE.md §10); columns already named
    ``hx[k]`` (CSV headers as written) are kept as they are.

    >>> hx = [ir.SignalDecl(f"hx[{k}]", ir.SigType.REAL) for k in range(2)]
    >>> sorted(split_indexed({"hx": [[1, 2], [3, 4]]}, hx))
    ['hx', 'hx[0]', 'hx[1]']
    """
    sizes: dict[str, int] = {}
    missing: dict[str, str] = {}
    for decl in signals:
        base = ir.indexed_base(decl.name)
        if base is not None:
            sizes[base] = sizes.get(base, 0) + 1
            if decl.name not in columns:
                missing.setdefault(base, decl.name)
    if not missing:
        return columns
    out = dict(columns)
    for base, first in missing.items():
        k = sizes[base]
        if base not in columns:
            have = ", ".join(map(repr, columns)) or "none"
            raise TraceError(f"no column for signal {first!r}, and no array {base!r} of shape "
                             f"(n, {k}); the trace's columns are: {have}", file=source,
                             column=first, hint=f"give the columns {base}[0] ... "
                             f"{base}[{k - 1}] or one 2-D array {base}")
        try:
            arr = np.asarray(columns[base], dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.ndim != 2 or arr.shape[1] != k:
            shape = "not a 2-D array of numbers" if arr is None else f"shape {arr.shape}"
            raise TraceError(f"has {shape}, expected (n, {k}): one column per element of "
                             f"`signal {base}[{k}]`", file=source, column=base,
                             hint=f"give an array of shape (samples, {k}), or the columns "
                             f"{base}[0] ... {base}[{k - 1}]")
        for j in range(k):
            out[ir.element_name(base, j)] = arr[:, j]
    return out


def validate(columns: Mapping[str, Any], signals: Sequence[ir.SignalDecl],
             source: str | None = None, allow_out_of_bounds: bool = False,
             row_of: RowOf = _position) -> Trace:
    """Check in-memory columns (``{name: list or array}``) against declared signals.

    Every declared signal must be a column of finite numbers of its type (bool:
    0/1 or true/false; int: whole numbers) within its bounds, unless
    ``allow_out_of_bounds``; all of one length (the rules of
    :mod:`tbtc.sample_rules`, applied by :func:`tbtc.samples.check_columns`).
    Extra columns are kept when they are numeric and of that length, and
    otherwise dropped.  ``row_of``
    maps a sample index to the row named in errors (default: position + 1).

    >>> x = ir.SignalDecl("x", ir.SigType.REAL, 0.0, 1.0)
    >>> validate({"x": [0.5, 1.0]}, [x]).length
    2
    >>> try:
    ...     validate({"x": [0.5, 2.0]}, [x])
    ... except TraceError as e:
    ...     print(e.row, e.column, e.hint.split(" (")[0])
    2 x pass allow_out_of_bounds=True
    """
    return Trace(*validated_columns(columns, signals, source, allow_out_of_bounds, row_of),
                 source)


def validated_columns(columns: Mapping[str, Any], signals: Sequence[ir.SignalDecl],
                      source: str | None = None, allow_out_of_bounds: bool = False,
                      row_of: RowOf = _position, first: int = 0
                      ) -> tuple[dict[str, np.ndarray], int]:
    """The columns and length of :func:`validate`'s trace, not yet copied into one: a CSV
    file is validated a piece at a time (:mod:`tbtc.trace_csv`), ``first`` being the index
    of the piece's first sample (see :func:`~tbtc.samples.check_columns`)."""
    columns = split_indexed(columns, signals, source)
    declared = check_columns(columns, signals, source, allow_out_of_bounds, row_of, first)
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
    return out, length


TIME_COLUMNS = ("t", "time")


def check_period(trace: Trace, period: float) -> None:
    """A ``t``/``time`` column must step by the spec's period (LANGUAGE.md §11, within 1e-9
    relative), else a :class:`~tbtc.errors.TraceError` naming the first bad row.

    >>> check_period(Trace.from_columns({"t": [0.0, 0.1, 0.2]}), 0.1)
    >>> try:
    ...     check_period(Trace.from_columns({"t": [0.0, 0.1, 0.25]}), 0.1)
    ... except TraceError as e:
    ...     print(e.row, e.column)
    3 t
    """
    for name in TIME_COLUMNS:
        if name not in trace:
            continue
        t = np.asarray(trace[name], dtype=np.float64)
        step = np.diff(t)
        bad = np.flatnonzero(~(np.abs(step - period) <= 1e-9 * period))   # NaN is bad too
        if len(bad):
            k = int(bad[0]) + 1              # the sample that arrives off the period
            first_row = 2 if str(trace.source or "").lower().endswith(".csv") else 1
            raise TraceError(f"{name} goes from {t[k - 1]:g} to {t[k]:g} (a step of "
                             f"{step[k - 1]:g} s), but the spec's period is {period:g} s "
                             f"(sample {k})", file=trace.source, row=k + first_row,
                             column=name, hint="resample the trace at the period, or set "
                             "it with -D period=...")
