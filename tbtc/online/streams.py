"""One stream of a batch as a state of its own: cut out of a cohort, put back into another.

A cohort's operators are vectorized over its streams, and they keep to two rules (which
``tests/test_monitor_long.py`` checks over random specs): every numpy array an operator
holds has the cohort's streams on its *last* axis, and the field ``n`` is their number;
everything else (positions, counts, shapes, list lengths) is one value for all of them.
Hence the state of column j of a cohort, :func:`column`, is the state of a one-stream
cohort: ``n`` = 1, every array cut to ``[..., j:j+1]`` (the rows of a one-stream
``seq``/``repeat`` hold floats, so their ``ld`` arrays lose the axis instead), every other
field as it is.  One exception: the operator of a past leaf read from several starts at once
(:class:`tbtc.online.clipped.Ring`, its field ``blocks`` = D) has D columns per stream, stream
j's being ``j·D … j·D + D − 1``, so under its ``engine`` the cut is D columns wide and ``n``
counts columns.  Columns whose other fields and array shapes are equal — streams restored
at the same prefix length, mostly — are joined back into one cohort, :func:`join`, so a
fleet resumed from per-stream states steps as few vectorized trees as it can.
"""
from __future__ import annotations

import json

import numpy as np

from tbtc.errors import UsageError
from tbtc.online.state import check_header

__all__ = ["column", "columns_per_stream", "groups", "join", "read", "structure"]


def _one_row_dicts(kind: str, n: int) -> bool:
    return kind.startswith("ld:") and n == 1


def _per_stream(kind: str) -> bool:
    """Whether a field of this kind (:func:`tbtc.online.state._encode`) holds numpy arrays,
    whose last axis is then the streams (a list of numbers is one value for all)."""
    return kind in ("a", "la") or kind.startswith("ld:")


def columns_per_stream(ops: dict):
    """Columns per stream of the field at a key: D under a :class:`~tbtc.online.clipped.Ring`'s
    ``engine`` (its ``blocks``), else 1."""
    rings = [(key[:-len("blocks")] + "engine.", value[1]) for key, value in ops.items()
             if key.endswith(".blocks") and value[0] == "i"]
    return lambda key: next((d for path, d in rings if key.startswith(path)), 1)


def column(ops: dict, arrays, n: int, j: int) -> tuple[dict, dict[str, np.ndarray]]:
    """Stream ``j`` of a dumped cohort of ``n`` streams (:func:`tbtc.online.state.dump`):
    its operator fields and arrays, as a one-stream cohort would have dumped them."""
    width = columns_per_stream(ops)
    meta = {key: (["i", width(key)] if key.endswith(".n") and value[0] == "i" else value)
            for key, value in ops.items()}
    out = {}
    for name, arr in arrays.items():
        kind = ops[name[2:]][0]
        if not _per_stream(kind) or _one_row_dicts(kind, n):
            out[name] = np.array(arr)
        elif kind.startswith("ld:"):
            out[name] = np.array(arr[..., j])
        else:
            d = width(name[2:])
            out[name] = np.array(arr[..., j * d:(j + 1) * d])
    return meta, out


def structure(ops: dict, arrays) -> str:
    """What columns must share to be joined: every field but ``n``, the arrays of numbers
    that are one value for all streams, and the other arrays' shapes but their stream
    axis."""
    def shared(key: str, arr) -> list:
        kind = ops[key[2:]][0]
        if not _per_stream(kind):
            return np.asarray(arr).tolist()
        return list(np.shape(arr)) if _one_row_dicts(kind, 1) else list(np.shape(arr))[:-1]

    fields = {k: v for k, v in ops.items() if not k.endswith(".n")}
    return json.dumps([fields, {k: shared(k, a) for k, a in arrays.items()}], sort_keys=True)


def join(columns: list[tuple[dict, dict]]) -> tuple[dict, dict[str, np.ndarray]]:
    """The dumped cohort whose streams are ``columns`` (equal :func:`structure`), in order."""
    ops, first = columns[0]
    m = len(columns)
    if m == 1:
        return ops, first
    width = columns_per_stream(ops)
    meta = {k: (["i", m * width(k)] if k.endswith(".n") and v[0] == "i" else v)
            for k, v in ops.items()}
    out = {}
    for name in first:
        parts = [arrays[name] for _, arrays in columns]
        kind = ops[name[2:]][0]
        if not _per_stream(kind):
            out[name] = parts[0]
        elif _one_row_dicts(kind, 1):
            out[name] = np.stack(parts, axis=-1)
        else:
            out[name] = np.concatenate(parts, axis=-1)
    return meta, out


def read(state, digest: str, where: str) -> tuple[dict, dict, int, np.ndarray, bool]:
    """(operator fields, arrays, samples seen, interval so far, inside the bounds) of a
    stream state of the spec whose hash is ``digest``; ``where`` prefixes an error."""
    try:
        check_header(state, "stream", digest)
        ops = json.loads(str(state["meta"]))["ops"]
        return (ops, {k: state[k] for k in state if k.startswith("a:")}, int(state["count"]),
                np.asarray(state["bound"], dtype=np.float64), bool(state["inside"]))
    except UsageError as err:
        raise UsageError(where + err.message, hint=err.hint) from None
    except (KeyError, TypeError, ValueError) as err:
        raise UsageError(f"{where}a damaged stream state ({err})",
                         hint="save it again with stream_state()") from None


def groups(cols: list[tuple]) -> list[list[int]]:
    """The indices of ``cols`` (:func:`read`) that can share a cohort, by first index."""
    out: dict[str, list[int]] = {}
    for j, col in enumerate(cols):
        out.setdefault(structure(col[0], col[1]), []).append(j)
    return list(out.values())
