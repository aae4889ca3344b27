"""The checked IR as JSON: a stable, documented schema (version 1), and its inverse.

Schema::

    {"format": "tbtc-ir", "version": 1, "file": str | null,
     "signals": [{"name": str, "type": "real" | "int" | "bool",
                  "lo": number | null, "hi": number | null}, ...],
     "params":  [{"name": str, "value": number}, ...],
     "trees":   [{"name": str, "root": NODE}, ...]}

    NODE = {"node": the IR class name (Num, Var, Neg, BinOp, Call, BoolConst, BoolVar,
                    Compare, Not, And, Or, Implies, Iff, Next, Eventually, Always, Until,
                    Leaf, Sequence, Fallback, Parallel, Timeout, Repeat),
            "fields": {the node's scalar fields, e.g. "op": "+", "lo": 0, "hi": null},
            "children": [NODE, ...]   (in the order of CHILDREN[node]),
            "label": str | null       (tree nodes only),
            "span": {"file", "line", "column", "end_line", "end_column"} (when known)}

Enum fields are their source spelling (``"+"``, ``"<="``, ``"abs"``); an
unbounded ``hi`` is ``null``; a non-finite number is the string ``"inf"``,
``"-inf"`` or ``"nan"``, so the output is strict JSON.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = F[0, 3] x > 0.5")
>>> import json
>>> doc = json.loads(generate_json(spec))
>>> doc["trees"][0]["root"]["node"], doc["trees"][0]["root"]["children"][0]["fields"]
('Leaf', {'lo': 0, 'hi': 3})
>>> spec_from_json(generate_json(spec)) == spec
True
"""
from __future__ import annotations

import dataclasses
import enum
import json
import math
from typing import Any

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.limits import refuse_for_target

__all__ = ["generate_json", "spec_from_json", "CHILDREN", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1

# The child fields of every node, in order; a starred name is a tuple of nodes.
CHILDREN: dict[type, tuple[str, ...]] = {
    ir.Num: (), ir.Var: (), ir.Neg: ("arg",), ir.BinOp: ("left", "right"), ir.Call: ("*args",),
    ir.BoolConst: (), ir.BoolVar: (), ir.Compare: ("left", "right"), ir.Not: ("arg",),
    ir.And: ("left", "right"), ir.Or: ("left", "right"), ir.Implies: ("left", "right"),
    ir.Iff: ("left", "right"), ir.Next: ("arg",), ir.Eventually: ("arg",),
    ir.Always: ("arg",), ir.Until: ("left", "right"), ir.Leaf: ("formula",),
    ir.Sequence: ("*children",), ir.Fallback: ("*children",), ir.Parallel: ("*children",),
    ir.Timeout: ("child",), ir.Repeat: ("child",),
}
_BY_NAME = {cls.__name__: cls for cls in CHILDREN}


def _number(v: float | int) -> float | int | str:
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def _unnumber(v: Any) -> Any:
    return float(v) if isinstance(v, str) else v


def _span(span: ir.Span | None) -> dict | None:
    return None if span is None else dataclasses.asdict(span)


def _encode(node: Any) -> dict:
    kids = CHILDREN[type(node)]
    names = {k.lstrip("*") for k in kids} | {"span", "label"}
    out: dict[str, Any] = {"node": type(node).__name__, "fields": {}}
    for f in dataclasses.fields(node):
        if f.name in names:
            continue
        v = getattr(node, f.name)
        if isinstance(v, ir.Func):
            v = v.fname
        elif isinstance(v, enum.Enum):
            v = v.value
        out["fields"][f.name] = _number(v)
    children: list[dict] = []
    for k in kids:
        v = getattr(node, k.lstrip("*"))
        children.extend(_encode(c) for c in (v if k.startswith("*") else (v,)))
    out["children"] = children
    if isinstance(node, ir.TREE_TYPES):
        out["label"] = node.label
    if node.span is not None:
        out["span"] = _span(node.span)
    return out


def generate_json(spec: ir.Spec, indent: int | None = 2) -> str:
    """The IR of ``spec`` (every tree, every signal) as JSON text of the schema above."""
    for d in spec.tbts:
        refuse_for_target("json", d.tree, d.name)
    doc = {
        "format": "tbtc-ir", "version": SCHEMA_VERSION, "file": spec.file,
        "signals": [{"name": s.name, "type": s.type.value, "lo": _number(s.lo) if s.lo is not None
                     else None, "hi": _number(s.hi) if s.hi is not None else None}
                    for s in spec.signals],
        "params": [{"name": n, "value": _number(v)} for n, v in spec.params],
        "trees": [{"name": d.name, "root": _encode(d.tree)} for d in spec.tbts],
    }
    text = json.dumps(doc, indent=indent, ensure_ascii=False, allow_nan=False)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:       # a file name that is not UTF-8: \u escapes instead
        text = json.dumps(doc, indent=indent, ensure_ascii=True, allow_nan=False)
    return text


def _enum_field(cls: type, name: str, v: Any) -> Any:
    if name == "func":
        func = ir.Func.by_name(v)
        if func is None:
            raise UsageError(f"unknown function {v!r} in a {cls.__name__} node")
        return func
    if name == "op":
        return (ir.ArithOp if cls is ir.BinOp else ir.Cmp)(v)
    if cls is ir.Num:
        return float(v)
    return v


def _decode(doc: dict) -> Any:
    try:
        cls = _BY_NAME[doc["node"]]
    except KeyError:
        raise UsageError(f"not a tbtc-ir node: {str(doc)[:80]}") from None
    kwargs = {k: _enum_field(cls, k, v) for k, v in doc.get("fields", {}).items()}
    children = [_decode(c) for c in doc.get("children", [])]
    for k in CHILDREN[cls]:
        if k.startswith("*"):
            kwargs[k[1:]], children = tuple(children), []
        else:
            kwargs[k] = children.pop(0)
    if isinstance(doc.get("span"), dict):
        kwargs["span"] = ir.Span(**doc["span"])
    if "label" in doc:
        kwargs["label"] = doc["label"]
    return cls(**kwargs)


def spec_from_json(text: str) -> ir.Spec:
    """The :class:`ir.Spec` of a ``generate_json`` document (equal to the original)."""
    doc = json.loads(text)
    if doc.get("format") != "tbtc-ir" or doc.get("version") != SCHEMA_VERSION:
        raise UsageError(f"not a tbtc-ir version {SCHEMA_VERSION} document")
    signals = tuple(ir.SignalDecl(s["name"], ir.SigType(s["type"]), _unnumber(s["lo"]),
                                  _unnumber(s["hi"])) for s in doc["signals"])
    trees = tuple(ir.TreeDecl(t["name"], _decode(t["root"])) for t in doc["trees"])
    params = tuple((p["name"], _unnumber(p["value"])) for p in doc["params"])
    return ir.Spec(signals, trees, params, doc.get("file"))
