"""Hostile trace files (issue 11 §3): each is a one-paragraph TraceError naming the file, never a
traceback, a hang or an exhausted memory."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tbtc import ir
from tbtc.cli import main
from tbtc.errors import TraceError
from tbtc.trace import load_trace
from tbtc.trace_io import MAX_TRACE_BYTES

SIGS = (ir.SignalDecl("x", ir.SigType.REAL), ir.SignalDecl("n", ir.SigType.INT))


def error(path: Path) -> TraceError:
    with pytest.raises(TraceError) as info:
        load_trace(path, SIGS)
    assert info.value.file == str(path) and "\n" not in str(info.value)
    return info.value


def write(tmp: Path, name: str, data: str | bytes) -> Path:
    path = tmp / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def test_deeply_nested_json_is_an_error(tmp_path: Path) -> None:
    assert "nested too deeply" in str(error(write(tmp_path, "d.json", "[" * 100_000)))
    assert "nested too deeply" in str(error(write(tmp_path, "d.jsonl", "[" * 100_000)))


@pytest.mark.parametrize("number, fragment", [
    ("1" * 5000, "a 5000-digit integer is too large"), ("1" + "0" * 400, "too large"),
    ("1e999", "'1e999' is too large"), ("-1e400", "too large"),
])
def test_numbers_beyond_float64_are_located_errors(tmp_path: Path, number: str,
                                                   fragment: str) -> None:
    e = error(write(tmp_path, "h.json", f'{{"x": [1, {number}], "n": [1, 1]}}'))
    assert fragment in str(e) and (e.row, e.column) == (2, "x")
    e = error(write(tmp_path, "h.csv", f"x,n\n1,1\n{number},1\n"))
    assert fragment in str(e) and (e.row, e.column) == (3, "x")


def test_json_true_for_an_int_signal_is_an_error(tmp_path: Path) -> None:
    e = error(write(tmp_path, "b.json", '{"x": [1], "n": [true]}'))
    assert "True is not a number" in str(e) and e.column == "n"


def test_a_structured_npz_array_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "s.npz"
    np.savez(path, x=np.zeros(2), n=np.zeros(2, dtype=[("a", "i4"), ("b", "f8")]))
    e = error(path)
    assert "has dtype" in str(e) and e.column == "n"


def test_an_object_npz_array_is_not_unpickled(tmp_path: Path) -> None:
    path = tmp_path / "o.npz"
    np.savez(path, x=np.zeros(2), n=np.array([1, {"evil": 1}], dtype=object))
    e = error(path)
    assert "Python objects" in str(e) and "not read" in str(e)


def test_a_corrupt_npz_member_is_an_error_not_raw_bytes(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("x.npy", b"1.5")
        z.writestr("n.npy", b"2")
    assert "not a valid .npy array" in str(error(path))
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("x.txt", b"1.5")
    assert "is not a .npy array" in str(error(path))
    path.write_bytes(b"PK\x03\x04garbage")
    assert "cannot read the NPZ archive" in str(error(path))


def test_a_bom_is_accepted_and_other_encodings_are_located(tmp_path: Path) -> None:
    assert load_trace(write(tmp_path, "b.csv", "\ufeffx,n\n1,2\n"), SIGS)["n"][0] == 2.0
    assert load_trace(write(tmp_path, "b.json", '\ufeff{"x": [1], "n": [2]}'), SIGS).length == 1
    e = error(write(tmp_path, "l.csv", b"x,n\n1,2\n\xe9,3\n"))
    assert "is not UTF-8 text" in str(e) and e.row == 3


def test_a_header_without_rows_has_no_samples(tmp_path: Path) -> None:
    assert "has no samples" in str(error(write(tmp_path, "e.csv", "x,n\n")))


def test_a_fifo_or_a_device_is_refused_without_reading(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "p.csv")
    assert "FIFO, not a regular file" in str(error(tmp_path / "p.csv"))
    os.symlink("/dev/zero", tmp_path / "z.csv")
    assert "device, not a regular file" in str(error(tmp_path / "z.csv"))


def test_a_file_above_the_size_limit_is_refused_before_reading(tmp_path: Path) -> None:
    path = tmp_path / "big.csv"
    with open(path, "wb") as f:
        f.truncate(MAX_TRACE_BYTES + 1)        # sparse: no disk, no memory
    assert "files of at most 1 GiB are read" in str(error(path))


@pytest.mark.parametrize("name, data", [
    ("d.json", "[" * 100_000), ("h.json", '{"x": [1e999], "n": [1]}'), ("e.csv", "x,n\n"),
    ("l.csv", b"x,n\n\xff,1\n"),
])
def test_eval_reports_hostile_traces_without_a_traceback(tmp_path: Path, capsys, name: str,
                                                         data: str | bytes) -> None:
    spec = write(tmp_path, "s.tbt", "signal x : real\nsignal n : int\ntbt main = G x > 0\n")
    assert main(["eval", str(spec), str(write(tmp_path, name, data))]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and name in err
