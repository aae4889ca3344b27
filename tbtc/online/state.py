"""A monitor's state as plain arrays: saved, and restored into a fresh build of the spec.

The format is a ``dict[str, numpy.ndarray]`` that ``np.savez`` holds and ``np.load`` reads
back with ``allow_pickle=False``: ``format`` and ``version`` (:data:`VERSION`), ``spec`` (a
hash of the monitored tree, its signals and params: :func:`spec_hash`), ``kind``
("monitor", "batch", or "stream": one stream of a batch, :mod:`tbtc.online.streams`),
``meta`` (JSON text: every scalar, and the kind of every array), and one array per
array-valued field.  No code is stored, so loading runs none.

Operators need no code of their own to take part: :func:`dump` walks the operator graph
from a root (every object of a ``tbtc.online`` class reached through attributes, lists and
tuples, each once, in attribute-name order) and records its data fields — numpy arrays,
numbers, ``None``, and lists/tuples/deques/``array('d')`` of numbers or of arrays — under
their path; structure (spec nodes, compiled functions, names) is skipped, as a fresh build
of the same spec recreates it.  :func:`load` walks the fresh build the same way and sets the
fields back.  An operator whose *shape* changes as it runs (copies made on demand, as
:class:`tbtc.online.chain.RepeatEnds` does) defines ``_state_shape() -> list[int]`` and
``_restore_shape(shape)``, called before its fields are walked.
"""
from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
from array import array
from collections import deque

import numpy as np

from tbtc import ir
from tbtc.errors import UsageError

__all__ = ["VERSION", "FORMAT", "spec_hash", "dump", "load", "header", "check_header", "pack",
           "unpack"]

FORMAT = "tbtc-monitor-state"
VERSION = 1


def spec_hash(spec: ir.Spec, tree: ir.Tree) -> str:
    """SHA-256 of the tree as the monitor runs it, the signals and the params — not of the
    text: spans and labels (the names of the ``let`` macros, which name segments only)
    are left out, so a spec reformatted, commented or with its macros written out or
    renamed keeps its hash, and any change to what is computed changes it."""
    memo: dict[int, str] = {}

    def digest(x) -> str:
        key = id(x)
        if key in memo:
            return memo[key]
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            parts = [type(x).__name__] + [f"{f.name}={digest(getattr(x, f.name))}"
                                          for f in dataclasses.fields(x)
                                          if f.name not in ("span", "spans", "label")]
        elif isinstance(x, (tuple, list)):
            parts = ["("] + [digest(v) for v in x]
        elif isinstance(x, enum.Enum):
            parts = [type(x).__name__, str(x.value)]
        else:
            parts = [type(x).__name__, repr(x)]
        out = hashlib.sha256("\x1f".join(parts).encode()).hexdigest()
        memo[key] = out
        return out

    return digest((tree, tuple(spec.signals), tuple(spec.params)))


_KINDS = {"monitor": "a monitor", "batch": "a batch", "stream": "one stream of a batch"}


def header(kind: str, spec_digest: str) -> dict[str, np.ndarray]:
    return {"format": np.array(FORMAT), "version": np.array(VERSION),
            "kind": np.array(kind), "spec": np.array(spec_digest)}


