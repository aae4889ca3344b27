"""Example budgets for property tests: the CI figure when CI=true, a quick one otherwise.

The CI figures the issues set are kept as they set them: 2000 examples of fast ==
reference (test_offline: 1200 + 1000 with NaN), 1000 of online == offline (test_online),
600 of the print round trip (test_printer), 3000 of the fast parser against lark.  The
others were chosen by us, and cut to keep .ci/run under its 30 minutes on 2 cores: the
costliest halved, then those that still took 10 s or more in CI cut to 60 % (both on
2026-12-25; never below their dev figure): each law still sees 20-600 examples there.
"""
from __future__ import annotations

import os

__all__ = ["examples", "IN_CI"]

IN_CI = bool(os.environ.get("CI"))


def examples(ci: int, dev: int | None = None) -> int:
    """``ci`` examples in CI, else ``dev`` (default: a tenth of ``ci``, at least 20)."""
    if IN_CI:
        return ci
    return dev if dev is not None else max(20, ci // 10)
