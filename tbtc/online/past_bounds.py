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


def past_range(node: ir.Formula, box: Box, static_range, connective_bounds
               ) -> tuple[float, float, float]:
    """``(lo, hi, lo)``: ρ(φ, s, p) ∈ [lo, hi] at every position of every trace in the box;
    ``static_range`` and ``connective_bounds`` are :mod:`tbtc.online.bounds`'s rules."""

    def every(phi: ir.Formula) -> tuple[float, float]:
        if not has_past(phi):
            lo, hi, e = static_range(phi, box)
            return min(lo, e), max(hi, e)
        match phi:
            case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                kids = (phi.arg,) if isinstance(phi, ir.Not) else (phi.left, phi.right)
                out = connective_bounds(phi, [every(c) for c in kids], min, max)
                return out if out is not None else (-INF, INF)
            case ir.Next(arg=a):
                return every(a)
            case ir.Previous(arg=a) | ir.Once(arg=a) | ir.Eventually(arg=a):
                return -INF, every(a)[1]
            case ir.Historically(arg=a) | ir.Always(arg=a):
                return every(a)[0], INF
            case ir.Since(right=b) | ir.Until(right=b):
                return -INF, every(b)[1]
        return -INF, INF

    lo, hi = every(node)
    return lo, hi, lo
