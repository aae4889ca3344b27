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


# ------------------------------------------------------------------ option values
def one(setup, *extra):
    return args(setup, str(setup / "traces" / "bad.csv"), "--out", str(setup / "o.csv")) + \
        list(extra)


@pytest.mark.parametrize("value", ["0", "-5", "inf", "nan", "1e400", "abc"])
def test_margin_must_be_a_finite_number_above_0(setup, capsys, value):
    assert main(one(setup, "--margin", value)) == 2
    assert "--margin" in capsys.readouterr().err and not (setup / "o.csv").exists()


@pytest.mark.parametrize("value", ["0", "-1", "inf", "nan"])
def test_time_limit_must_be_a_finite_number_above_0(setup, capsys, value):
    assert main(one(setup, "--time-limit", value)) == 2
    assert "--time-limit" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["0", "-2", "1.5"])
def test_jobs_must_be_a_whole_number_of_at_least_1(setup, capsys, value):
    argv = args(setup, str(setup / "traces"), "--out", str(setup / "out"), "--jobs", value)
    assert main(argv) == 2 and "--jobs" in capsys.readouterr().err
    assert not (setup / "out").exists()


def test_an_out_that_cannot_be_written_is_refused_before_any_work(setup, capsys):
    assert main(one(setup, "--out", str(setup / "s.tbt" / "o.csv"))) == 2
    err = capsys.readouterr().err
    assert "is not a folder" in err and "repaired" not in err


# ------------------------------------------------------------------ hostile model files
LTI_SPEC = "signal p : real in [-10, 10]\nsignal v : real in [-10, 10]\ntbt main = F p > 2\n"


@pytest.mark.parametrize("content, status, fragment", [
    (b'{"signals": ["p", "v"], "A": [[1, NaN], [0, 1]], "B": [[0], [1]], "u_min": [-1], '
     b'"u_max": [1]}', 1, "NaN is not a finite number"),
    (b'{"signals": ["p", "v"], "A": [[1, 1], [0]], "B": [[0], [1]], "u_min": [-1], '
     b'"u_max": [1]}', 1, "row 1 of A"),
    (b"\xff\xfe\x00junk", 1, "not UTF-8"),
    (None, 2, "not a regular file"),                       # a FIFO
])
def test_a_hostile_lti_file_is_a_clear_error_before_any_solve(tmp_path, capsys, content, status,
                                                              fragment):
    import os

    (tmp_path / "s.tbt").write_text(LTI_SPEC)
    (tmp_path / "t.csv").write_text("p,v\n0,0\n0,0\n0,0\n")
    model = tmp_path / "m.json"
    if content is None:
        os.mkfifo(model)
    else:
        model.write_bytes(content)
    code = main(["repair", str(tmp_path / "s.tbt"), str(tmp_path / "t.csv"), "--model",
                 f"lti:{model}", "--out", str(tmp_path / "o.csv"), "--time-limit", "5"])
    err = capsys.readouterr().err
    assert code == status and fragment in err and "Traceback" not in err
    assert not (tmp_path / "o.csv").exists()


def test_a_grid_map_that_is_not_utf8_is_a_clear_error(setup, capsys):
    (setup / "map.txt").write_bytes(b"0000\n01\xff0\n")
    assert main(one(setup)) == 1
    assert "not UTF-8 text" in capsys.readouterr().err


# ------------------------------------------------------------------ folders: status, Ctrl-C
def test_a_folder_exits_with_the_worst_status_of_its_files():
    from tbtc.errors import RepairFailed, TraceError
    from tbtc.file_runner import BatchSummary, FileResult
    from tbtc.repair_cli import batch_status

    def summary(*kinds):
        return BatchSummary([FileResult(Path("i"), Path("o"), "failed" if k else "repaired",
                                        0.0, "e" if k else None, k) for k in kinds])
    assert batch_status(summary(None, None)) == 0
    assert batch_status(summary(None, RepairFailed)) == 3
    assert batch_status(summary(RepairFailed, TraceError)) == 1
    assert batch_status(summary(TraceError, ZeroDivisionError)) == 4


SLOW_SPEC = """signal x : real in [-50, 50]
signal y : real in [-50, 50]
tbt main = seq(F[0, 15] (x > 8 and y > 8), F[0, 15] (x < -8 and y < 8))
"""


def test_ctrl_c_stops_a_folder_prints_what_finished_and_leaves_no_partial_file(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "s.tbt").write_text(SLOW_SPEC)
    traces = tmp_path / "traces"
    traces.mkdir()
    rng = np.random.default_rng(0)
    for k in range(12):            # each a MILP that runs to its 1 s time limit, or close
        x, y = np.cumsum(rng.normal(0, 0.5, (2, 40)), axis=1)
        (traces / f"t{k:02d}.csv").write_text(
            "x,y\n" + "".join(f"{a:.3f},{b:.3f}\n" for a, b in zip(x, y)))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tbtc", "repair", str(tmp_path / "s.tbt"), str(traces),
         "--model", "integrator:v=1,dt=1", "--out", str(out), "--jobs", "2",
         "--time-limit", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        first = proc.stderr.readline()                 # the first progress line: 1 done
        assert first.startswith("repairing 1/12"), first
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        stdout, stderr = proc.communicate(timeout=30)
        stopped = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert stopped < 10
    assert "Traceback" not in stderr and "interrupted after" in stderr
    assert "total" in stdout                           # the table of the finished files
    finished = int(stderr.split("interrupted after ")[1].split()[0])
    assert 1 <= finished < 12
    names = sorted(p.name for p in out.iterdir())
    assert all(n.startswith("t") and n.endswith(".csv") for n in names), names  # no temporary
    spec = tbtc.loads(SLOW_SPEC)
    for n in names:                                    # every output is whole
        assert load_trace(out / n, spec.signals).length == 40
