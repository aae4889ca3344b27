"""The function of each tree node, emitted children first, with its freeze horizon.

A tree is evaluated on absolute segments [lo, hi] (LANGUAGE.md §6).  Reads on
segments that end before their parent's (seq's first children, repeat, timeout)
go through a *kept* wrapper (``ev.keep``), which the monitor keeps across updates.
The freeze of a node is k such that ρ(T, [0, u]) = ρ(T, [0, k−1]) for every
u ≥ k − 1, when known; it is computed here from the children's, so no walk
recurses.
"""
from __future__ import annotations

import functools
import math

from tbtc import ir
from tbtc.codegen._emitter import TABLE_AT, Emitter
from tbtc.codegen._formulas import memoized
from tbtc.semantics import horizon

__all__ = ["emit_tree"]

Frozen = dict[ir.Tree, "int | None"]


@functools.singledispatch
def emit_tree(node: ir.Tree, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    """(the name of ``node``'s function, its freeze); children are in ``em``/``frozen``."""
    raise TypeError(f"not a tree node: {type(node).__name__}")


def _kept(node: ir.Tree, em: Emitter) -> str:
    """``node``'s function through ``ev.keep``: for reads on segments that end before
    their parent's (seq's first child, repeat, timeout), kept across monitor updates."""
    key = ("k", node)
    name = em.names.get(key)
    if name is None:
        child = em.tree(node)
        name = em.names[key] = em.fresh("k")
        em.define(name, f"def {name}(ev, lo, hi):\n    # {type(node).__name__}, kept\n"
                        f"    key = ({name!r}, lo, hi)\n    v = ev.keep.get(key)\n"
                        f"    if v is None:\n        v = ev.keep[key] = {child}(ev, lo, hi)\n"
                        f"    return v\n", [child])
    return name


def _calls(em: Emitter, names: list[str]) -> str:
    """The source of the tuple of ``names``' values on [lo, hi]."""
    if len(names) <= TABLE_AT:
        return "(" + "".join(f"{n}(ev, lo, hi), " for n in names) + ")"
    return f"tuple(c(ev, lo, hi) for c in {em.table(names)})"


@emit_tree.register
def _(node: ir.Leaf, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    h = horizon(node.formula)
    return em.fn(node.formula), None if h == math.inf else int(h) + 1


@emit_tree.register
def _(node: ir.Sequence, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    kids = [_kept(c, em) for c in node.children[:-1]] + [em.tree(node.children[-1])]
    rest = kids[-1]
    for child, first in reversed(list(zip(node.children, kids[:-1]))):   # nests to the right
        k = frozen[child]
        if k is None:
            rest = memoized(em, node, "t", f"_seq({first}, {rest}, ev, lo, hi)", [first, rest],
                            False)
        else:           # T1's value is fixed after k samples: the later splits are one max
            s = em.fresh("s")
            rest = memoized(em, node, "t", f"_seq_fixed({first}, {rest}, {k}, {s!r}, ev, lo, "
                            "hi)", [first, rest], False)
    return rest, None


@emit_tree.register
def _(node: ir.Fallback, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    kids = [em.tree(c) for c in node.children]
    item = em.fresh("t") + "_at"
    em.define(item, f"def {item}(ev, lo, hi):\n    # max_j ρ(Tj, [lo, hi])\n"
                    f"    return _max({_calls(em, kids)})\n", kids)
    name = em.fresh("t")
    return em.define(name, f"def {name}(ev, lo, hi):\n    # Fallback: max over the start, "
                           f"as a recursion over it\n"
                           f"    return _suffix({name!r}, {item}, _max2, ev, lo, hi, -INF)\n",
                     [item]), None


@emit_tree.register
def _(node: ir.Parallel, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    kids = [em.tree(c) for c in node.children]
    ks = [frozen[c] for c in node.children]
    freeze = None if any(k is None for k in ks) else max(ks)  # type: ignore[type-var]
    return memoized(em, node, "t", f"_par({node.m}, {_calls(em, kids)})", kids, False), freeze


@emit_tree.register
def _(node: ir.Timeout, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    child = _kept(node.child, em)
    name = em.fresh("t")
    inner = frozen[node.child]
    return em.define(name, f"def {name}(ev, lo, hi):\n    # Timeout[{node.t}]\n"
                           f"    return {child}(ev, lo, min(hi, lo + {node.t - 1}))\n",
                     [child]), node.t if inner is None else min(node.t, inner)


@emit_tree.register
def _(node: ir.Repeat, em: Emitter, frozen: Frozen) -> tuple[str, int | None]:
    child = _kept(node.child, em)
    power = em.fresh("t") + "_pow"
    em.define(power,
              f"def {power}(ev, k, lo, hi):\n"
              f"    # T^0 = +inf on the empty segment, -inf otherwise; T^k = seq(T, T^(k-1))\n"
              f"    if k == 0:\n        return INF if lo > hi else -INF\n"
              f"    key = ({power!r}, k, lo, hi)\n    v = ev.memo.get(key)\n    if v is None:\n"
              f"        v = ev.memo[key] = _seq({child}, lambda ev, l, u: {power}(ev, k - 1, l, "
              f"u), ev, lo, hi)\n    return v\n", [child])
    body = (f"_max({power}(ev, k, lo, hi) for k in "
            f"_repeat_counts({node.lo}, {node.hi!r}, lo, hi))")
    return memoized(em, node, "t", body, [power], False), None
