"""Model files are untrusted input: every hostile grid map or LTI file is a clear error."""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tbtc.errors import ModelError, UsageError
from tbtc.milp.dynamics import LTI, Grid
from tbtc.milp.model_files import MAX_BYTES

GOOD = {"signals": ["p", "v"], "A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]],
        "u_min": [-1], "u_max": [1]}


def lti_json(tmp_path: Path, text: str | bytes) -> Path:
    f = tmp_path / "m.json"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    return f


@pytest.mark.parametrize("text, match", [
    ('{"signals": ["p", "v"], "A": [[1, NaN], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "NaN is not a finite number"),
    ('{"signals": ["p", "v"], "A": [[1, Infinity], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "Infinity is not a finite number"),
    ('{"signals": ["p", "v"], "A": [[1, 1e999], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', r"A\[0\]\[1\] is inf"),
    ('{"signals": ["p", "v"], "A": [[1, 1e300], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "at most 1e\\+15"),
    ('{"signals": ["p", "v"], "A": [[1, 0], [0]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "row 1 of A has 1 entries, row 0 has 2"),
    ('{"signals": ["p", "v"], "A": [[1, "2"], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', r"A\[0\]\[1\] is '2', not a number"),
    ('{"signals": ["p", "v"], "A": [[1, true], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "is True, not a number"),
    ('{"signals": ["p", "v"], "A": [[[1]], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     '"u_max": [1]}', "not a number"),
    ('{"signals": "pv", "A": [[1]], "B": [[0]], "u_min": [-1], "u_max": [1]}',
     "list of distinct signal names"),
    ('{"signals": ["p", "p"], "A": [[1]], "B": [[0]], "u_min": [-1], "u_max": [1]}',
     "list of distinct signal names"),
    ("[1, 2]", "lacks signals"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply|lacks"),
    ("{not json", "not valid JSON"),
])
def test_a_hostile_lti_json_is_a_model_error(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ModelError, match=match):
        LTI.from_file(lti_json(tmp_path, text))


@pytest.mark.parametrize("data", [b"\xff\xfe{", bytes(range(128, 256)) + b"\xff"],
                         ids=["bom-utf16", "high-bytes"])
def test_an_lti_file_that_is_not_utf8_is_a_model_error(tmp_path: Path, data: bytes) -> None:
    with pytest.raises(ModelError, match="not UTF-8"):
        LTI.from_file(lti_json(tmp_path, data))


def test_an_lti_file_over_the_size_limit_is_refused_unread(tmp_path: Path) -> None:
    f = tmp_path / "m.json"
    with open(f, "wb") as fh:
        fh.truncate(MAX_BYTES + 1)                   # sparse: no disk used
    with pytest.raises(ModelError, match="more than"):
        LTI.from_file(f)


@pytest.mark.parametrize("reader, name", [(LTI.from_file, "m.json"), (Grid.from_file, "m.txt")])
def test_a_fifo_is_refused_without_opening_it(tmp_path: Path, reader, name: str) -> None:
    fifo = tmp_path / name
    os.mkfifo(fifo)
    with pytest.raises(UsageError, match="not a regular file"):
        reader(fifo)                                 # opening it would block forever


def test_an_npz_with_a_member_that_is_not_an_array_is_a_model_error(tmp_path: Path) -> None:
    f = tmp_path / "m.npz"
    np.savez(f, **GOOD)
    with zipfile.ZipFile(f, "a") as z:
        z.writestr("junk", b"\x00" * 10)
    with pytest.raises(ModelError, match="'junk' is not a numpy array"):
        LTI.from_file(f)


@pytest.mark.parametrize("content", [b"not a zip at all", b"PK\x03\x04" + b"\x00" * 40])
def test_a_corrupt_npz_is_a_model_error(tmp_path: Path, content: bytes) -> None:
    f = tmp_path / "m.npz"
    f.write_bytes(content)
    with pytest.raises(ModelError, match="not a readable .npz"):
        LTI.from_file(f)


def test_an_npz_with_nan_is_a_model_error(tmp_path: Path) -> None:
    f = tmp_path / "m.npz"
    np.savez(f, **{**GOOD, "B": [[np.nan], [0.1]]})
    with pytest.raises(ModelError, match="finite"):
        LTI.from_file(f)


def test_the_lti_constructor_refuses_nan_too() -> None:
    with pytest.raises(ModelError, match="A has entries that are not finite"):
        LTI([[np.nan]], [[1.0]], [-1.0], [1.0], ("x",))


@pytest.mark.parametrize("data, match", [
    (b"01\n0\xff\n", "not UTF-8 text .byte 0xff on line 2"),
    (b"\x00\x01\x02", "unexpected"),
    (b"11\n11\n", "at least one free cell"),
])
def test_a_hostile_grid_map_is_a_model_error(tmp_path: Path, data: bytes, match: str) -> None:
    f = tmp_path / "m.txt"
    f.write_bytes(data)
    with pytest.raises(ModelError, match=match):
        Grid.from_file(f)


def test_a_grid_map_over_a_million_cells_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "m.txt"
    f.write_text(("0" * 1001 + "\n") * 1000)
    with pytest.raises(ModelError, match="more than 1000000 cells") as info:
        Grid.from_file(f)
    assert info.value.span is None                   # no 1001-character line echoed


def test_the_good_files_of_the_docs_still_read(tmp_path: Path) -> None:
    (tmp_path / "m.json").write_text(json.dumps(GOOD))
    np.savez(tmp_path / "m.npz", **GOOD)
    for name in ("m.json", "m.npz"):
        assert LTI.from_file(tmp_path / name).B.shape == (2, 1)
