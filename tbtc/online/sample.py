"""The fast path of a monitor's input check, compiled per spec: one call for a ``dict`` sample.

:func:`compile_reader` builds (once, from the rule tuples of :mod:`tbtc.samples`) a
function that reads a ``dict`` sample and returns its values when every one is a
plain Python ``float`` or ``int`` that the rules of :mod:`tbtc.sample_rules`
accept outright: finite, inside the declared bounds, whole for an int signal, 0
or 1 for a bool signal.  Anything else — a missing name, a text, a bool, NaN, ±∞,
an out-of-bounds value — returns ``None``, and the monitor takes the careful path
of :class:`tbtc.samples.SampleReader`, which applies the same rules and says what
is wrong, so the fast path never has to explain anything and cannot accept more.
"""
from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence

from tbtc import ir
from tbtc.samples import Rule, rules

__all__ = ["compile_reader"]

_BIG = sys.float_info.max
Reader = Callable[[Mapping[str, float]], "list[float] | None"]


def _test(i: int, rule: Rule) -> str:
    _, kind, lo, hi = rule
    v = f"v{i}"
    plain = f"(type({v}) is float or type({v}) is int)"
    if kind == "bool":
        return f"{plain} and ({v} == 0 or {v} == 1)"
    lo = -_BIG if lo is None else max(lo, -_BIG)
    hi = _BIG if hi is None else min(hi, _BIG)
    whole = f" and {v} % 1 == 0" if kind == "int" else ""
    return f"{plain} and {lo!r} <= {v} <= {hi!r}{whole}"


def compile_reader(signals: Sequence[ir.SignalDecl]) -> Reader:
    """``read(sample) -> values in signal order``, or ``None`` for the careful path
    (a missing name raises ``KeyError``).

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 1]\\nsignal n : int\\ntbt main = x > 0")
    >>> read = compile_reader(spec.signals)
    >>> read({"x": 0.5, "n": 3}), read({"x": 2.0, "n": 3}), read({"x": 0.5, "n": 0.5})
    ([0.5, 3.0], None, None)
    """
    table = rules(signals)
    if not table:
        return lambda sample: []
    loads = [f"v{i} = sample[{r[0]!r}]" for i, r in enumerate(table)]
    tests = " and ".join(f"({_test(i, r)})" for i, r in enumerate(table))
    values = ", ".join(f"float(v{i})" for i in range(len(table)))
    source = ("def read(sample):\n    " + "\n    ".join(loads) +
              f"\n    if {tests}:\n        return [{values}]\n    return None\n")
    scope: dict = {}
    exec(compile(source, "<tbtc.online.sample>", "exec"), scope)   # noqa: S102 - our own text
    return scope["read"]
