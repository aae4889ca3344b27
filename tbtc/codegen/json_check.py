"""The checks a tbtc-ir document passes before it becomes IR (:func:`tbtc.loads_json`).

A document is data from anywhere, so each row is checked as the checker of ``.tbt`` text
would: a node's fields have their types (whole numbers ≥ 0 for bounds, lo ≤ hi, finite
numbers, known operators and functions with their arities), its children are of the kind
the node takes (expressions, formulas, trees), a tree's root is a tree, the signal and
param tables hold names and finite numbers, and the sizes stay within :mod:`tbtc.limits`.
Every failure is a one-line :class:`~tbtc.errors.UsageError` naming the row.
"""
from __future__ import annotations

import functools
import math
from typing import Any

from tbtc import ir
from tbtc.errors import UsageError

__all__ = ["node_kwargs", "check_kinds", "signal_decls", "param_values", "KIND_OF"]

KIND_OF = {"'Expr'": ir.EXPR_TYPES, "Expr": ir.EXPR_TYPES, "'Formula'": ir.FORMULA_TYPES,
           "Formula": ir.FORMULA_TYPES, "tuple['Expr', ...]": ir.EXPR_TYPES,
           "'Tree'": ir.TREE_TYPES, "tuple['Tree', ...]": ir.TREE_TYPES}
"""The node types a child field (by its annotation) takes."""

_WORD = {ir.EXPR_TYPES: "an expression", ir.FORMULA_TYPES: "a formula",
         ir.TREE_TYPES: "a tree"}


def _whole(where: str, name: str, v: Any, least: int, optional: bool) -> int | None:
    if v is None and optional:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < least:
        raise UsageError(f"{where}: `{name}` must be a whole number >= {least}"
                         f"{' or null' if optional else ''}, not {str(v)[:40]!r}")
    return v


def _finite(where: str, name: str, v: Any) -> float:
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        v = float(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UsageError(f"{where}: `{name}` must be a finite number, not {str(v)[:40]!r}")
    return float(v)


@functools.cache
def _types(cls: type) -> dict[str, str]:
    return {f: t for f, t in cls.__annotations__.items() if f not in ("span", "label")}


def node_kwargs(cls: type, fields: Any, where: str) -> dict[str, Any]:
    """The keyword arguments of ``cls`` that a row's ``fields`` give, checked."""
    if not isinstance(fields, dict):
        raise UsageError(f"{where}: `fields` must be an object")
    types = _types(cls)
    out: dict[str, Any] = {}
    for name, v in fields.items():
        kind = types.get(name)
        if kind is None or kind in KIND_OF:
            raise UsageError(f"{where}: a {cls.__name__} node has no field {str(name)[:40]!r}")
        if kind in ("int", "int | None"):
            least = 1 if (cls, name) in ((ir.Parallel, "m"), (ir.Timeout, "t")) else 0
            out[name] = _whole(where, name, v, least, kind.endswith("None"))
        elif kind == "float":
            out[name] = _finite(where, name, v)
        elif kind == "str":
            if not isinstance(v, str) or not v:
                raise UsageError(f"{where}: `{name}` must be a name, not {str(v)[:40]!r}")
            out[name] = v
        elif kind == "bool":
            if not isinstance(v, bool):
                raise UsageError(f"{where}: `{name}` must be true or false")
            out[name] = v
        elif kind == "Func":
            func = ir.Func.by_name(v) if isinstance(v, str) else None
            if func is None:
                raise UsageError(f"{where}: unknown function {str(v)[:40]!r}")
            out[name] = func
        else:                                   # ArithOp, Cmp
            enum = ir.ArithOp if kind == "ArithOp" else ir.Cmp
            try:
                out[name] = enum(v)
            except ValueError:
                raise UsageError(f"{where}: unknown operator {str(v)[:40]!r}") from None
    missing = [f for f, t in types.items() if t not in KIND_OF and f not in out]
    if missing:
        raise UsageError(f"{where}: a {cls.__name__} node lacks its `{missing[0]}`")
    if "hi" in out and out["hi"] is not None and out["hi"] < out.get("lo", 0):
        raise UsageError(f"{where}: interval [{out['lo']}, {out['hi']}] is reversed")
    return out


def check_kinds(cls: type, kwargs: dict[str, Any], where: str) -> None:
    """Each child of a node is of the kind its field takes, and counts are as the language
    allows (a call's arity, par's M, at least one child)."""
    for name, t in cls.__annotations__.items():
        kinds = KIND_OF.get(t)
        if kinds is None or name not in kwargs:
            continue
        value = kwargs[name]
        for child in (value if isinstance(value, tuple) else (value,)):
            if not isinstance(child, kinds):
                raise UsageError(f"{where}: `{name}` of a {cls.__name__} node must be "
                                 f"{_WORD[kinds]}, not a {type(child).__name__} node")
        if isinstance(value, tuple) and not value:
            raise UsageError(f"{where}: a {cls.__name__} node needs at least one child")
    if cls is ir.Call:
        arity, n = kwargs["func"].arity, len(kwargs["args"])
        if (arity > 0 and n != arity) or (arity < 0 and n < -arity):
            raise UsageError(f"{where}: {kwargs['func'].fname} takes "
                             f"{arity if arity > 0 else f'at least {-arity}'} arguments, "
                             f"given {n}")
    if cls is ir.Parallel and kwargs["m"] > len(kwargs["children"]):
        raise UsageError(f"{where}: par[{kwargs['m']}] needs at least {kwargs['m']} "
                         f"children, it has {len(kwargs['children'])}")


def _table(doc: dict, key: str) -> list:
    rows = doc.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise UsageError(f"tbtc-ir `{key}` must be a list of objects")
    return rows


def signal_decls(doc: dict) -> tuple[ir.SignalDecl, ...]:
    """The signal table: distinct names, known types, finite bounds with lo <= hi."""
    out, seen = [], set()
    for k, s in enumerate(_table(doc, "signals")):
        where = f"tbtc-ir signal {k}"
        name = s.get("name")
        if not isinstance(name, str) or not name or name in seen:
            raise UsageError(f"{where}: `name` must be a new name, not {str(name)[:40]!r}")
        seen.add(name)
        try:
            kind = ir.SigType(s.get("type"))
        except ValueError:
            raise UsageError(f"{where}: unknown type {str(s.get('type'))[:40]!r}") from None
        lo, hi = s.get("lo"), s.get("hi")
        if (lo is None) != (hi is None):
            raise UsageError(f"{where}: give both bounds `lo` and `hi`, or neither")
        if lo is not None:
            lo, hi = _finite(where, "lo", lo), _finite(where, "hi", hi)
            if lo > hi:
                raise UsageError(f"{where}: bounds [{lo:g}, {hi:g}] are reversed")
        out.append(ir.SignalDecl(name, kind, lo, hi))
    return tuple(out)


def param_values(doc: dict) -> tuple[tuple[str, float], ...]:
    """The param table: distinct names and finite values."""
    out, seen = [], set()
    for k, p in enumerate(_table(doc, "params")):
        name = p.get("name")
        if not isinstance(name, str) or not name or name in seen:
            raise UsageError(f"tbtc-ir param {k}: `name` must be a new name, not "
                             f"{str(name)[:40]!r}")
        seen.add(name)
        out.append((name, _finite(f"tbtc-ir param {k}", "value", p.get("value"))))
    return tuple(out)
