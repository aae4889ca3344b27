"""Reading and writing trace files (LANGUAGE.md §7); :mod:`tbtc.trace` re-exports the API.

See :mod:`tbtc.trace` for the row and sample numbering used in messages.
"""
from __future__ import annotations

import csv
import json
import os
import warnings
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.fileio import atomic_path
from tbtc.trace import SUFFIXES, Trace, _common_length, _position, validate

__all__ = ["load_trace", "write_trace"]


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
    if p.is_dir():
        raise TraceError("is a folder, not a trace file", file=str(p),
                         hint=f"pass one file ({', '.join(SUFFIXES)})")
    return _READERS[_format(p)](p, signals, allow_out_of_bounds)


# --------------------------------------------------------------------- writers
def _cell_texts(c: np.ndarray) -> list[str]:
    """Whole-number columns (cells, bools, time) as integers; others exactly, as repr does."""
    if c.size and np.all(np.isfinite(c)) and np.all(c == np.round(c)) and np.all(np.abs(c) < 2**53):
        return [str(int(v)) for v in c.tolist()]
    return list(map(repr, (c + 0.0).tolist()))        # + 0.0 writes -0.0 as 0.0


def _write_csv(f: Any, cols: dict[str, np.ndarray]) -> None:
    text = [",".join(cols)]
    strings = [_cell_texts(c) for c in cols.values()]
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
                like: Mapping[str, Any] | None = None, fmt: str | None = None) -> None:
    """Write ``trace`` in the format of ``path``'s suffix, atomically (:mod:`tbtc.fileio`).

    ``fmt`` (a suffix such as ``".csv"``) overrides the format that the suffix gives.
    With ``like`` (e.g. the original of a repaired trace), its columns come first
    in its order, and those that ``trace`` lacks (such as a ``t`` column) are
    copied from it; it must have the same length.
    """
    p = Path(path)
    writer = _WRITERS[_format(Path(f"x{fmt}") if fmt else p)]
    cols = {n: np.asarray(c, dtype=np.float64) for n, c in trace.items()}
    if like is not None:
        cols = {n: cols[n] if n in cols else np.asarray(like[n], dtype=np.float64)
                for n in [*like, *(n for n in cols if n not in like)]}
    _common_length(cols, str(p), _position)
    with atomic_path(p) as tmp, open(tmp, "wb") as f:
        writer(f, cols)
