"""Reading the files of dynamics models (grid maps, LTI systems) as untrusted input.

Only a regular file of at most :data:`MAX_BYTES` is read (a FIFO or a device would hang
or never end); text must be UTF-8; every number must be finite and at most
:data:`MAX_COEFFICIENT` in size (HiGHS refuses larger matrix entries, and NaN makes it
run past its time limit); arrays must be rectangular.  Each problem is a
:class:`~tbtc.errors.ModelError` naming the file (and the line, for a map) and saying
what to write instead; a missing or unreadable file is a
:class:`~tbtc.errors.UsageError`.
"""
from __future__ import annotations

import json
import math
import os
import stat
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tbtc.errors import ModelError, UsageError
from tbtc.ir import Span

__all__ = ["read_map", "read_lti", "MAX_BYTES", "MAX_CELLS", "MAX_COEFFICIENT", "MAX_DIMENSION",
           "LTI_FORM"]

MAX_BYTES = 16 * 2 ** 20
MAX_CELLS = 10 ** 6
MAX_COEFFICIENT = 1e15
MAX_DIMENSION = 1000            # signals, and inputs, of an LTI model
LTI_FORM = ('write {"signals": ["x", ...], "A": [[...], ...], "B": [[...], ...], '
            '"u_min": [...], "u_max": [...]} with finite numbers')
_KEYS = ("signals", "A", "B", "u_min", "u_max")


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise UsageError(f"cannot read {what} {str(path)!r}: it does not exist") from None
    except OSError as e:
        raise UsageError(f"cannot read {what} {str(path)!r}: {e.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise UsageError(f"cannot read {what} {str(path)!r}: it is "
                         f"{'a folder' if stat.S_ISDIR(info.st_mode) else 'not a regular file'}",
                         None, "name a regular file")
    if info.st_size > MAX_BYTES:
        raise ModelError(f"{what} {str(path)!r} is {info.st_size} bytes, more than the "
                         f"{MAX_BYTES} a model file may have")
    try:
        with open(path, "rb") as f:
            return f.read(MAX_BYTES + 1)
    except OSError as e:
        raise UsageError(f"cannot read {what} {str(path)!r}: {e.strerror}") from None


def _text(path: Path, what: str) -> str:
    data = _read_bytes(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ModelError(f"{what} {str(path)!r} is not UTF-8 text (byte 0x{data[e.start]:02x} "
                         f"on line {line})", None, "write a plain text file") from None


# ----------------------------------------------------------------------------- grid maps
def read_map(path: str | Path) -> np.ndarray:
    """The obstacles of a map file (rows of 0 = free, 1 = obstacle; spaces and ``#``
    comments allowed) as a bool array, rows × columns."""
    path = Path(path)
    text = _text(path, "grid map")
    rows: list[list[bool]] = []
    for n, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0].replace(" ", "").replace("\t", "")
        if not body:
            continue
        bad = next((i for i, ch in enumerate(body) if ch not in "01"), None)
        if bad is not None:
            col = line.index(body[bad]) + 1
            raise ModelError(f"unexpected {body[bad]!r} in grid map", Span(str(path), n, col),
                             "write each row as 0 (free) and 1 (obstacle) digits")
        if rows and len(body) != len(rows[0]):
            raise ModelError(f"row has {len(body)} cells, the first row has {len(rows[0])}",
                             Span(str(path), n, 1), "every row needs the same length")
        rows.append([ch == "1" for ch in body])
        if len(rows) * len(rows[0]) > MAX_CELLS:
            raise ModelError(f"grid map {str(path)!r} has more than {MAX_CELLS} cells "
                             f"(at line {n})", None, "use a smaller map")
    if not rows:
        raise ModelError(f"grid map {str(path)!r} has no rows", None,
                         "write rows of 0 (free) and 1 (obstacle)")
    return np.array(rows, dtype=bool)


# ----------------------------------------------------------------------------- LTI systems
def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def _lti_json(path: Path) -> Any:
    text = _text(path, "LTI model")
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ModelError(f"LTI model {str(path)!r} is nested too deeply", None, LTI_FORM) \
            from None
    except ValueError as e:                         # JSONDecodeError, NaN/Infinity
        raise ModelError(f"LTI model {str(path)!r} is not valid JSON: {e}", None, LTI_FORM) \
            from None


