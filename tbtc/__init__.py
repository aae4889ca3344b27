"""tbtc: a compiler for Temporal Behavior Trees over Signal Temporal Logic.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real\\ntbt main = G[0, 2] x > 0")
>>> spec.trees
['main']
"""
from __future__ import annotations

from tbtc.api import (Spec, evaluate, load, loads, loads_json, repair, robustness,
                      robustness_signal)
from tbtc.errors import (
    EncodingError,
    RepairFailed,
    SolverUnavailable,
    TbtCheckError,
    TbtError,
    TbtSyntaxError,
    TraceError,
    UsageError,
)

__version__ = "0.1.0"
__all__ = [
    "__version__", "load", "loads", "loads_json", "robustness", "robustness_signal", "evaluate",
    "repair", "Spec",
    "TbtError", "TbtSyntaxError", "TbtCheckError", "TraceError", "UsageError",
    "SolverUnavailable", "RepairFailed", "EncodingError",
]
