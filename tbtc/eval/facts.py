"""Static facts about formulas: the value on the empty trace and the horizon.

ρ(φ, ε) is what every position past the end of a trace contributes
(LANGUAGE.md §6); the horizon H bounds how far φ looks ahead, so that
ρ(φ, σ^{[l,u]}) = ρ(φ, σ[l:]) whenever u − l ≥ H.
"""
from __future__ import annotations

import functools

import numpy as np

from tbtc import ir
from tbtc.dag import node_fact

__all__ = ["empty_robustness", "horizon"]

INF = np.inf


@node_fact          # a DAG: each shared node once (tbtc.dag)
def empty_robustness(phi: ir.Formula) -> float:
    """ρ(φ, ε): the value on the empty trace (and at every position past the end)."""
    return _empty(phi)


@functools.singledispatch
def _empty(phi: ir.Formula) -> float:
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@_empty.register
def _(phi: ir.BoolConst) -> float:
    return INF if phi.value else -INF


@_empty.register(ir.BoolVar)
@_empty.register(ir.Compare)
def _(phi) -> float:
    return -INF


@_empty.register
def _(phi: ir.Not) -> float:
    return -empty_robustness(phi.arg)


@_empty.register
def _(phi: ir.And) -> float:
    return min(empty_robustness(phi.left), empty_robustness(phi.right))


@_empty.register
def _(phi: ir.Or) -> float:
    return max(empty_robustness(phi.left), empty_robustness(phi.right))


@_empty.register
def _(phi: ir.Implies) -> float:
    return max(-empty_robustness(phi.left), empty_robustness(phi.right))


@_empty.register
def _(phi: ir.Iff) -> float:
    a, b = empty_robustness(phi.left), empty_robustness(phi.right)
    return min(max(-a, b), max(-b, a))


@_empty.register
def _(phi: ir.Next) -> float:
    return empty_robustness(phi.arg)


@_empty.register(ir.Eventually)
@_empty.register(ir.Always)
def _(phi) -> float:
    if phi.hi is None:                       # i ∈ [a, −1]: max ∅ / min ∅
        return -INF if isinstance(phi, ir.Eventually) else INF
    return empty_robustness(phi.arg)


@_empty.register
def _(phi: ir.Until) -> float:
    if phi.hi is None:
        return -INF
    right = empty_robustness(phi.right)
    return right if phi.lo == 0 else min(right, empty_robustness(phi.left))


@node_fact
def horizon(phi: ir.Formula) -> int | None:
    """H such that ρ(φ, σ^{[l,u]}) = ρ(φ, σ[l:]) whenever u − l ≥ H; None if unbounded."""
    return _horizon(phi)


@functools.singledispatch
def _horizon(phi: ir.Formula) -> int | None:
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@_horizon.register(ir.BoolConst)
@_horizon.register(ir.BoolVar)
@_horizon.register(ir.Compare)
def _(phi) -> int | None:
    return 0


@_horizon.register
def _(phi: ir.Not) -> int | None:
    return horizon(phi.arg)


@_horizon.register(ir.And)
@_horizon.register(ir.Or)
@_horizon.register(ir.Implies)
@_horizon.register(ir.Iff)
def _(phi) -> int | None:
    a, b = horizon(phi.left), horizon(phi.right)
    return None if a is None or b is None else max(a, b)


@_horizon.register
def _(phi: ir.Next) -> int | None:
    h = horizon(phi.arg)
    return None if h is None else h + 1


@_horizon.register(ir.Eventually)
@_horizon.register(ir.Always)
def _(phi) -> int | None:
    h = horizon(phi.arg)
    return None if h is None or phi.hi is None else h + phi.hi


@_horizon.register
def _(phi: ir.Until) -> int | None:
    a, b = horizon(phi.left), horizon(phi.right)
    return None if a is None or b is None or phi.hi is None else phi.hi + max(a, b)
