"""The function (or the atom) of each formula node, emitted children first.

Every function computes ρ(φ, [lo, hi]) by the rule of LANGUAGE.md §6 for its node
and memoizes it under (name, lo, hi); a formula's value on an empty segment is
ρ(φ, ε) whatever the bounds, so those read one key, (0, −1).

An ``and``/``or`` chain is one n-ary min/max: in ``(a or b) or c`` the inner ``or``
has one parent, of its own type, so it is a *link* (:func:`interior_links`) and
gets no function; the outer one reads the chain's leaves a, b, c.  min and max are
associative and no ρ is NaN (the NaN rule is checked on the atoms first), so the
n-ary value is the nested one, exactly.
"""
from __future__ import annotations

import functools

from tbtc import ir
from tbtc.codegen._emitter import TABLE_AT, Emitter
from tbtc.dag import children, walk
from tbtc.semantics import has_past, predicate

__all__ = ["emit_formula", "interior_links", "memoized"]

# ρ(e1 ~ e2) from a = e1, b = e2 as numpy source (the rule: tbtc.semantics)
_PREDICATE = {op: predicate(op, "{a}", "{b}", sub=lambda a, b: f"np.subtract({a}, {b})",
                            absolute=lambda d: f"np.abs({d})", neg=lambda d: f"np.negative({d})")
              for op in ir.Cmp}


def interior_links(root: ir.Node) -> frozenset[int]:
    """``id``s of the and/or nodes whose only parent is an and/or of the same type."""
    parents: dict[int, int] = {}
    same: set[int] = set()
    for node in walk(root):
        for c in children(node):
            parents[id(c)] = parents.get(id(c), 0) + 1
            # a node with past operators reads its operands position-wise (codegen._past)
            if isinstance(c, (ir.And, ir.Or)) and type(c) is type(node) and not has_past(node):
                same.add(id(c))
    return frozenset(i for i in same if parents[i] == 1)


def memoized(em: Emitter, node: object, prefix: str, body: str, calls: list[str],
             empty_is_one: bool) -> str:
    """A function of (ev, lo, hi) caching ``body`` under (name, lo, hi)."""
    name = em.fresh(prefix)
    norm = "    if lo > hi:\n        lo, hi = 0, -1\n" if empty_is_one else ""
    label = getattr(node, "label", None)
    comment = type(node).__name__ + (f" {label}" if label else "")
    return em.define(name, f"def {name}(ev, lo, hi):\n    # {comment}\n{norm}"
                           f"    key = ({name!r}, lo, hi)\n    v = ev.memo.get(key)\n"
                           f"    if v is None:\n        v = ev.memo[key] = {body}\n"
                           f"    return v\n", calls)


@functools.singledispatch
def emit_formula(node: ir.Formula, em: Emitter, folded: frozenset[int]) -> str | None:
    """The name of ``node``'s function, or None when it is an atom (``em.atomic``)."""
    raise TypeError(f"not a formula node: {type(node).__name__}")


@emit_formula.register
def _(node: ir.BoolConst, em: Emitter, folded: frozenset[int]) -> str | None:
    name = em.fresh("f")
    return em.define(name, f"def {name}(ev, lo, hi):\n"
                           f"    return {'INF' if node.value else '-INF'}\n")


@emit_formula.register
def _(node: ir.BoolVar, em: Emitter, folded: frozenset[int]) -> str | None:
    em.used.add(node.name)
    em.atomic[node] = em.atom_of[node] = em.atom(
        f"np.subtract(np.multiply(2.0, C[{node.name!r}]), 1.0)")
    return None


@emit_formula.register
def _(node: ir.Compare, em: Emitter, folded: frozenset[int]) -> str | None:
    text = _PREDICATE[node.op].format(a=em.expr[node.left], b=em.expr[node.right])
    em.atomic[node] = em.atom_of[node] = em.atom(text)
    return None


@emit_formula.register
def _(node: ir.Not, em: Emitter, folded: frozenset[int]) -> str | None:
    a = em.fn(node.arg)
    return memoized(em, node, "f", f"-{a}(ev, lo, hi)", [a], True)


def _links(node: ir.And | ir.Or, folded: frozenset[int]) -> list[ir.Formula]:
    """The leaves of the chain under ``node``, left to right."""
    out: list[ir.Formula] = []
    stack: list[ir.Formula] = [node.right, node.left]
    while stack:
        n = stack.pop()
        if id(n) in folded:
            stack.extend((n.right, n.left))     # type: ignore[union-attr]
        else:
            out.append(n)
    return out


