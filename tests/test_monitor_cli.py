"""`tbtc monitor`: one flushed line per row as rows arrive; bad rows stop with their row number."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tbtc
from tbtc.cli import main
from tbtc.eval.reference import robustness as reference

ROOT = Path(__file__).resolve().parents[1]
GRID = str(ROOT / "specs" / "gridworld.tbt")
BAD = ROOT / "examples" / "traces" / "gridworld_bad.csv"


def test_every_printed_value_is_the_offline_value_of_that_prefix(capsys):
    assert main(["monitor", GRID, str(BAD)]) == 0
    header, *lines = capsys.readouterr().out.splitlines()
    assert header == "k,t,rho"                       # the trace has a t column
    spec = tbtc.load(GRID)
    data = np.genfromtxt(BAD, delimiter=",", names=True)
    assert len(lines) == len(data)
    for k, line in enumerate(lines):
        idx, t, value = line.split(",")
        assert float(t) == data["t"][k]
        cols = {"x": data["x"][:k + 1], "y": data["y"][:k + 1]}
        assert int(idx) == k and float(value) == pytest.approx(reference(spec.tree(), cols, k + 1))


def test_verdicts_never_flip_once_decided(capsys):
    assert main(["monitor", GRID, str(BAD), "--verdict"]) == 0
    header, *lines = capsys.readouterr().out.splitlines()
    assert header == "k,t,rho,verdict,lo,hi"
    verdicts = [line.split(",")[3] for line in lines]
    first = next(i for i, v in enumerate(verdicts) if v != "undecided")
    assert set(verdicts[first:]) == {"violated"}


def test_jsonl_input_by_suffix(tmp_path, capsys):
    f = tmp_path / "t.jsonl"
    f.write_text("".join(json.dumps({"x": x, "y": 0}) + "\n" for x in range(3)))
    assert main(["monitor", GRID, str(f)]) == 0
    assert capsys.readouterr().out.splitlines() == ["k,rho", "0,-17.5", "1,-16.5", "2,-15.5"]


def test_a_pipe_gets_each_answer_before_the_next_row_is_sent():
    proc = subprocess.Popen([sys.executable, "-m", "tbtc.cli", "monitor", GRID],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
    try:
        proc.stdin.write("x,y\n")
        answers = []
        for x in range(4):
            proc.stdin.write(f"{x},0\n")
            proc.stdin.flush()
            if x == 0:                                       # the header, with the first answer
                assert proc.stdout.readline().strip() == "k,rho"
            answers.append(proc.stdout.readline().strip())   # would block if not flushed
        proc.stdin.close()
        assert proc.wait(timeout=30) == 0
    finally:
        proc.kill()
    assert [a.split(",")[0] for a in answers] == ["0", "1", "2", "3"]


def test_a_bad_row_stops_with_exit_1_and_keeps_earlier_lines(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("x,y\n0,0\n1,0\n2,oops\n3,0\n")
    proc = subprocess.run([sys.executable, "-m", "tbtc.cli", "monitor", GRID, str(f)],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stdout.splitlines() == ["k,rho", "0,-17.5", "1,-16.5"]
    assert "row 4" in proc.stderr and "'y'" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("content,fragment", [
    ("x\n1\n", "no column for signal 'y'"),
    ("x,y\n1,2,3\n", "has 3 cells"),
    ("x,y\n1,inf\n", "'inf' is not allowed"),
])
def test_bad_input_messages(tmp_path, capsys, content, fragment):
    f = tmp_path / "t.csv"
    f.write_text(content)
    assert main(["monitor", GRID, str(f)]) == 1
    assert fragment in capsys.readouterr().err


def test_spec_monitor_api_matches_the_cli():
    spec = tbtc.load(GRID)
    mon = spec.monitor()
    values = [mon.update({"x": x, "y": 0.0}) for x in range(3)]
    assert values == [-17.5, -16.5, -15.5]


def test_a_nan_predicate_stops_with_exit_1_after_the_earlier_lines(tmp_path, capsys):
    spec = tmp_path / "s.tbt"
    spec.write_text("signal x : real\ntbt main = G[0, 1] log(x) > -1\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\n2\n-1\n4\n")
    assert main(["monitor", str(spec), str(trace)]) == 1
    out = capsys.readouterr()
    assert out.out.splitlines() == ["k,rho", "0,-inf", "1,1"]       # settled, yet sample 2 is checked
    assert "sample 2: predicate `log(x) > -1` is NaN" in out.err


def test_empty_stdin_says_no_samples_and_exits_1():
    proc = subprocess.run([sys.executable, "-m", "tbtc", "monitor", GRID], input="",
                          capture_output=True, text=True)
    assert proc.returncode == 1 and proc.stdout == ""
    assert "no samples on stdin" in proc.stderr and "Traceback" not in proc.stderr


def test_a_header_without_rows_says_no_samples(tmp_path, capsys):
    f = tmp_path / "t.csv"
    f.write_text("x,y\n")
    assert main(["monitor", GRID, str(f)]) == 1
    assert f"no samples in {f}" in capsys.readouterr().err


def test_an_empty_jsonl_file_says_no_samples(tmp_path, capsys):
    f = tmp_path / "t.jsonl"
    f.write_text("")
    assert main(["monitor", GRID, str(f)]) == 1
    assert "no samples" in capsys.readouterr().err


def test_past_operators_are_monitored_row_by_row(tmp_path, capsys):
    spec = tmp_path / "p.tbt"
    spec.write_text("signal req, ack : bool\ntbt main = G (req -> O[0, 2] ack)\n")
    trace = tmp_path / "p.csv"
    trace.write_text("req,ack\n0,1\n1,0\n0,0\n1,0\n")
    assert main(["monitor", str(spec), str(trace)]) == 0
    assert capsys.readouterr().out.split() == ["k,rho", "0,1", "1,1", "2,1", "3,-1"]


def test_a_past_leaf_after_the_first_sample_is_monitored_row_by_row(tmp_path, capsys):
    """H x > 0 under a seq after its first child looks back only to its own start."""
    spec = tmp_path / "q.tbt"
    spec.write_text("signal x : real\ntbt main = seq(x > 0, H x > 0)\n")
    trace = tmp_path / "q.csv"
    trace.write_text("x\n1\n2\n-1\n")
    assert main(["monitor", str(spec), str(trace)]) == 0
    assert capsys.readouterr().out.split() == ["k,rho", "0,-inf", "1,1", "2,1"]


@pytest.mark.parametrize("what", ["a text file", "an npz of other arrays", "a zip of other files"])
def test_a_checkpoint_path_holding_another_file_is_refused_and_left_alone(
        tmp_path, capsys, what) -> None:
    """``--checkpoint README.md`` says plainly what is wrong, and does not overwrite it."""
    import zipfile
    spec, trace = tmp_path / "s.tbt", tmp_path / "t.csv"
    spec.write_text("signal x : real in [0, 1]\ntbt main = G[0, 3] x > 0.5\n")
    trace.write_text("x\n0.25\n")
    path = tmp_path / "README.md"
    if what == "a text file":
        path.write_text("# a project\n")
    elif what == "an npz of other arrays":
        with open(path, "wb") as f:
            np.savez(f, weights=np.zeros(3))
    else:
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("notes.txt", "hello")
    before = path.read_bytes()
    code = main(["monitor", str(spec), str(trace), "--checkpoint", str(path)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and path.read_bytes() == before
    assert err.startswith(f"tbtc: error: {path} is not a tbtc monitor state file (a checkpoint is "
                          "the .npz file of a monitor's state that `tbtc monitor` writes)"), err
    assert "pickle" not in err and "Traceback" not in err
