"""`tbtc eval`: the JSON contract of LANGUAGE.md §8 and bad traces (exit 1, never a traceback)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tbtc.cli import main
from tbtc.eval.reference import robustness as reference

ROOT = Path(__file__).resolve().parents[1]
GRID = str(ROOT / "specs" / "gridworld.tbt")
GOOD = str(ROOT / "examples" / "traces" / "gridworld_demo.csv")
BAD = str(ROOT / "examples" / "traces" / "gridworld_bad.csv")


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def spec_file(tmp_path):
    p = tmp_path / "s.tbt"
    p.write_text("signal x : real in [0, 10]\nsignal b : bool\nparam k = 5\n"
                 "tbt main = F x > k\ntbt always_b = G b\ntbt trivially = G[0, 3] true\n"
                 "tbt needs4 = G[0, 3] x > -1\n")
    return p


def test_json_object_has_exactly_the_contract_keys(capsys):
    code, out, _ = run(capsys, "eval", GRID, BAD, "--json")
    obj = json.loads(out)
    assert code == 0
    assert set(obj) == {"tree", "length", "robustness", "satisfied", "segments"}
    assert obj["tree"] == "main" and obj["length"] == 18
    assert obj["satisfied"] is False and obj["robustness"] < 0
    for seg in obj["segments"]:
        assert set(seg) == {"node", "lower", "upper", "robustness"}
        assert isinstance(seg["lower"], int) and isinstance(seg["upper"], int)


def test_json_robustness_equals_the_reference(capsys):
    import tbtc
    from tbtc.trace import load_trace

    spec = tbtc.load(GRID)
    for path in (GOOD, BAD):
        obj = json.loads(run(capsys, "eval", GRID, path, "--json")[1])
        trace = load_trace(path, spec.signals)
        assert obj["robustness"] == pytest.approx(reference(spec.tree(), trace, trace.length))
        assert obj["satisfied"] == (obj["robustness"] > 0)


def test_infinite_robustness_is_a_string(tmp_path, spec_file, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n2,1\n")
    obj = json.loads(run(capsys, "eval", str(spec_file), str(trace), "--json",
                         "--tree", "needs4")[1])
    assert obj["robustness"] == "-inf" and obj["satisfied"] is False   # needs 4 samples
    obj = json.loads(run(capsys, "eval", str(spec_file), str(trace), "--json",
                         "--tree", "trivially")[1])
    assert obj["robustness"] == "inf" and obj["satisfied"] is True     # true is +inf everywhere


def test_params_and_tree_selection(tmp_path, spec_file, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n7,0\n")
    assert json.loads(run(capsys, "eval", str(spec_file), str(trace), "--json")[1])[
        "robustness"] == 2.0
    assert json.loads(run(capsys, "eval", str(spec_file), str(trace), "--json", "-D", "k=8")[1])[
        "robustness"] == -1.0
    assert json.loads(run(capsys, "eval", str(spec_file), str(trace), "--json",
                          "--tree", "always_b")[1])["robustness"] == -1.0


def test_human_output_and_segments_table(capsys):
    code, out, _ = run(capsys, "eval", GRID, GOOD, "--segments")
    assert code == 0
    assert out.splitlines()[0].startswith("main: robustness 0.5 (satisfied) on 23 samples")
    assert "node" in out and "segment" in out


@pytest.mark.parametrize("argv,fragment", [
    (["--tree", "nope"], "no tree called `nope`"),
    (["-D", "k"], "-D expects name=value"),
    (["-D", "k=abc"], "is not a number"),
    (["-D", "zz=1"], "unknown param `zz`"),
    (["--alternatives", "-1"], "--alternatives"),
])
def test_usage_errors_exit_2(tmp_path, spec_file, capsys, argv, fragment):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n")
    code, _, err = run(capsys, "eval", str(spec_file), str(trace), *argv)
    assert code == 2 and fragment in err


@pytest.mark.parametrize("content,fragment", [
    ("x\n1\n", "b"),                         # a declared signal is missing
    ("x,b\n1,1\nabc,0\n", "abc"),            # not a number
    ("x,b\n1,1\nnan,0\n", "NaN"),
    ("x,b\n1,2\n", "b"),                     # bool must be 0/1/true/false
    ("x,b\n11,1\n", "--allow-out-of-bounds"),
    ("", "empty"),
])
def test_bad_traces_exit_1_with_a_message(tmp_path, spec_file, capsys, content, fragment):
    trace = tmp_path / "t.csv"
    trace.write_text(content)
    code, out, err = run(capsys, "eval", str(spec_file), str(trace))
    assert code == 1 and out == ""
    assert str(trace) in err and fragment.lower() in err.lower()


def test_out_of_bounds_is_accepted_on_request(tmp_path, spec_file, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n11,1\n")
    code, out, _ = run(capsys, "eval", str(spec_file), str(trace), "--allow-out-of-bounds",
                       "--json")
    assert code == 0 and json.loads(out)["robustness"] == 6.0


def test_missing_trace_file_and_unknown_format(tmp_path, spec_file, capsys):
    assert run(capsys, "eval", str(spec_file), str(tmp_path / "none.csv"))[0] == 2
    odd = tmp_path / "t.xlsx"
    odd.write_text("x")
    code, _, err = run(capsys, "eval", str(spec_file), str(odd))
    assert code in (1, 2) and ".csv" in err


def test_every_trace_format_gives_the_same_value(tmp_path, spec_file, capsys):
    xs, bs = [1.0, 7.0, 3.0], [1, 0, 1]
    (tmp_path / "t.csv").write_text("x,b\n" + "".join(f"{x},{b}\n" for x, b in zip(xs, bs)))
    (tmp_path / "t.json").write_text(json.dumps({"x": xs, "b": bs}))
    (tmp_path / "t.jsonl").write_text("".join(json.dumps({"x": x, "b": b}) + "\n"
                                              for x, b in zip(xs, bs)))
    np.savez(tmp_path / "t.npz", x=np.array(xs), b=np.array(bs, dtype=float))
    values = {json.loads(run(capsys, "eval", str(spec_file), str(tmp_path / f"t.{ext}"),
                             "--json")[1])["robustness"] for ext in ("csv", "json", "jsonl", "npz")}
    assert values == {2.0}


def test_no_traceback_from_the_console_script(tmp_path, spec_file):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n\"oops,0\n")
    proc = subprocess.run([sys.executable, "-m", "tbtc.cli", "eval", str(spec_file), str(trace)],
                          capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr


# --------------------------------------------------------------------- the NaN rule
@pytest.mark.parametrize("flags", [(), ("--json",), ("--segments",)])
def test_a_nan_predicate_is_a_located_error_exit_1_and_no_json(tmp_path, flags):
    """`seq(x > 0, sqrt(x) > 0)` on [1, -4] (issue 11): not "satisfied", not a bare NaN."""
    spec = tmp_path / "s.tbt"
    spec.write_text("signal x : real\ntbt main = seq(x > 0, sqrt(x) > 0)\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\n-4\n")
    proc = subprocess.run([sys.executable, "-m", "tbtc.cli", "eval", str(spec), str(trace),
                           *flags], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1 and proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert f"{spec}:2:23: error: sample 1: predicate `sqrt(x) > 0` is NaN" in proc.stderr
    assert "hint: sqrt of a negative number? guard it, e.g. sqrt(max(x, 0))" in proc.stderr


def test_check_exits_3_when_the_tree_is_violated(capsys):
    code, out, _ = run(capsys, "eval", GRID, BAD, "--check")
    assert code == 3 and "violated" in out


def test_check_exits_0_when_the_tree_is_satisfied(capsys):
    assert run(capsys, "eval", GRID, GOOD, "--check")[0] == 0


def test_check_with_json_still_prints_the_object(capsys):
    code, out, _ = run(capsys, "eval", GRID, BAD, "--check", "--json")
    assert code == 3 and json.loads(out)["satisfied"] is False


def test_without_check_a_violated_tree_exits_0(capsys):
    assert run(capsys, "eval", GRID, BAD)[0] == 0


def test_a_csv_with_a_header_and_no_rows_is_an_error(tmp_path, spec_file, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n")
    code, out, err = run(capsys, "eval", str(spec_file), str(trace))
    assert code == 1 and out == ""
    assert str(trace) in err and ("no samples" in err or "no rows" in err or "empty" in err)


def test_plot_to_a_folder_is_a_usage_error_before_evaluating(tmp_path, spec_file, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n")
    code, out, err = run(capsys, "eval", str(spec_file), str(trace), "--plot", str(tmp_path))
    assert code == 2 and out == "" and "it is a folder" in err and ".png" not in err


def test_a_written_plot_gets_the_umask_permissions(tmp_path, spec_file, capsys):
    import os
    import stat

    trace = tmp_path / "t.csv"
    trace.write_text("x,b\n1,1\n6,0\n")
    old = os.umask(0o077)
    try:
        assert main(["eval", str(spec_file), str(trace), "--plot", str(tmp_path / "p.png")]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "p.png").stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png", "s.tbt", "t.csv"]
