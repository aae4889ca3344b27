"""Static facts about formulas, in the convention some callers still use.

The facts themselves are defined once, in :mod:`tbtc.semantics`; here the horizon
is None when unbounded (``math.inf`` there).
"""
from __future__ import annotations

import math

from tbtc import ir
from tbtc.semantics import empty_robustness, horizon as _horizon

__all__ = ["empty_robustness", "horizon"]


def horizon(phi: ir.Formula) -> int | None:
    """H such that ρ(φ, σ^{[l,u]}) = ρ(φ, σ[l:]) whenever u − l ≥ H; None if unbounded."""
    h = _horizon(phi)
    return None if h == math.inf else int(h)
