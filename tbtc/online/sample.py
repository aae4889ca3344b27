"""The fast path of a monitor's input check, compiled per spec: one call for a ``dict`` sample.

:func:`compile_reader` builds (once, from the rule tuples of :mod:`tbtc.samples`) a
function that reads a ``dict`` sample and returns its values when every one is a
plain Python ``float`` or ``int``, or a numpy ``float64`` (an element of a numpy array),
that the rules of :mod:`tbtc.sample_rules` accept outright: finite, inside the declared
bounds, whole for an int signal, 0 or 1 for a bool signal.  Anything else — a missing name, a text, a bool, NaN, ±∞,
an out-of-bounds value — returns ``None``, and the monitor takes the careful path
of :class:`tbtc.samples.SampleReader`, which applies the same rules and says what
is wrong, so the fast path never has to explain anything and cannot accept more.
"""
from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from tbtc import ir
from tbtc.samples import Rule, rules

__all__ = ["compile_reader"]

_BIG = sys.float_info.max
Reader = Callable[[Mapping[str, float]], "list[float] | None"]


def _check(i: int, rule: Rule) -> list[str]:
    """Lines that make ``v<i>`` a float by the rules of ``rule``, or return ``None``: a
    float as it is, a numpy float64 or a float-sized int converted (both exactly as the
    careful path converts them), then the finite, bounds, whole and 0/1 tests."""
    _, kind, lo, hi = rule
    v = f"v{i}"
    lo = -_BIG if lo is None else max(lo, -_BIG)
    hi = _BIG if hi is None else min(hi, _BIG)
    test = f"not {lo!r} <= {v} <= {hi!r}"           # false for NaN and ±∞ too
    if kind == "bool":
        test = f"{v} != 0.0 and {v} != 1.0"
    elif kind == "int":
        test += f" or {v} % 1 != 0.0"
    return [f"if type({v}) is not float:",
            f"    if type({v}) is _f64 or type({v}) is int and {-_BIG!r} <= {v} <= {_BIG!r}:",
            f"        {v} = float({v})",
            "    else:",
            "        return None",
            f"if {test}:",
            "    return None"]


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
    lines = []
    for i, r in enumerate(table):
        lines += [f"v{i} = sample[{r[0]!r}]"] + _check(i, r)
    values = ", ".join(f"v{i}" for i in range(len(table)))
    source = "def read(sample):\n" + "".join(f"    {line}\n" for line in lines) + \
        f"    return [{values}]\n"
    scope: dict = {"_f64": np.float64}
    exec(compile(source, "<tbtc.online.sample>", "exec"), scope)   # noqa: S102 - our own text
    return scope["read"]
