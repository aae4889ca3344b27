"""The input check of one sample, compiled per spec: the whole fast path is one call.

:func:`compile_reader` builds (once, from the declarations) a function that reads a
``dict`` sample and says whether every value is a finite float inside its declared
bounds (bool signals: 0 or 1).  Any other outcome — a missing name, NaN, ±∞, an
out-of-bounds value — falls back to the careful, message-producing path of the
monitor, so the fast path never has to explain anything.
"""
from __future__ import annotations

import sys
from collections.abc import Callable, Mapping

from tbtc import ir

__all__ = ["compile_reader", "limits"]

_BIG = sys.float_info.max
Reader = Callable[[Mapping[str, float]], tuple[list[float], bool]]


def limits(spec: ir.Spec) -> list[tuple[float, float]]:
    """Declared bounds clipped to the finite floats, so that ±∞ and NaN fail ``lo <= v <= hi``."""
    return [(max(s.bounds[0], -_BIG), min(s.bounds[1], _BIG)) if s.bounds else (-_BIG, _BIG)
            for s in spec.signals]


def compile_reader(spec: ir.Spec) -> Reader:
    """``read(sample) -> (values in spec.signals order, all finite and in bounds)``.

    >>> import tbtc
    >>> read = compile_reader(tbtc.loads("signal x : real in [0, 1]\\ntbt main = x > 0"))
    >>> read({"x": 0.5}), read({"x": 2.0})
    (([0.5], True), ([2.0], False))
    """
    if not spec.signals:
        return lambda sample: ([], True)
    loads, tests = [], []
    for i, (s, (lo, hi)) in enumerate(zip(spec.signals, limits(spec))):
        loads.append(f"v{i} = float(sample[{s.name!r}])")
        if s.type is ir.SigType.BOOL:
            tests.append(f"(v{i} == 0.0 or v{i} == 1.0)")
        else:
            tests.append(f"({lo!r} <= v{i} <= {hi!r})")
    values = ", ".join(f"v{i}" for i in range(len(spec.signals)))
    source = ("def read(sample):\n    " + "\n    ".join(loads) +
              f"\n    return [{values}], {' and '.join(tests)}\n")
    scope: dict = {}
    exec(compile(source, "<tbtc.online.sample>", "exec"), scope)   # noqa: S102 - our own text
    return scope["read"]
