"""Static facts about formulas: the value on the empty trace and the horizon.

ρ(φ, ε) is what every position past the end of a trace contributes
(LANGUAGE.md §6); the horizon H bounds how far φ looks ahead, so that
ρ(φ, σ^{[l,u]}) = ρ(φ, σ[l:]) whenever u − l ≥ H.
"""
from __future__ import annotations

import functools

import numpy as np

from tbtc import ir

__all__ = ["empty_robustness", "horizon"]

INF = np.inf


@functools.singledispatch
def empty_robustness(phi: ir.Formula) -> float:
    """ρ(φ, ε): the value on the empty trace (and at every position past the end)."""
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@empty_robustness.register
def _(phi: ir.BoolConst) -> float:
    return INF if phi.value else -INF


@empty_robustness.register(ir.BoolVar)
@empty_robustness.register(ir.Compare)
def _(phi) -> float:
    return -INF


@empty_robustness.register
def _(phi: ir.Not) -> float:
    return -empty_robustness(phi.arg)


@empty_robustness.register
def _(phi: ir.And) -> float:
    return min(empty_robustness(phi.left), empty_robustness(phi.right))


@empty_robustness.register
def _(phi: ir.Or) -> float:
    return max(empty_robustness(phi.left), empty_robustness(phi.right))


@empty_robustness.register
def _(phi: ir.Implies) -> float:
    return max(-empty_robustness(phi.left), empty_robustness(phi.right))


@empty_robustness.register
def _(phi: ir.Iff) -> float:
    a, b = empty_robustness(phi.left), empty_robustness(phi.right)
    return min(max(-a, b), max(-b, a))


@empty_robustness.register
def _(phi: ir.Next) -> float:
    return empty_robustness(phi.arg)


@empty_robustness.register(ir.Eventually)
@empty_robustness.register(ir.Always)
def _(phi) -> float:
    if phi.hi is None:                       # i ∈ [a, −1]: max ∅ / min ∅
        return -INF if isinstance(phi, ir.Eventually) else INF
    return empty_robustness(phi.arg)


@empty_robustness.register
def _(phi: ir.Until) -> float:
    if phi.hi is None:
        return -INF
    right = empty_robustness(phi.right)
    return right if phi.lo == 0 else min(right, empty_robustness(phi.left))


@functools.singledispatch
def horizon(phi: ir.Formula) -> int | None:
    """H such that ρ(φ, σ^{[l,u]}) = ρ(φ, σ[l:]) whenever u − l ≥ H; None if unbounded."""
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@horizon.register(ir.BoolConst)
@horizon.register(ir.BoolVar)
@horizon.register(ir.Compare)
def _(phi) -> int | None:
    return 0


@horizon.register
def _(phi: ir.Not) -> int | None:
    return horizon(phi.arg)


@horizon.register(ir.And)
@horizon.register(ir.Or)
@horizon.register(ir.Implies)
@horizon.register(ir.Iff)
def _(phi) -> int | None:
    a, b = horizon(phi.left), horizon(phi.right)
    return None if a is None or b is None else max(a, b)


@horizon.register
def _(phi: ir.Next) -> int | None:
    h = horizon(phi.arg)
    return None if h is None else h + 1


@horizon.register(ir.Eventually)
@horizon.register(ir.Always)
def _(phi) -> int | None:
    h = horizon(phi.arg)
    return None if h is None or phi.hi is None else h + phi.hi


@horizon.register
def _(phi: ir.Until) -> int | None:
    a, b = horizon(phi.left), horizon(phi.right)
    return None if a is None or b is None or phi.hi is None else phi.hi + max(a, b)
