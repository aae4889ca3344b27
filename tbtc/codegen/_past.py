"""Formulas with past-time operators as position-wise functions (LANGUAGE.md §11).

Without past operators a formula's function reads ρ(φ, σ^{[lo, hi]}) and a position
is the start of a suffix (:mod:`tbtc.codegen._formulas`).  A past operator looks back
to the first position of its trace, so every node with one below it gets a function
``g(ev, base, hi, p)``: ρ(φ, σ^{[base, hi]}, p − base), memoized under (name, base, hi, p),
by the rule of its operator; a child without past operators is read through its suffix
function at the position (ρ(ψ, s, i) = ρ(ψ, s[i:])).  The node's suffix function, which
trees and parents without past operators call, is its value at the first position.
"""
from __future__ import annotations

from tbtc import ir
from tbtc.codegen._emitter import Emitter
from tbtc.semantics import formula_children, has_past

__all__ = ["emit_past", "PAST_PRELUDE"]

PAST_PRELUDE = '''

def _until_at(left, right, p, first, last):
    """max_{k∈[first, last]} min(right(k), min_{j∈[p, k−1]} left(j)), a running min."""
    run = _min(left(j) for j in range(p, first))
    best = -INF
    for k in range(first, last + 1):
        t = _min2(right(k), run)
        best = t if t > best else best
        run = _min2(run, left(k))
    return best


def _since_at(left, right, p, first, last):
    """max_{k∈[first, last]} min(right(k), min_{j∈[k+1, p]} left(j)), backwards."""
    if last < first:                 # no k: max ∅ (and no left(j) before position 0)
        return -INF
    run = _min(left(j) for j in range(last + 1, p + 1))
    best = -INF
    for k in range(last, first - 1, -1):
        t = _min2(right(k), run)
        best = t if t > best else best
        run = _min2(run, left(k))
    return best
'''


def _at(em: Emitter, child: ir.Formula, k: str) -> str:
    """Source of the child's value at position ``k`` of the trace [base, hi]."""
    if has_past(child):
        return f"{em.names[('p', child)]}(ev, base, hi, {k})"
    return f"{em.fn(child)}(ev, {k}, hi)"


def _calls(em: Emitter, node: ir.Formula) -> list[str]:
    from_kids = []
    for c in formula_children(node):
        from_kids.append(em.names[("p", c)] if has_past(c) else em.fn(c))
    return from_kids


def _first_past(node) -> str:
    return "base" if node.hi is None else f"max(base, p - {node.hi})"


def _body(node: ir.Formula, em: Emitter) -> str:
    a = lambda k, i=0: _at(em, formula_children(node)[i], k)  # noqa: E731
    match node:
        case ir.Not():
            return f"-{a('p')}"
        case ir.And():
            return f"_min2({a('p')}, {a('p', 1)})"
        case ir.Or():
            return f"_max2({a('p')}, {a('p', 1)})"
        case ir.Implies():
            return f"_max2(-{a('p')}, {a('p', 1)})"
        case ir.Iff():
            return f"_iff({a('p')}, {a('p', 1)})"
        case ir.Next():
            return a("p + 1")
        case ir.Eventually() | ir.Always():
            last = "hi" if node.hi is None else f"p + {node.hi}"
            pick = "_max" if isinstance(node, ir.Eventually) else "_min"
            return f"{pick}({a('k')} for k in range(p + {node.lo}, {last} + 1))"
        case ir.Until():
            last = "hi" if node.hi is None else f"p + {node.hi}"
            return (f"_until_at(lambda k: {a('k')}, lambda k: {a('k', 1)}, p, p + {node.lo}, "
                    f"{last})")
        case ir.Previous():
            return f"({a('p - 1')} if p - 1 >= base else -INF)"
        case ir.Once() | ir.Historically():
            pick = "_max" if isinstance(node, ir.Once) else "_min"
            return f"{pick}({a('k')} for k in range({_first_past(node)}, p - {node.lo} + 1))"
        case ir.Since():
            return (f"_since_at(lambda k: {a('k')}, lambda k: {a('k', 1)}, p, "
                    f"{_first_past(node)}, p - {node.lo})")
    raise TypeError(f"not a formula node: {type(node).__name__}")


def emit_past(node: ir.Formula, em: Emitter) -> str:
    """Emit ``node``'s position-wise function (its children's are emitted already) and its
    suffix function; returns the suffix function's name."""
    g = em.fresh("g")
    em.names[("p", node)] = g
    em.define(g, f"def {g}(ev, base, hi, p):\n    # {type(node).__name__}, position-wise\n"
                 f"    if base > hi:\n        base, hi, p = 0, -1, p - base\n"
                 f"    key = ({g!r}, base, hi, p)\n    v = ev.memo.get(key)\n"
                 f"    if v is None:\n        v = ev.memo[key] = {_body(node, em)}\n"
                 f"    return v\n", _calls(em, node))
    f = em.fresh("f")
    return em.define(f, f"def {f}(ev, lo, hi):\n    return {g}(ev, lo, hi, lo)\n", [g])
