"""Hypothesis profiles: `dev` (quick, the default) and `ci` (CI=true: the budgets the issues ask for).

Both suppress the health checks that judge how examples are generated (too slow, too large),
not whether a law holds: a random draw of the dev profile must not fail a fresh clone.  `ci` is
derandomized, so it uses no example database; `dev` keeps hypothesis's database in
.hypothesis/, which only replays examples that falsified a law.
"""
from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

_GENERATION = [HealthCheck.too_slow, HealthCheck.data_too_large]

settings.register_profile("dev", deadline=None, suppress_health_check=_GENERATION)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=_GENERATION)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
