"""tbtc: a compiler for Temporal Behavior Trees over Signal Temporal Logic."""
from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["__version__"]