def pack(kind: str, spec_digest: str, meta: dict, ops: dict,
         arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A state of ``kind``: its header, then ``meta`` (the ``kind``'s own scalars) and ``ops``
    (the operator fields :func:`dump` recorded) as one JSON text, then ``arrays``."""
    out = header(kind, spec_digest)
    out["meta"] = np.array(json.dumps({kind: meta, "ops": ops}))
    out.update(arrays)
    return out


def unpack(state, kind: str) -> tuple[dict, dict] | None:
    """(the ``kind``'s scalars, the operator fields) of a state that :func:`pack` made, or
    None where ``state`` holds no such JSON (:func:`check_header` then says what it is)."""
    try:
        saved = json.loads(str(state["meta"]))
        meta, ops = saved[kind], saved["ops"]
    except (KeyError, TypeError, ValueError):
        return None
    return (meta, ops) if isinstance(meta, dict) and isinstance(ops, dict) else None


def check_header(state, kind: str, spec_digest: str) -> None:
    """A clear :class:`UsageError` for a state that is not a ``kind`` of this spec."""
    try:
        fmt, version = str(state["format"]), int(state["version"])
        got_kind, digest = str(state["kind"]), str(state["spec"])
    except (KeyError, TypeError, ValueError):
        raise UsageError("not a saved monitor state (no format, version, kind and spec)",
                         hint="pass what Monitor.state() returned, or np.load of its .npz")
    if fmt != FORMAT:
        raise UsageError(f"not a saved monitor state: its format is {fmt!r}")
    if version != VERSION:
        raise UsageError(f"the state has format version {version}; this tbtc reads version "
                         f"{VERSION}", hint="save it again with this version of tbtc")
    if got_kind != kind:
        raise UsageError(f"the state is of {_KINDS.get(got_kind, repr(got_kind))}, not of "
                         f"{_KINDS[kind]}", hint="Monitor.restore takes Monitor.state(); "
                         "BatchMonitor.restore, BatchMonitor.state(); BatchMonitor.from_streams "
                         "and restore_stream, BatchMonitor.stream_state(i)")
    if digest != spec_digest:
        raise UsageError(f"the state was saved by a monitor of another spec or tree (hash "
                         f"{digest[:12]}…), not of this one ({spec_digest[:12]}…)",
                         hint="restore it with the spec and tree it was saved with")


# ------------------------------------------------------------------------- the walk
def _is_op(x) -> bool:
    return type(x).__module__.startswith("tbtc.online.") and hasattr(x, "__dict__")


def _numbers(xs) -> bool:
    return all(type(v) in (int, float, bool) or isinstance(v, (np.floating, np.integer))
               for v in xs)


def _encode(x):
    """(kind, scalar or None, array or None) of a data field, or None for structure."""
    if isinstance(x, np.ndarray):
        return ("a", None, x) if x.dtype.kind in "biuf" else None
    if x is None:
        return ("n", None, None)
    if type(x) is bool or isinstance(x, np.bool_):
        return ("b", bool(x), None)
    if type(x) is int or isinstance(x, np.integer):
        return ("i", int(x), None)
    if type(x) is float or isinstance(x, np.floating):
        return ("f", float(x), None)
    if isinstance(x, array) and x.typecode == "d":
        return ("d", None, np.frombuffer(x, dtype=np.float64).copy())
    if isinstance(x, (list, tuple, deque)):
        tag = {list: "l", tuple: "t", deque: "q"}.get(type(x))
        if tag is None:
            return None
        if not x:
            return (tag + "e", None, None)
        if _numbers(x):
            ints = all(type(v) is int or isinstance(v, np.integer) for v in x)
            return (tag + ("i" if ints else "f"), None,
                    np.array(x, dtype=np.int64 if ints else np.float64))
        if tag == "l" and all(isinstance(v, np.ndarray) for v in x) and \
                len({v.shape for v in x}) == 1:
            return ("la", None, np.stack(x))
        if tag == "l" and all(type(v) is dict for v in x):
            keys = list(x[0])
            if all(list(v) == keys for v in x) and all(
                    _numbers(v.values()) or all(isinstance(a, np.ndarray) for a in v.values())
                    for v in x):
                data = np.array([[np.asarray(v[name], dtype=np.float64) for name in keys]
                                 for v in x])
                return ("ld:" + json.dumps(keys), None, data)
    return None


def _decode(kind: str, scalar, arr):
    if kind == "a":
        return np.array(arr)
    if kind in ("n", "b", "i", "f"):
        return scalar
    if kind == "d":
        return array("d", np.asarray(arr, dtype=np.float64).tolist())
    if kind.startswith("ld:"):
        keys = json.loads(kind[3:])
        out = []
        for row in np.asarray(arr):
            out.append({name: (float(v) if row.ndim == 1 else np.array(v))
                        for name, v in zip(keys, row)})
        return out
    if kind == "la":
        return [np.array(v) for v in np.asarray(arr)]
    tag, how = kind[0], kind[1]
    items = [] if how == "e" else np.asarray(arr).tolist()
    return {"l": list, "t": tuple, "q": deque}[tag](items)


_SHARED = (list, deque, array, np.ndarray)     # mutable containers fields may share


def _children(x) -> list:
    if _is_op(x):
        return [x]
    if isinstance(x, (list, tuple)) and x and all(_is_op(v) for v in x):
        return list(x)
    return []


def _fields(root, prefix: str, enter):
    """``(key, operator, name, value)`` of every data field reachable from ``root``, in the
    order of the walk (see the module's doc); ``enter(path, operator)`` runs on each
    operator before its fields are read, so it may reshape the operator."""
    seen: set[int] = set()
    stack = [(prefix, root)]
    while stack:
        path, obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        enter(path, obj)
        kids = []
        for name, value in sorted(vars(obj).items()):
            ops = _children(value)
            if ops:
                many = not _is_op(value)
                kids += [(f"{path}.{name}" + (f"[{i}]" if many else ""), op)
                         for i, op in enumerate(ops)]
            else:
                yield f"{path}.{name}", obj, name, value
        stack += reversed(kids)


def dump(root, prefix: str, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    """Record the data fields of every operator reachable from ``root``."""
    owner: dict[int, str] = {}        # a container two fields share is saved once

    def enter(path: str, obj) -> None:
        shape = getattr(obj, "_state_shape", None)
        if shape is not None:
            meta[path + "#shape"] = shape()

    for key, _, _, value in _fields(root, prefix, enter):
        if isinstance(value, _SHARED):
            if id(value) in owner:             # the same object as an earlier field's
                meta[key] = ["r", owner[id(value)]]
                continue
            owner[id(value)] = key
        enc = _encode(value)
        if enc is not None:
            kind, scalar, arr = enc
            meta[key] = [kind, scalar]
            if arr is not None:
                arrays["a:" + key] = arr


def load(root, prefix: str, meta: dict, arrays) -> None:
    """Set back into a fresh build the fields :func:`dump` recorded (same walk); a field
    that shared its container with an earlier one shares the restored container again."""
    restored: dict[str, object] = {}
    refs: list[tuple[object, str, str]] = []

    def enter(path: str, obj) -> None:
        if path + "#shape" in meta:
            obj._restore_shape(meta[path + "#shape"])

    for key, obj, name, value in _fields(root, prefix, enter):
        if key not in meta:
            if _encode(value) is not None:     # data that the saved operators did not hold
                raise UsageError(f"the state does not fit this monitor: {prefix} holds no "
                                 f"{key!r} (saved by another tbtc version?)",
                                 hint="restore it with the tbtc version that saved it")
            continue
        kind, scalar = meta[key]
        if kind == "r":
            refs.append((obj, name, scalar))
            continue
        arr = arrays["a:" + key] if "a:" + key in arrays else None
        restored[key] = _decode(kind, scalar, arr)
        setattr(obj, name, restored[key])
    for obj, name, key in refs:
        if key not in restored:
            raise UsageError(f"a damaged monitor state: {prefix} refers to {key!r}, which it "
                             "does not hold", hint="save the state again")
        setattr(obj, name, restored[key])
