"""Example budgets for property tests: the CI figure when CI=true, a quick one otherwise."""
from __future__ import annotations

import os

__all__ = ["examples", "IN_CI"]

IN_CI = bool(os.environ.get("CI"))


def examples(ci: int, dev: int | None = None) -> int:
    """``ci`` examples in CI, else ``dev`` (default: a tenth of ``ci``, at least 20)."""
    if IN_CI:
        return ci
    return dev if dev is not None else max(20, ci // 10)
