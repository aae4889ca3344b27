"""Hypothesis profiles: `dev` (quick, the default) and `ci` (CI=true: the budgets the issues ask for)."""
from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.load_profile("ci" if os.environ.get("CI") else "dev")
