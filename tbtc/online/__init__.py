"""Incremental online monitors of TBTs (LANGUAGE.md §6 on every prefix).

>>> import tbtc
>>> from tbtc.online import make_monitor
>>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = F[0, 2] x > 0.5")
>>> mon = make_monitor(spec)
>>> [mon.update({"x": v}) for v in (0.25, 0.75)]
[-0.25, 0.25]
>>> mon.verdict
'satisfied'
"""
from __future__ import annotations

from tbtc.online.monitor import BatchMonitor, Monitor, make_monitor

__all__ = ["make_monitor", "Monitor", "BatchMonitor"]
