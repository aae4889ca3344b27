"""Reading and writing trace files (LANGUAGE.md §7); :mod:`tbtc.trace` re-exports the API.

See :mod:`tbtc.trace` for the row and sample numbering used in messages.

Hostile files end in a :class:`~tbtc.errors.TraceError`, never a traceback or a
hang: only regular files of at most :data:`MAX_TRACE_BYTES` (1 GiB) are read (a
FIFO or device is refused before a byte is read); JSON nested too deeply, numbers
beyond float64 (``1e999``, or a 5000-digit integer), non-UTF-8 text are located
errors; an NPZ member is read only as a ``.npy`` array of numbers (never
unpickled; structured, object or corrupt members are errors) and the archive may
unpack to at most :data:`MAX_TRACE_BYTES`.  A UTF-8 byte-order mark is accepted.
A trace file with no samples is an error ("has no samples").
"""
from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.files import FileRefused, read_bounded, size_text
from tbtc.samples import json_values
from tbtc.fileio import atomic_path
from tbtc import trace_csv
from tbtc.trace_csv import MAX_CELLS, no_samples, pieces, read_csv, refuse_size
from tbtc.trace_data import SUFFIXES, Trace, _common_length, _position, validate, \
    validated_columns

__all__ = ["load_trace", "write_trace", "MAX_TRACE_BYTES"]


# --------------------------------------------------------------------- readers
MAX_TRACE_BYTES = 1 << 30     # a trace file, and the unpacked arrays of an NPZ archive


