"""Dynamics models for repair, from one place.

>>> from tbtc.models import Grid, Dubins, SingleIntegrator, LTI, parse_model
>>> Dubins(v=1.0, w=1.5, dt=0.1).signals
('x', 'y')
>>> parse_model("integrator:v=0.5,dt=0.1").v
0.5
>>> Product(Dubins(1.0, 1.5, 0.1, ("x1", "y1"), "heading1"),
...         Dubins(1.0, 1.5, 0.1, ("x2", "y2"), "heading2")).signals
('x1', 'y1', 'x2', 'y2')
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from tbtc.errors import UsageError
from tbtc.milp.dynamics import LTI, Dubins, Dynamics, Grid, SingleIntegrator
from tbtc.milp.model import Model
from tbtc.model_syntax import parse_model

__all__ = ["Dynamics", "Grid", "SingleIntegrator", "Dubins", "LTI", "Product", "parse_model"]


class Product:
    """Several agents in one repair: the product of models that govern disjoint signals.

    The product's feasible set is the Cartesian product of its factors' sets: the rows of
    each factor over its own signals, nothing coupling them (a coupling, such as keeping two
    robots apart, belongs in the spec, where the LP sees it).  So one LP repairs every
    agent's trace at once, e.g. two linearized Dubins robots ``(x1, y1)`` and ``(x2, y2)``.
    A factor's :meth:`~tbtc.milp.dynamics.Grid.domain` (finite states) is not carried over:
    the product of finite domains is not the per-signal list that repair's domain expects.
    """

    def __init__(self, *models: Dynamics) -> None:
        if len(models) < 1:
            raise UsageError("Product needs at least one model, e.g. Product(Dubins(...), "
                             "Dubins(...))")
        seen: dict[str, int] = {}
        for i, mdl in enumerate(models):
            for s in mdl.signals:
                if s in seen:
                    raise UsageError(f"models {seen[s]} and {i} of the product both govern "
                                     f"signal {s!r}; give each agent its own signals")
                seen[s] = i
        self.models = tuple(models)
        self.signals = tuple(seen)
        self.exact = any(getattr(mdl, "exact", False) for mdl in self.models)

    def project(self, found: Mapping[str, np.ndarray],
                original: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Each ``exact`` factor's rollout of its own signals (:meth:`Dubins.project`)."""
        out = dict(found)
        for mdl in self.models:
            if getattr(mdl, "exact", False):
                out.update(mdl.project(found, original))
        return out

    def around(self, point: Mapping[str, np.ndarray] | None, trust: float = 1.0,
               floor: float | None = None) -> "Product":
        """The product with each ``exact`` factor linearized around ``point``
        (:meth:`Dubins.around`)."""
        return Product(*(mdl.around(point, trust, floor) if getattr(mdl, "exact", False) else mdl
                         for mdl in self.models))

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        for mdl in self.models:
            mdl.constrain(m, states, original, length, free_start)

