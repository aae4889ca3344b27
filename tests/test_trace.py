"""Trace loading, validation and writing (LANGUAGE.md §7) in tbtc.trace."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc import ir
from tbtc.errors import TraceError, UsageError
from tbtc.testing import signals, traces
from tbtc.trace import SUFFIXES, Trace, load_trace, validate, write_trace

X = ir.SignalDecl("x", ir.SigType.REAL, -5.0, 5.0)
N = ir.SignalDecl("n", ir.SigType.INT, 0.0, 10.0)
B = ir.SignalDecl("b", ir.SigType.BOOL)
FREE = ir.SignalDecl("u", ir.SigType.REAL)
SIGS = (X, N, B)
EXPECTED = {"x": [0.5, -1.0, 2.25], "n": [0.0, 3.0, 10.0], "b": [1.0, 0.0, 1.0]}


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error(path: Path, sigs=SIGS, **kw) -> TraceError:
    with pytest.raises(TraceError) as info:
        load_trace(path, sigs, **kw)
    return info.value


def assert_expected(tr: Trace) -> None:
    assert tr.length == 3
    for name, values in EXPECTED.items():
        assert tr[name].tolist() == values
        assert tr[name].dtype == np.float64


# --------------------------------------------------------------------- the Trace class
def test_trace_is_a_mapping_of_columns_with_a_length() -> None:
    tr = Trace.from_columns({"x": [1, 2, 3], "t": [0.0, 0.5, 1.0]})
    assert len(tr) == 2 and tr.length == 3
    assert tr.names == ("x", "t") and list(tr) == ["x", "t"]
    assert tr.source is None and "x" in tr and "y" not in tr
    assert tr["x"].dtype == np.float64


def test_trace_columns_are_read_only() -> None:
    tr = Trace.from_columns({"x": [1.0]})
    with pytest.raises(ValueError):
        tr["x"][0] = 2.0


def test_a_trace_copies_the_callers_arrays() -> None:
    mine = np.array([1.0, 2.0])
    tr = Trace.from_columns({"x": mine})
    mine[0] = 7.0
    assert mine.flags.writeable and tr["x"][0] == 1.0


def test_from_columns_validates_against_spec_signals() -> None:
    tr = Trace.from_columns({"x": [1.0], "n": [2], "b": [True], "t": [0.0]}, spec_signals=SIGS)
    assert tr.names == ("x", "n", "b", "t")
    with pytest.raises(TraceError, match="no column for signal 'n'"):
        Trace.from_columns({"x": [1.0]}, spec_signals=SIGS)


def test_from_columns_without_signals_needs_equal_lengths() -> None:
    with pytest.raises(TraceError, match="has 1 samples but column 'x' has 2"):
        Trace.from_columns({"x": [1.0, 2.0], "y": [1.0]})


def test_traces_compare_by_value() -> None:
    a = Trace.from_columns({"x": [1.0, 2.0]})
    assert a == Trace.from_columns({"x": np.array([1.0, 2.0])})
    assert a != Trace.from_columns({"x": [1.0, 3.0]})


# --------------------------------------------------------------------- formats
def test_csv_loads_with_extra_columns_and_bool_words(tmp_path: Path) -> None:
    path = write(tmp_path, "t.csv", "t,x,n,b,label\n0,0.5,0,TRUE,a\n1,-1,3,false,b\n"
                                    "2, 2.25 ,10,True,c\n")
    tr = load_trace(path, SIGS)
    assert_expected(tr)
    assert tr["t"].tolist() == [0.0, 1.0, 2.0]
    assert "label" not in tr and tr.source == str(path)


def test_numeric_csv_takes_the_fast_path(tmp_path: Path) -> None:
    tr = load_trace(write(tmp_path, "t.csv", "x,n,b\n0.5,0,1\n-1,3,0\n2.25,10,1\n"), SIGS)
    assert_expected(tr)


def test_npz_loads(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, x=np.array(EXPECTED["x"]), n=np.array([0, 3, 10]),
             b=np.array([True, False, True]))
    assert_expected(load_trace(path, SIGS))


def test_json_object_of_lists_loads(tmp_path: Path) -> None:
    data = {"x": [0.5, -1, 2.25], "n": [0, 3, 10], "b": [True, False, 1]}
    assert_expected(load_trace(write(tmp_path, "t.json", json.dumps(data)), SIGS))


def test_json_list_of_objects_loads(tmp_path: Path) -> None:
    rows = [dict(zip(EXPECTED, r)) for r in zip(*EXPECTED.values())]
    assert_expected(load_trace(write(tmp_path, "t.json", json.dumps(rows)), SIGS))


@pytest.mark.parametrize("suffix", [".jsonl", ".ndjson"])
def test_json_lines_load(tmp_path: Path, suffix: str) -> None:
    rows = [dict(zip(EXPECTED, r)) for r in zip(*EXPECTED.values())]
    text = "\n".join(json.dumps(r) for r in rows[:2]) + "\n\n" + json.dumps(rows[2]) + "\n"
    assert_expected(load_trace(write(tmp_path, "t" + suffix, text), SIGS))


@pytest.mark.parametrize("name, text", [
    ("e.csv", "x,n,b\n"), ("e.json", '{"x": [], "n": [], "b": []}'), ("e.json", "[]"),
    ("e.jsonl", ""),
])
def test_a_trace_file_with_no_rows_is_an_error(tmp_path: Path, name: str, text: str) -> None:
    e = error(write(tmp_path, name, text))
    assert "has no samples" in str(e) and e.file.endswith(name)


def test_unbounded_signal_accepts_any_finite_value(tmp_path: Path) -> None:
    assert load_trace(write(tmp_path, "u.csv", "u\n1e300\n"), [FREE])["u"][0] == 1e300


# --------------------------------------------------------------------- errors
def test_missing_signal_lists_the_columns(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.csv", "t,x,b\n0,1,1\n"))
    assert e.file.endswith("t.csv") and e.column == "n"
    assert "no column for signal 'n'" in str(e) and "'t', 'x', 'b'" in str(e)


@pytest.mark.parametrize("cell, message", [
    ("abc", "'abc' is not a number"), ("", "empty cell"), ("nan", "'nan' is not allowed"),
    ("1e999", "'1e999' is too large"), ("1_0", "'1_0' is not a number"),
    ("inf", "'inf' is not allowed"), ("-Infinity", "'-Infinity' is not allowed"),
    ("true", "'true' is not a number"),
])
def test_bad_csv_cell_names_file_line_and_column(tmp_path: Path, cell: str, message: str) -> None:
    e = error(write(tmp_path, "t.csv", f"x,n,b\n1,1,1\n{cell},2,0\n"))
    assert (e.row, e.column) == (3, "x")
    assert message in str(e) and "(sample 1)" in str(e)
    assert str(e).startswith(f"{tmp_path / 't.csv'}, row 3, column 'x': ")


@pytest.mark.parametrize("cell", ["2", "yes", "0.5", "-1"])
def test_bool_column_accepts_only_zero_one_true_false(tmp_path: Path, cell: str) -> None:
    e = error(write(tmp_path, "t.csv", f"x,n,b\n1,1,1\n1,1,{cell}\n"))
    assert (e.row, e.column) == (3, "b") and "0/1 or true/false" in str(e)


def test_int_column_rejects_fractions(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.csv", "x,n,b\n1,2.5,1\n"))
    assert (e.row, e.column) == (2, "n") and "2.5 is not an integer" in str(e)


def test_short_csv_row_is_an_error(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.csv", "x,n,b\n1,1,1\n1,1\n"))
    assert e.row == 3 and "has 2 cells but the header has 3 columns" in str(e)


def test_csv_line_numbers_count_blank_lines(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.csv", "x,n,b\n\n1,1,1\n\n9,1,1\n"))
    assert (e.row, e.column) == (5, "x") and "outside the bounds [-5, 5]" in str(e)


def test_unequal_json_columns_are_an_error(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.json", '{"x": [1, 2], "n": [1], "b": [0, 1]}'))
    assert e.column == "n" and "has 1 samples but column 'x' has 2" in str(e)


def test_unequal_npz_arrays_are_an_error(tmp_path: Path) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, x=np.zeros(3), n=np.zeros(2), b=np.zeros(3))
    assert error(path).column == "n"


def test_json_row_missing_a_signal_is_an_error(tmp_path: Path) -> None:
    text = '{"x": 1, "n": 1, "b": 1}\n{"x": 1, "b": 1}\n'
    e = error(write(tmp_path, "t.jsonl", text))
    assert (e.row, e.column) == (2, "n") and "has no value" in str(e)


def test_json_null_is_an_empty_cell(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.json", '{"x": [1, null], "n": [1, 1], "b": [0, 1]}'))
    assert (e.row, e.column) == (2, "x") and "empty cell" in str(e)


def test_json_nan_is_an_error(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.json", '[{"x": NaN, "n": 1, "b": 1}]'))
    assert (e.row, e.column) == (1, "x") and "NaN is not allowed" in str(e)


def test_bad_json_names_its_line(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.json", '{"x": [1,\n 2,,\n 3]}'))
    assert e.row == 2 and "not valid JSON" in str(e) and "line 2" in str(e)
    e = error(write(tmp_path, "t.jsonl", '{"x": 1, "n": 1, "b": 1}\n{"x": 1,\n'))
    assert e.row == 2 and "not valid JSON" in str(e)


def test_json_of_the_wrong_shape_is_an_error(tmp_path: Path) -> None:
    assert "object of lists or a list of objects" in str(error(write(tmp_path, "t.json", "3")))
    assert "expected a list" in str(error(write(tmp_path, "t.json", '{"x": 3}')))


@pytest.mark.parametrize("text", ["", "\n\n"])
def test_empty_csv_has_no_header(tmp_path: Path, text: str) -> None:
    assert "header of column names" in str(error(write(tmp_path, "t.csv", text)))


def test_duplicate_header_column_is_an_error(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.csv", "x,x,n,b\n1,1,1,1\n"))
    assert (e.row, e.column) == (1, "x") and "twice" in str(e)


def test_missing_file_is_an_error(tmp_path: Path) -> None:
    e = error(tmp_path / "none.csv")
    assert e.file.endswith("none.csv") and "no such file" in str(e)


def test_a_directory_is_not_a_trace_file(tmp_path: Path) -> None:
    (tmp_path / "d.csv").mkdir()
    assert "is a folder, not a trace file" in str(error(tmp_path / "d.csv"))


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads anything")
def test_unreadable_file_is_an_error(tmp_path: Path) -> None:
    path = write(tmp_path, "t.csv", "x\n1\n")
    path.chmod(0)
    assert "Permission denied" in str(error(path))


def test_not_an_npz_archive(tmp_path: Path) -> None:
    path = write(tmp_path, "t.npz", "x,y\n1,2\n")
    assert "not an NPZ archive" in str(error(path))


def test_unknown_suffix_lists_the_supported_ones(tmp_path: Path) -> None:
    e = error(write(tmp_path, "t.txt", "x\n1\n"))
    assert "'.txt'" in str(e) and all(s in str(e) for s in SUFFIXES)


def test_out_of_bounds_names_signal_row_value_and_bounds(tmp_path: Path) -> None:
    path = write(tmp_path, "t.csv", "x,n,b\n1,1,1\n1,11,1\n")
    e = error(path)
    assert (e.row, e.column) == (3, "n")
    assert "11.0 is outside the bounds [0, 10] of signal 'n'" in str(e)
    assert e.hint == "pass allow_out_of_bounds=True to accept it"
    assert load_trace(path, SIGS, allow_out_of_bounds=True)["n"][1] == 11.0


def test_validate_checks_in_memory_columns() -> None:
    tr = validate({"x": np.array([1.0, 2.0]), "n": [1, 2], "b": ["true", "0"]}, SIGS)
    assert tr.length == 2 and tr["b"].tolist() == [1.0, 0.0]
    with pytest.raises(TraceError, match="row 2, column 'x': 'a' is not a number"):
        validate({"x": [1.0, "a"], "n": [1, 2], "b": [0, 1]}, SIGS)
    with pytest.raises(TraceError, match="expected one value per sample"):
        validate({"x": np.zeros((2, 2)), "n": [1, 2], "b": [0, 1]}, SIGS)


# --------------------------------------------------------------------- writing
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_write_then_load_is_the_identity(tmp_path: Path, suffix: str) -> None:
    cols = {"t": [0.0, 0.1, 0.2], "x": [1 / 3, -2.5, 1e-9], "n": [0, 3, 10], "b": [1, 0, 1]}
    tr = Trace.from_columns(cols, spec_signals=SIGS)
    path = tmp_path / f"out{suffix}"
    write_trace(tr, path)
    assert load_trace(path, SIGS) == tr
    assert os.listdir(tmp_path) == [path.name]          # no temp file left behind


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_the_empty_trace_written_reads_back_as_no_samples(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"out{suffix}"
    write_trace({"x": [], "n": [], "b": []}, path)
    assert "has no samples" in str(error(path))


def test_write_like_copies_missing_columns_in_order(tmp_path: Path) -> None:
    original = Trace.from_columns({"t": [0.0, 1.0], "x": [1.0, 2.0]})
    path = tmp_path / "r.csv"
    write_trace({"x": [3.0, 4.0]}, path, like=original)
    assert path.read_text().splitlines()[0] == "t,x"
    tr = load_trace(path, [X])
    assert tr["t"].tolist() == [0.0, 1.0] and tr["x"].tolist() == [3.0, 4.0]


def test_write_replaces_an_existing_file(tmp_path: Path) -> None:
    path = write(tmp_path, "r.json", "old")
    write_trace({"x": [1.0]}, path)
    assert json.loads(path.read_text()) == {"x": [1.0]}


def test_write_to_an_unknown_suffix_or_missing_directory_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match="unknown trace format"):
        write_trace({"x": [1.0]}, tmp_path / "r.txt")
    with pytest.raises(UsageError, match="cannot write .* does not exist"):
        write_trace({"x": [1.0]}, tmp_path / "no" / "r.csv")


@settings(deadline=None, max_examples=30)
@given(signals(), st.sampled_from(SUFFIXES), st.data())
def test_every_generated_trace_round_trips_in_every_format(
        sigs: tuple[ir.SignalDecl, ...], suffix: str, data: st.DataObject) -> None:
    import tempfile

    cols = data.draw(traces(sigs, min_len=1, max_len=6))
    tr = validate(cols, sigs)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"t{suffix}"
        write_trace(tr, path)
        assert load_trace(path, sigs) == tr


# --------------------------------------------------------------------- performance
def test_a_million_row_csv_loads_whole(tmp_path: Path) -> None:
    """Every row and value of a 10^6-row file arrives (its speed: benchmarks/trace_csv.py)."""
    rng = np.random.default_rng(0)
    n = 1_000_000
    data = np.column_stack([np.arange(n) * 0.01, rng.uniform(-5, 5, n), rng.integers(0, 2, n)])
    path = tmp_path / "big.csv"
    with open(path, "w") as f:
        f.write("t,x,b\n")
        np.savetxt(f, data, delimiter=",", fmt=["%.2f", "%.6f", "%d"])
    tr = load_trace(path, [X, B])
    assert tr.length == n and tr.names == ("t", "x", "b")
    assert np.allclose(np.asarray(tr["x"]), np.round(data[:, 1], 6))
    assert np.array_equal(np.asarray(tr["b"]), data[:, 2])


@pytest.mark.parametrize("first", ["tbtc.trace_io", "tbtc.trace"])
def test_either_trace_module_may_be_imported_first(first):
    code = f"import {first}; from tbtc.trace import load_trace, write_trace; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


# ------------------------------------------------------- indexed signals (LANGUAGE.md §10)
_HX = [ir.SignalDecl(f"hx[{k}]", ir.SigType.REAL, -5.0, 5.0) for k in range(3)] + \
    [ir.SignalDecl("x", ir.SigType.REAL)]
_HX_VALUES = np.array([[0.5, 1.0, -1.5], [2.0, -2.5, 3.0]])


def _hx_columns(trace: Trace) -> np.ndarray:
    return np.stack([trace[f"hx[{k}]"] for k in range(3)], axis=1)


@pytest.mark.parametrize("name,write_file", [
    ("t.csv", lambda p: p.write_text("t,hx[0],hx[1],hx[2],x\n0,0.5,1,-1.5,7\n1,2,-2.5,3,8\n")),
    ("t.npz", lambda p: np.savez(p, hx=_HX_VALUES, x=np.array([7.0, 8.0]))),
    ("t.json", lambda p: p.write_text(json.dumps({"hx": _HX_VALUES.tolist(), "x": [7, 8]}))),
    ("r.json", lambda p: p.write_text(json.dumps(
        [{"hx": row.tolist(), "x": x} for row, x in zip(_HX_VALUES, [7, 8])]))),
    ("t.jsonl", lambda p: p.write_text("".join(
        json.dumps({"hx": row.tolist(), "x": x}) + "\n" for row, x in zip(_HX_VALUES, [7, 8])))),
])
def test_an_indexed_signal_is_columns_hx_k_or_one_2d_array(tmp_path, name, write_file):
    path = tmp_path / name
    write_file(path)
    trace = load_trace(path, _HX)
    assert np.array_equal(_hx_columns(trace), _HX_VALUES) and list(trace["x"]) == [7, 8]


@pytest.mark.parametrize("hx,message", [
    (np.zeros((2, 2)), "has shape (2, 2), expected (n, 3)"),
    (np.zeros(2), "has shape (2,), expected (n, 3)"),
    (np.zeros((2, 3, 1)), "has shape (2, 3, 1), expected (n, 3)"),
])
def test_an_indexed_array_of_the_wrong_shape_is_an_error_naming_it(tmp_path, hx, message):
    path = tmp_path / "t.npz"
    np.savez(path, hx=hx, x=np.zeros(2))
    with pytest.raises(TraceError) as info:
        load_trace(path, _HX)
    assert message in str(info.value) and info.value.column == "hx"


def test_a_missing_indexed_signal_names_its_first_element_and_the_array(tmp_path):
    path = write(tmp_path, "t.csv", "hx[0],hx[2],x\n1,2,3\n")
    with pytest.raises(TraceError) as info:
        load_trace(path, _HX)
    assert info.value.column == "hx[1]"
    with pytest.raises(TraceError) as info:
        validate({"x": [1.0]}, _HX)
    assert info.value.column == "hx[0]" and "no array 'hx' of shape (n, 3)" in str(info.value)


def test_an_indexed_array_is_checked_like_its_columns():
    with pytest.raises(TraceError) as info:
        validate({"hx": [[0.0, 9.0, 0.0]], "x": [1.0]}, _HX)
    assert info.value.column == "hx[1]" and info.value.row == 1
