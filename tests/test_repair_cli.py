"""`tbtc repair`: files and folders, outputs in the input's format, never over an input."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tbtc
from tbtc.cli import main
from tbtc.trace import load_trace

SPEC = """signal x, y : int in [0, 3]
let goal = abs(x - 3) + abs(y - 3) < 0.5
let wall = abs(x - 1) + abs(y - 1) < 0.5
tbt main = par[2](F G goal, G not wall)
"""
MAP = "0000\n0100\n0000\n0000\n"


@pytest.fixture
def setup(tmp_path):
    (tmp_path / "s.tbt").write_text(SPEC)
    (tmp_path / "map.txt").write_text(MAP)
    traces = tmp_path / "traces"
    traces.mkdir()
    # through the wall cell (1, 1) and stopping short of the goal
    (traces / "bad.csv").write_text("t,x,y\n0,0,0\n1,1,0\n2,1,1\n3,2,1\n4,3,1\n5,3,2\n6,3,2\n")
    (traces / "good.csv").write_text("t,x,y\n0,0,0\n1,1,0\n2,2,0\n3,3,0\n4,3,1\n5,3,2\n6,3,3\n")
    (traces / "short.csv").write_text("t,x,y\n0,0,0\n1,1,0\n")     # cannot reach (3, 3)
    return tmp_path


def args(setup, *rest):
    return ["repair", str(setup / "s.tbt"), *rest, "--model", f"grid:{setup / 'map.txt'}"]


def test_one_file_is_repaired_verified_and_written_with_its_columns(setup, capsys):
    out = setup / "fixed.csv"
    assert main(args(setup, str(setup / "traces" / "bad.csv"), "--out", str(out))) == 0
    assert "repaired" in capsys.readouterr().out
    assert out.read_text().splitlines()[0] == "t,x,y"
    spec = tbtc.loads(SPEC)
    fixed = load_trace(out, spec.signals)
    assert spec.robustness(fixed) > 0
    assert np.array_equal(fixed["t"], np.arange(7))
    assert (fixed["x"][0], fixed["y"][0]) == (0, 0)              # the start is kept


def test_infeasible_trace_exits_3_and_writes_nothing(setup, capsys):
    out = setup / "fixed.csv"
    assert main(args(setup, str(setup / "traces" / "short.csv"), "--out", str(out))) == 3
    assert "infeasible" in capsys.readouterr().out and not out.exists()


def test_a_folder_in_worker_processes_with_a_summary(setup, capsys):
    out = setup / "out"
    code = main(args(setup, str(setup / "traces"), "--out", str(out), "--jobs", "2"))
    captured = capsys.readouterr()
    assert code == 3                                              # short.csv: no repair
    assert sorted(p.name for p in out.iterdir()) == ["bad.csv", "good.csv"]
    assert "repaired       1" in captured.out and "unchanged      1" in captured.out
    assert "failed         1" in captured.out and "short.csv" in captured.out
    assert "repairing 3/3" in captured.err
    assert (out / "good.csv").read_text().splitlines()[1] == "0,0,0"


@pytest.mark.parametrize("extra,fragment", [
    (["--model", "grid:nowhere.txt"], "does not exist"),
    (["--model", "spaceship:v=1"], "unknown dynamics model"),
    (["--time-limit", "0"], "--time-limit"),
])
def test_usage_errors_exit_2(setup, capsys, extra, fragment):
    argv = args(setup, str(setup / "traces" / "bad.csv"), "--out", str(setup / "o.csv")) + extra
    assert main(argv) == 2 and fragment in capsys.readouterr().err


def test_inputs_are_never_overwritten_and_formats_are_kept(setup, capsys):
    bad = setup / "traces" / "bad.csv"
    before = bad.read_text()
    assert main(args(setup, str(bad), "--out", str(bad))) == 2
    assert "overwrite an input" in capsys.readouterr().err and bad.read_text() == before
    assert main(args(setup, str(bad), "--out", str(setup / "o.json"))) == 2
    assert "keep the input's format" in capsys.readouterr().err
