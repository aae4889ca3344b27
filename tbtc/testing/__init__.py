"""Public hypothesis strategies for TBT specs and traces.

Users test their own backends, monitors and reward wrappers with them; tbtc's
own test suite checks every fast path against :mod:`tbtc.eval.reference` with
them.  Importing this package needs ``hypothesis`` (a ``dev`` extra).

>>> from hypothesis import given, settings, strategies as st
>>> from tbtc.testing import signals, specs, traces
>>> @settings(max_examples=5, deadline=None)
... @given(signals().flatmap(lambda s: st.tuples(specs(s), traces(s))))
... def test_trace_has_a_column_per_signal(case):
...     spec, columns = case
...     assert set(columns) == set(spec.signal_names)
>>> test_trace_has_a_column_per_signal()
"""
from __future__ import annotations

from tbtc.testing.strategies import (
    BOOL_NAMES,
    INT_NAMES,
    REAL_NAMES,
    expressions,
    formulas,
    signals,
    spec_and_trace,
    specs,
    traces,
    trees,
)

__all__ = [
    "REAL_NAMES", "INT_NAMES", "BOOL_NAMES",
    "signals", "expressions", "formulas", "trees", "specs", "traces", "spec_and_trace",
]
