"""What one backend call gave, for differential tests under the NaN rule (LANGUAGE.md §6):
a value, or the error of a predicate NaN at a sample — which every backend must raise
alike (same sample, same message) where one does."""
from __future__ import annotations

import math
from collections.abc import Callable

from tbtc.errors import EvaluationError

__all__ = ["outcome", "agree", "check_restore", "through_npz"]

Outcome = tuple


def outcome(call: Callable[[], float]) -> Outcome:
    """``("value", v)``, or ``("nan", sample, stream, message)`` for the NaN rule's error
    (tbtc's :class:`EvaluationError` or a generated module's ``NanPredicateError``)."""
    try:
        return ("value", float(call()))
    except EvaluationError as err:
        return ("nan", err.sample, err.stream, str(err))
    except ValueError as err:
        if type(err).__name__ != "NanPredicateError":
            raise
        return ("nan", err.sample, None, str(err))


def agree(a: Outcome, b: Outcome, rel: float = 0.0) -> bool:
    """The same error, or values equal up to ``rel`` (±∞ exactly; NaN is never a value)."""
    if a[0] != b[0]:
        return False
    if a[0] == "nan":
        return a[1:] == b[1:]
    x, y = a[1], b[1]
    if math.isnan(x) or math.isnan(y):
        return False
    if math.isinf(x) or math.isinf(y):
        return x == y
    return abs(x - y) <= rel * max(1.0, abs(x), abs(y))


def check_restore(spec, data, cut: int, live) -> None:
    """Feed ``data[:cut]`` to the monitor ``live``, restore a copy from its state, and assert
    the two give the same outcome and interval on every later row (a NaN predicate, which
    ends a stream, ends the check)."""
    from tbtc.online import Monitor
    for row in data[:cut]:
        if outcome(lambda: live.update(row))[0] == "nan":
            return                         # a NaN predicate: the monitor stops there
    back = Monitor.restore(spec, live.state())
    for k, row in enumerate(data[cut:], cut + 1):
        a, b = outcome(lambda: live.update(row)), outcome(lambda: back.update(row))
        assert agree(a, b, 0.0), (k, a, b)
        if a[0] == "nan":
            return
        assert back.interval() == live.interval()


def through_npz(state: dict) -> dict:
    """What ``np.savez`` then ``np.load(allow_pickle=False)`` gives back."""
    import io

    import numpy as np
    buf = io.BytesIO()
    np.savez(buf, **state)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