def _junction(fold: str, pick: str, pick2: str):
    """min (``and``) or max (``or``) over the chain's leaves; its atoms are one atom."""
    def emit(node, em: Emitter, folded: frozenset[int]) -> str | None:
        leaves = list(dict.fromkeys(_links(node, folded)))      # min, max: idempotent
        atoms = [em.atomic[x] for x in leaves if x in em.atomic]
        rest = [em.fn(x) for x in leaves if x not in em.atomic]
        if len(atoms) > 1:
            k = em.atom(f"_fold({fold}, ({', '.join(f'a{j}' for j in atoms)},))")
            if not rest:
                em.atomic[node] = k
                return None
            rest.insert(0, em.atom_fn(k))
        elif atoms:
            rest.insert(0, em.atom_fn(atoms[0]))
        if len(rest) == 1:
            return rest[0]
        if len(rest) == 2:
            body = f"{pick2}({rest[0]}(ev, lo, hi), {rest[1]}(ev, lo, hi))"
        elif len(rest) <= TABLE_AT:
            body = f"{pick}(({', '.join(f'{r}(ev, lo, hi)' for r in rest)}))"
        else:
            body = f"{pick}(f(ev, lo, hi) for f in {em.table(rest)})"
        return memoized(em, node, "f", body, rest, True)
    return emit


emit_formula.register(ir.And, _junction("np.minimum", "_min", "_min2"))
emit_formula.register(ir.Or, _junction("np.maximum", "_max", "_max2"))


def _binary(template: str):
    def emit(node, em: Emitter, folded: frozenset[int]) -> str | None:
        a, b = em.fn(node.left), em.fn(node.right)
        return memoized(em, node, "f", template.format(a=f"{a}(ev, lo, hi)",
                                                       b=f"{b}(ev, lo, hi)"), [a, b], True)
    return emit


emit_formula.register(ir.Implies, _binary("_max2(-{a}, {b})"))
emit_formula.register(ir.Iff, _binary("_iff({a}, {b})"))


@emit_formula.register
def _(node: ir.Next, em: Emitter, folded: frozenset[int]) -> str | None:
    a = em.fn(node.arg)
    return memoized(em, node, "f", f"{a}(ev, lo + 1, hi)", [a], True)


def _suffix_call(em: Emitter, node: ir.Formula, kind: str, body: str, calls: list[str],
                 lo: int, empty: str) -> str:
    """The function of an unbounded operator: a recursion over the suffix start
    (``body`` with ``{name}``), shifted by ``lo`` when the window starts past 0."""
    key = (kind, node.arg if isinstance(node, (ir.Eventually, ir.Always))
           else (node.left, node.right))
    tail = em.names.get(key)
    if tail is None:
        tail = em.names[key] = em.fresh("f")
        em.define(tail, f"def {tail}(ev, lo, hi):\n    # {kind}: recursion over the suffix "
                        f"start\n    return {body.format(name=repr(tail))}\n", calls)
    if lo == 0:
        return tail
    name = em.fresh("f")
    return em.define(name, f"def {name}(ev, lo, hi):\n    # {type(node).__name__}[{lo}, inf]\n"
                           f"    return {tail}(ev, lo + {lo}, hi) if lo <= hi else {empty}\n",
                     [tail])


def _window(reduce: str):
    def emit(node, em: Emitter, folded: frozenset[int]) -> str | None:
        a = em.fn(node.arg)
        if node.hi is None:                     # O(1) amortized per (start, end)
            best, empty = ("_max2", "-INF") if reduce == "_max" else ("_min2", "INF")
            return _suffix_call(em, node, f"{type(node).__name__}[0, inf]",
                                f"_suffix({{name}}, {a}, {best}, ev, lo, hi, {empty})", [a],
                                node.lo, empty)
        body = (f"{reduce}({a}(ev, lo + i, hi) for i in "
                f"_positions({node.lo}, {node.hi!r}, hi - lo + 1))")
        return memoized(em, node, "f", body, [a], True)
    return emit


emit_formula.register(ir.Eventually, _window("_max"))
emit_formula.register(ir.Always, _window("_min"))


@emit_formula.register
def _(node: ir.Until, em: Emitter, folded: frozenset[int]) -> str | None:
    a, b = em.fn(node.left), em.fn(node.right)
    if node.hi is None:
        tail = _suffix_call(em, ir.Until(0, None, node.left, node.right), "Until[0, inf]",
                            f"_until_suffix({{name}}, {a}, {b}, ev, lo, hi)", [a, b], 0,
                            "-INF")
        if node.lo == 0:
            return tail
        return memoized(em, node, "f", f"_until_from({a}, {tail}, ev, lo, hi, {node.lo})",
                        [a, tail], True)
    return memoized(em, node, "f", f"_until({a}, {b}, ev, lo, hi, {node.lo}, {node.hi!r})",
                    [a, b], True)
