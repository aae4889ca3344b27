"""What every solver adapter shares: it declares its package and capabilities as constants."""
from __future__ import annotations

import importlib.util
from typing import ClassVar

__all__ = ["SolverAdapter"]


class SolverAdapter:
    NAME: ClassVar[str]
    REQUIRED_MODULES: ClassVar[tuple[str, ...]]
    MIP_CAPABLE: ClassVar[bool]
    QP_CAPABLE: ClassVar[bool]
    MIQP_CAPABLE: ClassVar[bool]

    @classmethod
    def importable(cls) -> bool:
        """Whether the solver's package is installed (a licence is checked only when solving)."""
        return all(importlib.util.find_spec(m) is not None for m in cls.REQUIRED_MODULES)
