"""Timestamps of a live stream: order, and the spec's period (LANGUAGE.md §11).

A monitor whose samples carry a time ``t`` checks each one against the one before:

* time must advance: a ``t`` equal to or below the previous one is an error;
* with the spec's ``period``, consecutive samples are one period apart (within 1e-9
  relative, as for a trace file's ``t``/``time`` column, :func:`tbtc.trace_data.check_period`).
  A step shorter than the period is an error; a longer one is a *gap* — an error by
  default (``on_gap="error"``), or with ``on_gap="hold"`` the last sample is repeated
  at each missing instant, which needs the gap to be a whole number of periods.

:meth:`Clock.advance` returns how many held samples go before the new one, and changes
nothing when it raises, so a refused sample leaves the monitor as it was.

>>> c = Clock(0.1, "hold")
>>> c.advance(0.0, 0), c.advance(0.1, 1), c.advance(0.4, 2)
(0, 0, 2)
"""
from __future__ import annotations

import math

from tbtc.errors import TraceError, UsageError

__all__ = ["Clock", "GAP_RULES"]

GAP_RULES = ("error", "hold")
_TOL = 1e-9


class Clock:
    """The last timestamp seen, and the rules a new one must follow."""

    def __init__(self, period: float | None, on_gap: str = "error") -> None:
        if on_gap not in GAP_RULES:
            raise UsageError(f"on_gap must be one of {', '.join(GAP_RULES)}, not {on_gap!r}")
        self.period, self.on_gap = period, on_gap
        self.last: float | None = None

    def advance(self, t: float, k: int) -> int:
        """Take the time of sample ``k``: the number of held samples to insert before it."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise TraceError(f"sample {k}: time {t!r} is not a number", column="t") from None
        if not math.isfinite(t):
            raise TraceError(f"sample {k}: time {t!r} is not a finite number", column="t")
        last = self.last
        if last is None:
            self.last = t
            return 0
        if t <= last:
            what = "goes backwards" if t < last else "does not advance"
            raise TraceError(f"sample {k}: time {what}, from {last:g} to {t:g}", column="t",
                             hint="samples must arrive in time order, one per instant")
        holds = 0
        p = self.period
        if p is not None:
            step = t - last
            periods = round(step / p)
            whole = periods >= 1 and abs(step - periods * p) <= _TOL * periods * p
            if not whole or periods > 1:
                if whole and self.on_gap == "hold":
                    holds = periods - 1
                else:
                    self._refuse(k, last, t, step, periods, whole)
        self.last = t
        return holds

    def _refuse(self, k: int, last: float, t: float, step: float, periods: int,
                whole: bool) -> None:
        p = self.period
        if step < p:
            raise TraceError(f"sample {k}: time goes from {last:g} to {t:g} (a step of "
                             f"{step:g} s), less than the spec's period of {p:g} s",
                             column="t", hint="send one sample per period")
        if whole:
            raise TraceError(f"sample {k}: a gap in time, from {last:g} to {t:g}: "
                             f"{periods - 1} sample(s) of period {p:g} s are missing",
                             column="t", hint="on_gap=\"hold\" repeats the last sample at each "
                             "missing instant")
        raise TraceError(f"sample {k}: time goes from {last:g} to {t:g} (a step of {step:g} s), "
                         f"not a whole number of periods of {p:g} s", column="t",
                         hint="resample the stream at the period, or set it with "
                         "-D period=...")