def _text(path: Path, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise TraceError(f"is not UTF-8 text (byte {err.start} on line {line})", file=str(path),
                         row=line, hint="save the trace as UTF-8") from None


def _refuse_json(source: str, data: bytes) -> None:
    """A TraceError when a JSON document holds more values than a trace may (a value read
    as a Python object costs about five times a CSV cell)."""
    values = data.count(b",") + 1
    if values > MAX_CELLS // 5:
        raise TraceError(f"holds about {values:,} values; at most {MAX_CELLS // 5:,} are read "
                         "from a JSON trace", file=source, hint="write long traces as CSV or "
                         "NPZ, or split them into shorter files")


def _decode(text: str, source: str, line: int = 1) -> Any:
    try:
        return json_values(text)
    except json.JSONDecodeError as exc:
        raise TraceError(f"not valid JSON: {exc.msg} (line {line + exc.lineno - 1}, "
                         f"column {exc.colno})", file=source, row=line + exc.lineno - 1) from None
    except RecursionError:
        raise TraceError("its JSON is nested too deeply", file=source, row=line,
                         hint="a trace is an object of lists or a list of objects") from None


def _objects_to_columns(objects: Sequence[Any], rows: Sequence[int], source: str,
                        signals: Sequence[ir.SignalDecl], first: int = 0
                        ) -> dict[str, list[Any]]:
    """Rows of ``{name: value}`` as columns; a declared signal absent from a row is an error
    (``first``: the index of the first row's sample)."""
    if not objects:
        raise no_samples(source)
    names: dict[str, None] = {}
    for obj, row in zip(objects, rows):
        if not isinstance(obj, dict):
            raise TraceError(f"expected an object {{name: value}}, got {type(obj).__name__}",
                             file=source, row=row)
        names.update(dict.fromkeys(obj))
    for decl in signals:
        for k, (obj, row) in enumerate(zip(objects, rows)):
            if decl.name not in obj and ir.indexed_base(decl.name) not in obj:
                raise TraceError(f"has no value (sample {first + k})", file=source, row=row,
                                 column=decl.name)
    return {n: [obj.get(n) for obj in objects] for n in names}


def _read_json(path: Path, data: bytes, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    _refuse_json(source, data)
    value = _decode(_text(path, data), source)
    if isinstance(value, dict):
        for name, values in value.items():
            if not isinstance(values, list):
                raise TraceError(f"expected a list of numbers, got {type(values).__name__}",
                                 file=source, column=name)
        if not any(value.values()):
            raise no_samples(source)
        return validate(value, signals, source, allow)
    if isinstance(value, list):
        rows = list(range(1, len(value) + 1))
        return validate(_objects_to_columns(value, rows, source, signals), signals, source,
                        allow)
    raise TraceError("expected an object of lists or a list of objects", file=source)


def _read_jsonl(path: Path, data: bytes, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    """JSON lines, :data:`~tbtc.trace_csv.BATCH` objects at a time: each batch is checked and
    kept as float64 columns before the next is decoded (an object costs ~300 bytes, a
    cell 8), so a bad value in the last of 10⁷ lines is found without holding them all."""
    source = str(path)
    _refuse_json(source, data)
    refuse_size(source, data.count(b"\n"), 1)
    parts: dict[str, list[np.ndarray]] = {}
    dropped: set[str] = set()
    length, number = 0, 0
    objects: list[Any] = []
    lines: list[int] = []

    def keep() -> None:          # as validate: an undeclared key is NaN where it is absent,
        nonlocal length          # and dropped when one of its values is not a number
        columns = _objects_to_columns(objects, lines, source, signals, length)
        checked, n = validated_columns(columns, signals, source, allow, lines.__getitem__,
                                       length)
        for name in [*columns, *(c for c in checked if c not in columns)]:
            if name not in checked:
                dropped.add(name)
                parts.pop(name, None)
            elif name not in dropped:
                parts.setdefault(name, [np.full(length, np.nan)]).append(checked[name])
        for name, cols in parts.items():
            if name not in checked:
                cols.append(np.full(n, np.nan))
        length += n
        objects.clear()
        lines.clear()

    for _, text in pieces(data, source):
        for line in text.splitlines():
            number += 1
            if line.strip():
                objects.append(_decode(line, source, number))
                lines.append(number)
                if len(objects) == trace_csv.BATCH:
                    keep()
    if objects or not length:
        keep()
    return Trace({name: np.concatenate(cols) for name, cols in parts.items()}, length, source)


def _npz_columns(path: Path, data: bytes) -> dict[str, np.ndarray]:
    """Every ``.npy`` member, read without unpickling; anything else in the zip is an error."""
    source = str(path)
    columns = {}
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        members = archive.infolist()
        if sum(m.file_size for m in members) > MAX_TRACE_BYTES:
            raise TraceError(f"its arrays unpack to more than {size_text(MAX_TRACE_BYTES)}",
                             file=source)
        for member in members:
            if not member.filename.endswith(".npy"):
                raise TraceError(f"member {member.filename!r} is not a .npy array",
                                 file=source, hint="numpy.savez(path, x=..., y=...) writes one")
            name = member.filename[:-4]
            with archive.open(member) as f:
                try:
                    columns[name] = np.lib.format.read_array(f, allow_pickle=False)
                except ValueError as exc:
                    if "allow_pickle" in str(exc):
                        raise TraceError("holds Python objects, which are not read (loading "
                                         "them could run code)", file=source, column=name,
                                         hint="save numbers: np.asarray(x, dtype=float)") \
                            from None
                    raise TraceError(f"is not a valid .npy array ({exc})", file=source,
                                     column=name) from None
    return columns


def _read_npz(path: Path, data: bytes, signals: Sequence[ir.SignalDecl], allow: bool) -> Trace:
    source = str(path)
    if data[:2] != b"PK":
        raise TraceError("is not an NPZ archive (a zip of one .npy array per signal)",
                         file=source, hint="numpy.savez(path, x=..., y=...) writes one")
    try:
        columns = _npz_columns(path, data)
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        raise TraceError(f"cannot read the NPZ archive: {exc}", file=source) from None
    if columns and not any(np.size(c) for c in columns.values()):
        raise no_samples(source)
    return validate(columns, signals, source, allow)


_READERS: dict[str, Callable[[Path, bytes, Sequence[ir.SignalDecl], bool], Trace]] = {
    ".csv": read_csv, ".npz": _read_npz, ".json": _read_json,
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
    tbtc.errors.TraceError: missing.csv: cannot read the trace: no such file
    """
    p = Path(path)
    if p.is_dir():
        raise TraceError("is a folder, not a trace file", file=str(p),
                         hint=f"pass one file ({', '.join(SUFFIXES)})")
    reader = _READERS[_format(p)]
    try:
        data = read_bounded(p, MAX_TRACE_BYTES)
    except FileRefused as err:
        raise TraceError(f"cannot read the trace: {err.reason}", file=str(p)) from None
    return reader(p, data, signals, allow_out_of_bounds)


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
