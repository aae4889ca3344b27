"""Traces (LANGUAGE.md §7): named float64 columns of equal length, loaders and validation.

Formats, chosen by suffix: ``.csv`` (a header of column names, extra columns
such as ``t``/``time`` are kept but not validated), ``.npz`` (one 1-D array per
column), ``.json`` (an object of lists, or a list of objects) and ``.jsonl`` /
``.ndjson`` (one object per line).  A trace *file* with no samples is an error
(see :mod:`tbtc.trace_io`); the empty trace of the semantics is given as
in-memory columns of length 0.

Every problem is a :class:`~tbtc.errors.TraceError` naming the file, the row
and the column.  ``row`` is the row as the user finds it in the file: for CSV
and JSON lines it is the line number (the CSV header is line 1, so the first
sample is row 2); for JSON, NPZ and in-memory columns it is the 1-based
position in the list.  Messages about a value also give its ``sample`` index
(0-based, the time index of the semantics), e.g.
``trace.csv, row 3, column 'x': 'abc' is not a number (sample 1)``.
"""
from __future__ import annotations

from tbtc.trace_data import SUFFIXES, Trace, validate
from tbtc.trace_io import load_trace, write_trace

__all__ = ["Trace", "load_trace", "validate", "write_trace", "SUFFIXES"]
