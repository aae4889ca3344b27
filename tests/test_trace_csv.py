"""The CSV reader of tbtc.trace_csv, read a piece at a time, against the definitional
reading: every row through :mod:`csv`, then the sample rules on whole columns."""
from __future__ import annotations

import csv
import io
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc import ir, trace_csv
from tbtc.errors import TraceError
from tbtc.trace import Trace, load_trace, validate

X = ir.SignalDecl("x", ir.SigType.REAL, -5.0, 5.0)
N = ir.SignalDecl("n", ir.SigType.INT, 0.0, 10.0)
B = ir.SignalDecl("b", ir.SigType.BOOL)


def reference(text: str, signals, source: str) -> Trace:
    """The whole file through csv.reader, then :func:`validate` on its columns of text."""
    reader = csv.reader(io.StringIO(text.removeprefix("\ufeff"), newline=""))
    try:
        names = [c.strip() for c in next(r for r in reader if r)]
        rows, lines = [], []
        for row in reader:
            if row:
                if len(row) != len(names):
                    raise TraceError("cells", file=source, row=reader.line_num)
                rows.append(row)
                lines.append(reader.line_num)
    except csv.Error:
        raise TraceError("csv", file=source, row=reader.line_num) from None
    if not rows:
        raise TraceError("has no samples", file=source)
    return validate(dict(zip(names, map(list, zip(*rows)))), signals, source, False,
                    lambda i: lines[i])


def assert_same(got: Trace, want: Trace) -> None:
    assert (got.length, got.names) == (want.length, want.names)
    for name in want:                       # an undeclared column may hold NaN
        assert np.array_equal(got[name], want[name], equal_nan=True)


def outcome(read):
    try:
        return read()
    except TraceError as err:
        return err


CELLS = st.sampled_from(["0", "1", "-2.5", "3", " 4 ", "1e1", "+0.5", "10", "nan", "inf",
                         "1e999", "", "abc", "true", "FALSE", "1_0", '"2"', '"1,5"', "0.5"])
ENDS = st.sampled_from(["\n", "\n", "\n", "\r\n", "\n\n", "\r", "\n \n"])


@st.composite
def csv_texts(draw, columns: tuple[str, ...]) -> str:
    lines = [",".join(columns) + draw(ENDS)]
    for _ in range(draw(st.integers(0, 12))):
        width = draw(st.sampled_from([len(columns)] * 8 + [len(columns) - 1]))
        lines.append(",".join(draw(CELLS) for _ in range(width)) + draw(ENDS))
    return draw(st.sampled_from(["", "\ufeff", "\n"])) + "".join(lines)


@settings(deadline=None, max_examples=300)
@given(csv_texts(("t", "x", "label")), st.integers(1, 24), st.integers(1, 12),
       st.integers(1, 3))
def test_reading_in_pieces_is_reading_the_whole_file(text: str, piece: int, small: int,
                                                     batch: int) -> None:
    """One declared signal: the same trace, or the same first error (its row and message);
    with short rows, blank-looking lines and quotes in play, both fail or both succeed."""
    with tempfile.TemporaryDirectory() as d, pytest.MonkeyPatch.context() as mp:
        path = Path(d) / "t.csv"
        path.write_bytes(text.encode())
        mp.setattr(trace_csv, "PIECE", piece)
        mp.setattr(trace_csv, "SMALL", small)
        mp.setattr(trace_csv, "BATCH", batch)
        got = outcome(lambda: load_trace(path, [X]))
        want = outcome(lambda: reference(text, [X], str(path)))
    assert isinstance(got, TraceError) == isinstance(want, TraceError), (got, want)
    if not isinstance(want, TraceError):
        assert_same(got, want)
    elif want.column == "x":                        # a bad value, not a bad row
        assert (got.row, str(got)) == (want.row, str(want))


@settings(deadline=None, max_examples=100)
@given(csv_texts(("x", "n", "b")), st.integers(1, 12))
def test_reading_three_signals_in_pieces_agrees_on_success(text: str, piece: int) -> None:
    """Several declared signals: the same trace, or both an error (the one named first may
    differ: the pieces are checked in file order, the whole file signal by signal)."""
    with tempfile.TemporaryDirectory() as d, pytest.MonkeyPatch.context() as mp:
        path = Path(d) / "t.csv"
        path.write_bytes(text.encode())
        mp.setattr(trace_csv, "PIECE", piece)
        got = outcome(lambda: load_trace(path, [X, N, B]))
        want = outcome(lambda: reference(text, [X, N, B], str(path)))
    assert isinstance(got, TraceError) == isinstance(want, TraceError), (got, want)
    if not isinstance(want, TraceError):
        assert_same(got, want)


def test_a_bad_cell_in_a_late_piece_names_its_row_and_sample(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(trace_csv, "PIECE", 256)
    monkeypatch.setattr(trace_csv, "SMALL", 32)
    path = tmp_path / "t.csv"
    path.write_text("t,x\n" + "".join(f"{i},1\n" for i in range(500)) + "500,abc\n")
    with pytest.raises(TraceError) as info:
        load_trace(path, [X])
    assert (info.value.row, info.value.column) == (502, "x")
    assert "'abc' is not a number (sample 500)" in str(info.value)


def test_a_text_column_in_one_piece_is_dropped_from_the_whole_trace(tmp_path: Path,
                                                                     monkeypatch) -> None:
    monkeypatch.setattr(trace_csv, "PIECE", 16)
    path = tmp_path / "t.csv"
    path.write_text("x,label\n" + "1,2\n" * 40 + "1,stop\n" + "1,3\n" * 40)
    tr = load_trace(path, [X])
    assert tr.names == ("x",) and tr.length == 81


def test_a_header_line_longer_than_a_csv_field_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("x" * 200_000 + "\n1\n")
    with pytest.raises(TraceError, match="not valid CSV: field larger"):
        load_trace(path, [X])


JSON_VALUES = st.sampled_from(["1", "2.5", "-3", "true", '"abc"', "null", '"4"', "1e999", "[1]"])


@settings(deadline=None, max_examples=200)
@given(st.lists(st.dictionaries(st.sampled_from(["x", "t", "label"]), JSON_VALUES, min_size=1,
                                max_size=3), max_size=10),
       st.integers(1, 3), st.sampled_from(["\n", "\r\n", "\n\n"]))
def test_json_lines_read_in_batches_are_the_whole_file(objects, batch: int, end: str) -> None:
    """JSON lines are checked :data:`~tbtc.trace_csv.BATCH` objects at a time: the same trace
    as checking all of them at once, or both an error, in batches one no later in the file
    (all at once, a missing key anywhere is named before a bad value)."""
    import json as json_module

    lines = [json_module.dumps(o).replace('"<', "").replace('>"', "") for o in
             ({k: f"<{v}>" for k, v in obj.items()} for obj in objects)]
    text = end.join(lines) + end
    with tempfile.TemporaryDirectory() as d, pytest.MonkeyPatch.context() as mp:
        path = Path(d) / "t.jsonl"
        path.write_text(text)
        mp.setattr(trace_csv, "BATCH", batch)
        got = outcome(lambda: load_trace(path, [X]))
        mp.setattr(trace_csv, "BATCH", 10 ** 6)
        want = outcome(lambda: load_trace(path, [X]))
    assert isinstance(got, TraceError) == isinstance(want, TraceError), (got, want)
    if isinstance(want, TraceError):
        assert (got.row or 0) <= (want.row or 0), (got, want)
    else:
        assert_same(got, want)
