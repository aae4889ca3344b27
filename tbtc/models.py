"""Dynamics models for repair, from one place.

>>> from tbtc.models import Grid, Dubins, SingleIntegrator, LTI, parse_model
>>> Dubins(v=1.0, w=1.5, dt=0.1).signals
('x', 'y')
>>> parse_model("integrator:v=0.5,dt=0.1").v
0.5
"""
from __future__ import annotations

from tbtc.milp.dynamics import LTI, Dubins, Dynamics, Grid, SingleIntegrator
from tbtc.model_syntax import parse_model

__all__ = ["Dynamics", "Grid", "SingleIntegrator", "Dubins", "LTI", "parse_model"]