def _lti_npz(path: Path) -> dict[str, Any]:
    _read_bytes(path, "LTI model")                  # regular, not too big
    try:
        with zipfile.ZipFile(path) as z:
            if sum(i.file_size for i in z.infolist()) > MAX_BYTES:
                raise ModelError(f"LTI model {str(path)!r} unpacks to more than {MAX_BYTES} "
                                 "bytes")
        with np.load(path, allow_pickle=False) as f:
            out: dict[str, Any] = {}
            for k in f.files:
                arr = f[k]
                if not isinstance(arr, np.ndarray):          # a member that is not .npy
                    raise ModelError(f"LTI model {str(path)!r}: {k!r} is not a numpy array",
                                     None, "write it with numpy.savez")
                if arr.dtype.kind not in "iufU":
                    raise ModelError(f"LTI model {str(path)!r}: {k!r} holds {arr.dtype} "
                                     "values, not numbers", None, LTI_FORM)
                out[k] = arr.tolist()
            return out
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise ModelError(f"LTI model {str(path)!r} is not a readable .npz file: {e}", None,
                         "write it with numpy.savez(path, signals=..., A=..., B=..., "
                         "u_min=..., u_max=...)") from None


def _number(v: Any, at: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ModelError(f"{where}: {at} is {v!r}, not a number"[:300], None, LTI_FORM)
    if not math.isfinite(v) or abs(v) > MAX_COEFFICIENT:
        raise ModelError(f"{where}: {at} is {v!r}; entries must be finite and at most "
                         f"{MAX_COEFFICIENT:g} in size", None, LTI_FORM)
    return float(v)


def _numbers(value: Any, name: str, where: str) -> np.ndarray:
    """A number, a list of numbers or a rectangular list of rows, as a float array."""
    if not isinstance(value, list):
        return np.array(_number(value, name, where))
    if all(not isinstance(r, list) for r in value):
        return np.array([_number(v, f"{name}[{j}]", where) for j, v in enumerate(value)])
    out = []
    for i, r in enumerate(value):
        if not isinstance(r, list):
            raise ModelError(f"{where}: {name}[{i}] is {r!r}, not a row (a list of numbers)"
                             [:300], None, LTI_FORM)
        if len(r) != len(value[0]):
            raise ModelError(f"{where}: row {i} of {name} has {len(r)} entries, row 0 has "
                             f"{len(value[0])}", None, "every row needs the same length")
        out.append([_number(v, f"{name}[{i}][{j}]", where) for j, v in enumerate(r)])
    return np.array(out, dtype=float).reshape(len(out), -1)


def read_lti(path: str | Path) -> dict[str, Any]:
    """``{"signals": tuple[str, ...], "A", "B", "u_min", "u_max": float arrays}`` from a
    JSON or .npz file; shapes are checked by :class:`~tbtc.milp.dynamics.LTI`."""
    path = Path(path)
    where = f"LTI model {str(path)!r}"
    data = _lti_npz(path) if path.suffix.lower() == ".npz" else _lti_json(path)
    if not isinstance(data, dict) or any(k not in data for k in _KEYS):
        missing = [k for k in _KEYS if not isinstance(data, dict) or k not in data]
        raise ModelError(f"{where} lacks {', '.join(missing)}", None, LTI_FORM)
    signals = data["signals"]
    if (not isinstance(signals, list) or not all(isinstance(s, str) and s for s in signals)
            or len(set(signals)) != len(signals)):
        raise ModelError(f"{where}: signals must be a list of distinct signal names, not "
                         f"{signals!r}"[:200], None, LTI_FORM)
    out = {"signals": tuple(signals), **{k: _numbers(data[k], k, where) for k in _KEYS[1:]}}
    inputs = out["B"].shape[1] if out["B"].ndim == 2 else 0
    if max(len(signals), inputs) > MAX_DIMENSION:
        raise ModelError(f"{where} has {len(signals)} signals and {inputs} inputs; at most "
                         f"{MAX_DIMENSION} of each are read", None, "every input is a "
                         "variable at every step of the repair: use a smaller model")
    return out
