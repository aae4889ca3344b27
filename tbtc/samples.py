"""One validator for samples (LANGUAGE.md §7): the rules of :mod:`tbtc.sample_rules`,
with the file, row and column of a :class:`~tbtc.errors.TraceError`.

Two entry points share the rule functions and so the wording of every message:
:func:`check_columns` (whole columns, vectorized: trace files and in-memory
traces, :class:`~tbtc.online.BatchMonitor`) and :class:`SampleReader` (one sample
at a time: ``tbtc monitor``'s stream, :class:`~tbtc.online.Monitor`, the RL
reward wrappers).  A message gives the value and the sample index, e.g.
``trace.csv, row 3, column 'n': 0.5 is not an integer (sample 1)``.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import json
import math

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError
from tbtc.sample_rules import SampleError, column_values, sample_values

__all__ = ["Rule", "rules", "check_columns", "SampleReader", "trace_error", "json_values"]

Rule = tuple[str, str, "float | None", "float | None"]
RowOf = Callable[[int], int]


def _json_int(text: str) -> int | str:
    # a longer one would meet Python's limit on int digits; kept as text, the rules say
    # "too large for a 64-bit float" and where
    return int(text) if len(text) <= 300 else text


def _json_float(text: str) -> float | str:
    value = float(text)
    return text if math.isinf(value) else value


def json_values(text: str) -> Any:
    """``json.loads`` for samples: a number beyond float64 stays text, so that the sample
    rules name it and its place; raises ``json.JSONDecodeError`` or ``RecursionError``."""
    return json.loads(text, parse_int=_json_int, parse_float=_json_float)


def rules(signals: Sequence[ir.SignalDecl]) -> tuple[Rule, ...]:
    """The rule tuple ``(name, kind, lo, hi)`` of every declared signal, in order.

    >>> rules([ir.SignalDecl("n", ir.SigType.INT, 0.0, 9.0)])
    (('n', 'int', 0.0, 9.0),)
    """
    out = []
    for s in signals:
        lo, hi = (None, None) if s.type is ir.SigType.BOOL or s.lo is None else (s.lo, s.hi)
        out.append((s.name, s.type.value, lo, hi))
    return tuple(out)


def trace_error(err: SampleError, source: str | None = None, row: int | None = None,
                sample: int | None = None) -> TraceError:
    """The :class:`TraceError` of a broken rule; ``sample`` stands for a missing index."""
    index = err.index if err.index is not None else sample
    message = err.message + (f" (sample {index})" if index is not None else "")
    return TraceError(message, file=source, row=row, column=err.column, hint=err.hint)


def check_columns(columns: Mapping[str, Any], signals: Sequence[ir.SignalDecl],
                  source: str | None = None, allow_out_of_bounds: bool = False,
                  row_of: RowOf | None = None, first: int = 0) -> dict[str, np.ndarray]:
    """Every declared signal's column, checked, as float64 (extra columns untouched).

    ``row_of`` maps a sample index to the row named in errors (default: index + 1);
    ``first`` is the index of the first sample, which errors add to the index they name
    (the columns are a piece of a longer trace).

    >>> x = ir.SignalDecl("x", ir.SigType.INT, 0.0, 9.0)
    >>> check_columns({"x": [1, 2.0]}, [x])["x"].tolist()
    [1.0, 2.0]
    >>> try:
    ...     check_columns({"x": [1, 0.5]}, [x], "t.csv")
    ... except TraceError as e:
    ...     print(e.diagnostics[0].message)
    t.csv, row 2, column 'x': 0.5 is not an integer (sample 1)
    """
    row_of = row_of or (lambda i: i + 1)
    out: dict[str, np.ndarray] = {}
    for decl, rule in zip(signals, rules(signals)):
        if decl.name not in columns:
            have = ", ".join(repr(c) for c in columns) or "none"
            raise TraceError(f"no column for signal {decl.name!r}; the trace's columns are: "
                             f"{have}", file=source, column=decl.name,
                             hint="every declared signal needs a column")
        try:
            out[decl.name] = column_values(columns[decl.name], rule, allow_out_of_bounds)
        except SampleError as err:
            row = row_of(err.index) if err.index is not None else None
            if err.index is not None:
                err.index += first
            raise trace_error(err, source, row) from None
    return out


class SampleReader:
    """Checks one sample at a time: ``values(sample) -> [float, ...]`` in signal order.

    ``sample`` is a mapping name → value or a sequence in ``signals`` order.

    >>> read = SampleReader([ir.SignalDecl("b", ir.SigType.BOOL)])
    >>> read.values({"b": "TRUE"}), read.values({"b": 0.0}), read.values(["1.00"])
    ([1.0], [0.0], [1.0])
    """

    def __init__(self, signals: Sequence[ir.SignalDecl], allow_out_of_bounds: bool = False,
                 extra: Sequence[str] = ()) -> None:
        self.rules = rules(signals) + tuple((n, "real", None, None) for n in extra)
        self.allow = allow_out_of_bounds
        self._bounds = [(lo, hi) for _, _, lo, hi in self.rules if lo is not None]
        self._bounded = [k for k, r in enumerate(self.rules) if r[2] is not None]

    def values(self, sample: Any, index: int | None = None, source: str | None = None,
               row: int | None = None) -> list[float]:
        """The sample's checked values; a broken rule is a TraceError at ``source``/``row``,
        naming the signal and (when given) the sample ``index``."""
        try:
            return sample_values(sample, self.rules, self.allow)
        except SampleError as err:
            raise trace_error(err, source, row, index) from None

    def inside(self, vals: Sequence[float]) -> bool:
        """Whether checked values lie within every declared bound (they may not, when
        out-of-bounds values are allowed)."""
        return all(lo <= vals[k] <= hi for k, (lo, hi) in zip(self._bounded, self._bounds))
