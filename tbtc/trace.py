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

import csv
import json
import math
import os
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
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
                     "pass --allow-out-of-bounds to accept it")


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
    2 x pass --allow-out-of-bounds to accept it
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


# --------------------------------------------------------------------- readers
def _open_error(path: Path, exc: OSError) -> TraceError:
    return TraceError(f"cannot read the trace: {exc.strerror or exc}", file=str(path))


def _header(row: list[str], source: str) -> list[str]:
    names = [c.strip() for c in row]
    for k, name in enumerate(names):
        if not name:
            raise TraceError(f"header cell {k + 1} is empty", file=source, row=1,
                             hint="the first line names the columns, e.g. t,x,y")
        if name in names[:k]:
            raise TraceError("appears twice in the header", file=source, row=1, column=name)
    return names


def _read_csv_fast(path: Path, names: list[str]) -> dict[str, np.ndarray] | None:
    """The whole file through numpy's C parser, or None when a cell needs a closer look."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64,
                              comments=None, ndmin=2, encoding="utf-8-sig")
    except (ValueError, OSError):
        return None
    if data.shape[0] and data.shape[1] != len(names):
        return None
    data = data.reshape(-1, len(names))
    return {name: data[:, k] for k, name in enumerate(names)}


def _read_csv(path: Path, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            head = next((r for r in reader if r), None)
            if head is None:
                raise TraceError("the file is empty; a CSV trace starts with a header of "
                                 "column names", file=source, hint="e.g. t,x,y")
            names = _header(head, source)
            fast = _read_csv_fast(path, names)
            if fast is not None:
                try:
                    return validate(fast, signals, source, allow, lambda i: i + 2)
                except TraceError:
                    pass        # re-read slowly to name the exact line
            lines, rows = [], []
            for row in reader:
                if not row:
                    continue
                if len(row) != len(names):
                    raise TraceError(f"has {len(row)} cells but the header has {len(names)} "
                                     "columns", file=source, row=reader.line_num)
                lines.append(reader.line_num)
                rows.append(row)
    except OSError as exc:
        raise _open_error(path, exc) from None
    except UnicodeDecodeError:
        raise TraceError("is not a text file (expected UTF-8 CSV)", file=source) from None
    cells = dict(zip(names, map(list, zip(*rows)))) if rows else {n: [] for n in names}
    return validate(cells, signals, source, allow, lambda i: lines[i])


def _json_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise _open_error(path, exc) from None
    except UnicodeDecodeError:
        raise TraceError("is not a UTF-8 text file", file=str(path)) from None


def _decode(text: str, source: str, line: int = 1) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise TraceError(f"not valid JSON: {exc.msg} (line {line + exc.lineno - 1}, "
                         f"column {exc.colno})", file=source, row=line + exc.lineno - 1) from None


def _objects_to_columns(objects: Sequence[Any], rows: Sequence[int], source: str,
                        signals: Sequence[ir.SignalDecl]) -> dict[str, list[Any]]:
    """Rows of ``{name: value}`` as columns; a declared signal absent from a row is an error.

    No rows at all is the empty trace, whatever the signals.
    """
    if not objects:
        return {decl.name: [] for decl in signals}
    names: dict[str, None] = {}
    for obj, row in zip(objects, rows):
        if not isinstance(obj, dict):
            raise TraceError(f"expected an object {{name: value}}, got {type(obj).__name__}",
                             file=source, row=row)
        names.update(dict.fromkeys(obj))
    for decl in signals:
        for k, (obj, row) in enumerate(zip(objects, rows)):
            if decl.name not in obj:
                raise TraceError(f"has no value (sample {k})", file=source, row=row,
                                 column=decl.name)
    return {n: [obj.get(n) for obj in objects] for n in names}


def _read_json(path: Path, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    data = _decode(_json_text(path), source)
    if isinstance(data, dict):
        for name, values in data.items():
            if not isinstance(values, list):
                raise TraceError(f"expected a list of numbers, got {type(values).__name__}",
                                 file=source, column=name)
        return validate(data, signals, source, allow)
    if isinstance(data, list):
        rows = list(range(1, len(data) + 1))
        return validate(_objects_to_columns(data, rows, source, signals), signals, source, allow)
    raise TraceError("expected an object of lists or a list of objects", file=source)


def _read_jsonl(path: Path, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    objects, lines = [], []
    for number, line in enumerate(_json_text(path).splitlines(), start=1):
        if line.strip():
            objects.append(_decode(line, source, number))
            lines.append(number)
    columns = _objects_to_columns(objects, lines, source, signals)
    return validate(columns, signals, source, allow, lambda i: lines[i])


def _read_npz(path: Path, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    try:
        with open(path, "rb") as f:
            if f.read(2) != b"PK":
                raise TraceError("is not an NPZ archive (a zip of one .npy array per signal)",
                                 file=source, hint="numpy.savez(path, x=..., y=...) writes one")
        with np.load(path, allow_pickle=False) as archive:
            columns = {name: archive[name] for name in archive.files}
    except OSError as exc:
        raise _open_error(path, exc) from None
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise TraceError(f"cannot read the NPZ archive: {exc}", file=source) from None
    return validate(columns, signals, source, allow)


_READERS: dict[str, Callable[[Path, Sequence[ir.SignalDecl], bool], Trace]] = {
    ".csv": _read_csv, ".npz": _read_npz, ".json": _read_json,
    ".jsonl": _read_jsonl, ".ndjson": _read_jsonl,
}


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _READERS:
        raise TraceError(f"unknown trace format {suffix or '(no suffix)'!r}; supported: "
                         f"{', '.join(SUFFIXES)}", file=str(path))
    return suffix


def load_trace(path: str | os.PathLike[str], signals: Sequence[ir.SignalDecl],
               allow_out_of_bounds: bool = False) -> Trace:
    """Read and validate a trace file; the format is given by its suffix (:data:`SUFFIXES`).

    >>> load_trace("missing.csv", [])
    Traceback (most recent call last):
    ...
    tbtc.errors.TraceError: missing.csv: cannot read the trace: No such file or directory
    """
    p = Path(path)
    return _READERS[_format(p)](p, signals, allow_out_of_bounds)


# --------------------------------------------------------------------- writers
def _write_csv(f: Any, cols: dict[str, np.ndarray]) -> None:
    text = [",".join(cols)]
    strings = [list(map(repr, c.tolist())) for c in cols.values()]
    text += [",".join(row) for row in zip(*strings)]
    f.write(("\n".join(text) + "\n").encode())


def _write_json(f: Any, cols: dict[str, np.ndarray]) -> None:
    f.write(json.dumps({n: c.tolist() for n, c in cols.items()}).encode())


def _write_jsonl(f: Any, cols: dict[str, np.ndarray]) -> None:
    lists = [c.tolist() for c in cols.values()]
    lines = (json.dumps(dict(zip(cols, row))) + "\n" for row in zip(*lists))
    f.write("".join(lines).encode())


_WRITERS: dict[str, Callable[[Any, dict[str, np.ndarray]], None]] = {
    ".csv": _write_csv, ".npz": lambda f, cols: np.savez(f, **cols), ".json": _write_json,
    ".jsonl": _write_jsonl, ".ndjson": _write_jsonl,
}


def write_trace(trace: Mapping[str, Any], path: str | os.PathLike[str],
                like: Mapping[str, Any] | None = None) -> None:
    """Write ``trace`` in the format of ``path``'s suffix, atomically (temp file + rename).

    With ``like`` (e.g. the original of a repaired trace), its columns come first
    in its order, and those that ``trace`` lacks (such as a ``t`` column) are
    copied from it; it must have the same length.
    """
    p = Path(path)
    writer = _WRITERS[_format(p)]
    cols = {n: np.asarray(c, dtype=np.float64) for n, c in trace.items()}
    if like is not None:
        cols = {n: cols[n] if n in cols else np.asarray(like[n], dtype=np.float64)
                for n in [*like, *(n for n in cols if n not in like)]}
    _common_length(cols, str(p), _position)
    tmp = None
    try:
        with tempfile.NamedTemporaryFile(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp",
                                         delete=False) as f:
            tmp = f.name
            writer(f, cols)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        raise TraceError(f"cannot write the trace: {exc.strerror or exc}", file=str(p)) from None
