"""The checked IR as JSON: a stable, documented schema (version 2), and its inverse.

Schema::

    {"format": "tbtc-ir", "version": 2, "file": str | null,
     "signals": [{"name": str, "type": "real" | "int" | "bool",
                  "lo": number | null, "hi": number | null}, ...],
     "params":  [{"name": str, "value": number}, ...],
     "nodes":   [NODE, ...],
     "trees":   [{"name": str, "root": ID}, ...]}

    NODE = {"node": the IR class name (Num, Var, Neg, BinOp, Call, BoolConst, BoolVar,
                    Compare, Not, And, Or, Implies, Iff, Next, Eventually, Always, Until,
                    Release, Leaf, Sequence, Fallback, Parallel, Timeout, Repeat),
            "fields": {the node's scalar fields, e.g. "op": "+", "lo": 0, "hi": null},
            "children": [ID, ...]     (in the order of CHILDREN[node]),
            "label": str | null       (tree nodes only),
            "span": {"file", "line", "column", "end_line", "end_column"} (when known)}

An ID is a node's index in ``nodes``; every node comes after its children, and
a node shared by several parents (a macro used twice) is one entry.  So the
document is as large as the DAG and nests a few levels whatever the spec does
(a reader needs no recursion: a 10⁵-term ``and`` chain is 10⁵ rows).  Enum
fields are their source spelling (``"+"``, ``"<="``, ``"abs"``); an unbounded
``hi`` is ``null``; a non-finite number is the string ``"inf"``, ``"-inf"`` or
``"nan"``, so the output is strict JSON.  :func:`spec_from_json` also reads
version 1, where each NODE held its children's NODEs in place of their IDs and a
tree's ``root`` was its NODE.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = F[0, 3] x > 0.5")
>>> import json
>>> doc = json.loads(generate_json(spec))
>>> root = doc["nodes"][doc["trees"][0]["root"]]
>>> root["node"], doc["nodes"][root["children"][0]]["fields"]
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
from tbtc.dag import walk
from tbtc.deep import call_deep
from tbtc.errors import UsageError
from tbtc.codegen.json_check import check_kinds, node_kwargs, param_values, signal_decls
from tbtc.limits import JSON_NODES, check_tree_size, refuse_for_target

__all__ = ["generate_json", "spec_from_json", "CHILDREN", "SCHEMA_VERSION"]

SCHEMA_VERSION = 2

# The child fields of every node, in order; a starred name is a tuple of nodes.
CHILDREN: dict[type, tuple[str, ...]] = {
    ir.Num: (), ir.Var: (), ir.Neg: ("arg",), ir.BinOp: ("left", "right"), ir.Call: ("*args",),
    ir.BoolConst: (), ir.BoolVar: (), ir.Compare: ("left", "right"), ir.Not: ("arg",),
    ir.And: ("left", "right"), ir.Or: ("left", "right"), ir.Implies: ("left", "right"),
    ir.Iff: ("left", "right"), ir.Next: ("arg",), ir.Eventually: ("arg",),
    ir.Always: ("arg",), ir.Until: ("left", "right"), ir.Release: ("left", "right"),
    ir.Previous: ("arg",), ir.Once: ("arg",), ir.Historically: ("arg",),
    ir.Since: ("left", "right"), ir.Leaf: ("formula",),
    ir.Sequence: ("*children",), ir.Fallback: ("*children",), ir.Parallel: ("*children",),
    ir.Timeout: ("child",), ir.Repeat: ("child",),
}
_BY_NAME = {cls.__name__: cls for cls in CHILDREN}


def _number(v: float | int) -> float | int | str:
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


_SPAN = tuple(f.name for f in dataclasses.fields(ir.Span))
# per node type, the fields a row writes under "fields": not children, span or label
_PLAIN = {cls: tuple(f.name for f in dataclasses.fields(cls)
                     if f.name not in {k.lstrip("*") for k in kids} | {"span", "label"})
          for cls, kids in CHILDREN.items()}


def _span(span: ir.Span | None) -> dict | None:
    return None if span is None else {k: getattr(span, k) for k in _SPAN}


def _encode(node: Any, ids: dict[int, int]) -> dict:
    """The NODE of ``node``, whose children have their IDs in ``ids`` already."""
    kids = CHILDREN[type(node)]
    out: dict[str, Any] = {"node": type(node).__name__, "fields": {}}
    for name in _PLAIN[type(node)]:
        v = getattr(node, name)
        if isinstance(v, ir.Func):
            v = v.fname
        elif isinstance(v, enum.Enum):
            v = v.value
        out["fields"][name] = _number(v)
    out["children"] = [ids[id(c)] for k in kids
                       for c in _values(getattr(node, k.lstrip("*")), k)]
    if isinstance(node, ir.TREE_TYPES):
        out["label"] = node.label
    if node.span is not None:
        out["span"] = _span(node.span)
    return out


def _values(v: Any, key: str) -> tuple:
    return v if key.startswith("*") else (v,)


def _table(spec: ir.Spec) -> tuple[list[dict], list[dict]]:
    """(nodes, trees): every distinct node of every tree once, children first."""
    ids: dict[int, int] = {}
    nodes: list[dict] = []
    keep: list[ir.Node] = []                # ids stay those of live nodes
    trees = []
    for d in spec.tbts:
        for node in walk(d.tree):
            if id(node) not in ids:
                nodes.append(_encode(node, ids))
                ids[id(node)] = len(keep)
                keep.append(node)
        trees.append({"name": d.name, "root": ids[id(d.tree)]})
    return nodes, trees


def generate_json(spec: ir.Spec, indent: int | None = 2) -> str:
    """The IR of ``spec`` (every tree, every signal) as JSON text of the schema above."""
    for d in spec.tbts:
        refuse_for_target("json", d.tree, d.name)
    nodes, trees = _table(spec)
    head = {
        "format": "tbtc-ir", "version": SCHEMA_VERSION, "file": spec.file,
        "signals": [{"name": s.name, "type": s.type.value, "lo": _number(s.lo) if s.lo is not None
                     else None, "hi": _number(s.hi) if s.hi is not None else None}
                    for s in spec.signals],
        "params": [{"name": n, "value": _number(v)} for n, v in spec.params],
    }
    text = _layout(head, nodes, trees, indent, ascii=False)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:       # a file name that is not UTF-8: \u escapes instead
        text = _layout(head, nodes, trees, indent, ascii=True)
    return text


def _layout(head: dict, nodes: list[dict], trees: list[dict], indent: int | None,
            ascii: bool) -> str:
    """The document; with ``indent``, one line per node row (the C encoder's speed)."""
    def dump(v: Any, ind: int | None) -> str:
        return json.dumps(v, indent=ind, ensure_ascii=ascii, allow_nan=False)
    if indent is None:
        return dump(dict(head, nodes=nodes, trees=trees), None)
    pad = " " * indent
    rows = f",\n{pad * 2}".join(dump(r, None) for r in nodes)
    return (dump(head, indent)[:-2] + f",\n{pad}\"nodes\": [\n{pad * 2}{rows}\n{pad}],\n"
            f"{pad}\"trees\": {dump(trees, None)}\n}}")


def _decode(doc: Any, children: list[Any], where: str = "tbtc-ir node") -> Any:
    """The node of NODE ``doc`` whose children (decoded) are ``children``, checked
    (:mod:`tbtc.codegen.json_check`)."""
    try:
        cls = _BY_NAME[doc["node"]]
    except (KeyError, TypeError):
        raise UsageError(f"not a tbtc-ir node: {str(doc)[:80]}") from None
    kwargs = node_kwargs(cls, doc.get("fields", {}), where)
    for k in CHILDREN[cls]:
        if k.startswith("*"):
            kwargs[k[1:]], children = tuple(children), []
        elif children:
            kwargs[k] = children.pop(0)
        else:
            raise UsageError(f"a tbtc-ir {cls.__name__} node lacks its `{k}`")
    if children:
        raise UsageError(f"{where}: a {cls.__name__} node has {len(children)} children too many")
    check_kinds(cls, kwargs, where)
    span = doc.get("span")
    if isinstance(span, dict):
        try:
            kwargs["span"] = ir.Span(**span)
        except TypeError:
            raise UsageError(f"{where}: `span` must hold file, line, column, end_line and "
                             "end_column") from None
    if "label" in doc:
        if doc["label"] is not None and not isinstance(doc["label"], str):
            raise UsageError(f"{where}: `label` must be a name or null")
        kwargs["label"] = doc["label"]
    return cls(**kwargs)


def _decode_table(rows: list) -> list[Any]:
    """Version 2: the node of every row; a child is an earlier row."""
    if not isinstance(rows, list):
        raise UsageError("tbtc-ir `nodes` must be a list")
    if len(rows) > JSON_NODES:
        raise UsageError(f"spec too large: the tbtc-ir document has {len(rows):,} nodes "
                         f"(limit {JSON_NODES:,})")
    out: list[Any] = []
    for i, row in enumerate(rows):
        kids = row.get("children", []) if isinstance(row, dict) else None
        if not isinstance(kids, list) or not all(isinstance(c, int) and 0 <= c < i
                                                 for c in kids):
            raise UsageError(f"tbtc-ir node {i}: children must be IDs of earlier nodes")
        out.append(_decode(row, [out[c] for c in kids], f"tbtc-ir node {i}"))
    return out


def _decode_nested(root: dict) -> Any:
    """Version 1: a NODE holding its children's NODEs, decoded children first (no
    recursion: a version-1 document nests as deep as the spec)."""
    done: list[Any] = []
    stack: list[tuple[dict, bool]] = [(root, False)]
    while stack:
        doc, ready = stack.pop()
        kids = doc.get("children", []) if isinstance(doc, dict) else []
        if ready:
            values = done[len(done) - len(kids):] if kids else []
            del done[len(done) - len(kids):]
            done.append(_decode(doc, values))
        else:
            stack.append((doc, True))
            stack.extend((c, False) for c in reversed(kids))
    return done[0]


def _parse(text: str) -> Any:
    try:
        try:
            return json.loads(text)
        except RecursionError:           # a deep version-1 document: json nests per level
            return call_deep(json.loads, text)
    except (json.JSONDecodeError, RecursionError, TypeError, UnicodeDecodeError) as err:
        raise UsageError(f"not a tbtc-ir document: not valid JSON ({str(err)[:80]})") \
            from None


def spec_from_json(text: str) -> ir.Spec:
    """The :class:`ir.Spec` of a ``generate_json`` document (equal to the original): the
    data.  :func:`tbtc.loads_json` gives the :class:`tbtc.Spec` with its methods (this
    backend does not import the facade above it)."""
    doc = _parse(text)
    version = doc.get("version") if isinstance(doc, dict) else None
    if version not in (1, SCHEMA_VERSION) or doc.get("format") != "tbtc-ir":
        raise UsageError(f"not a tbtc-ir document of version 1 or {SCHEMA_VERSION}")
    signals, params = signal_decls(doc), param_values(doc)
    nodes = _decode_table(doc.get("nodes")) if version != 1 else []
    trees, seen = [], set()
    for k, t in enumerate(doc.get("trees") if isinstance(doc.get("trees"), list) else ()):
        name, root = (t.get("name"), t.get("root")) if isinstance(t, dict) else (None, None)
        if not isinstance(name, str) or not name or name in seen:
            raise UsageError(f"tbtc-ir tree {k}: `name` must be a new name")
        seen.add(name)
        if version == 1:
            node = _decode_nested(root) if isinstance(root, dict) else None
        else:
            ok = isinstance(root, int) and not isinstance(root, bool) and 0 <= root < len(nodes)
            node = nodes[root] if ok else None
        if not isinstance(node, ir.TREE_TYPES):
            raise UsageError(f"tbtc-ir tree {k} ({name}): `root` must be the ID of a tree node")
        bad = check_tree_size(name, node, None)
        if bad is not None:
            raise UsageError(bad.message, None, bad.hint)
        trees.append(ir.TreeDecl(name, node))
    if not trees:
        raise UsageError("a tbtc-ir document needs `trees`, a list of {name, root}")
    file = doc.get("file")
    return ir.Spec(signals, tuple(trees), params, file if isinstance(file, str) else None)
