"""Static ranges of formulas with past-time operators, for the online intervals.

:func:`tbtc.online.bounds.static_range` gives, for a formula without past operators,
[lo, hi] ∋ ρ(φ, s) on every non-empty trace s in the box, and e = ρ(φ, ε), which is also
its value at every position past the end.  With past operators a position past the end
still sees the real samples, so :func:`past_range` gives one range for *every* position
p of every trace, real or past the end: the operators select among their operands'
values at some positions or give their identity (±∞ for an empty window), and the
connectives are interval arithmetic.  Its e is the range's own low end, so the rules of
:mod:`tbtc.online.bounds` that hull a range with e stay sound.
"""
from __future__ import annotations

import math

from tbtc import ir
from tbtc.online.expr import Box
from tbtc.semantics import has_past

__all__ = ["past_range"]

INF = math.inf


def _every(node: ir.Formula, box: Box) -> tuple[float, float]:
    """A range of ρ(node, s, p) at every position p, real or past the end."""
    from tbtc.online.bounds import _connective_bounds, static_range
    if not has_past(node):
        lo, hi, e = static_range(node, box)
        return min(lo, e), max(hi, e)
    match node:
        case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
            kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
            out = _connective_bounds(node, [_every(c, box) for c in kids], min, max)
            return out if out is not None else (-INF, INF)
        case ir.Next(arg=phi):
            return _every(phi, box)
        case ir.Previous(arg=phi) | ir.Once(arg=phi) | ir.Eventually(arg=phi):
            lo, hi = _every(phi, box)
            return -INF, hi
        case ir.Historically(arg=phi) | ir.Always(arg=phi):
            lo, hi = _every(phi, box)
            return lo, INF
        case ir.Since(right=psi) | ir.Until(right=psi):
            return -INF, _every(psi, box)[1]
    return -INF, INF


def past_range(node: ir.Formula, box: Box) -> tuple[float, float, float]:
    """``(lo, hi, lo)``: ρ(φ, s, p) ∈ [lo, hi] at every position of every trace in the box."""
    lo, hi = _every(node, box)
    return lo, hi, lo
