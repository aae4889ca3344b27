"""The command line: exit codes and messages of check and fmt (LANGUAGE.md §8)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from budget import IN_CI

from tbtc.cli import main

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "specs").rglob("*.tbt"))


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_every_bundled_spec_checks(capsys):
    code, out, err = run(capsys, "check", *map(str, SPECS))
    assert code == 0, err
    assert out.count(": ok") == len(SPECS)


def test_check_error_has_file_line_col_source_and_caret(tmp_path, capsys):
    bad = tmp_path / "bad.tbt"
    bad.write_text("signal x : real\ntbt main = G y > 0\n")
    code, out, err = run(capsys, "check", str(bad))
    assert code == 1
    lines = err.splitlines()
    assert lines[0] == f"{bad}:2:14: error: unknown name `y`"
    assert lines[1] == "  tbt main = G y > 0"
    assert lines[2] == "               ^"
    assert lines[3].startswith("  hint: declare it")


def test_check_exit_codes(tmp_path, capsys):
    good = tmp_path / "good.tbt"
    good.write_text("signal x : real\ntbt main = G x > 0\n")
    assert run(capsys, "check", str(good))[0] == 0
    assert run(capsys, "check", str(tmp_path / "missing.tbt"))[0] == 2
    assert run(capsys, "check", str(tmp_path))[0] == 2
    syntax = tmp_path / "syntax.tbt"
    syntax.write_text("tbt main = G (\n")
    assert run(capsys, "check", str(good), str(syntax))[0] == 1


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["check"])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2
    assert main([]) == 2


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("tbtc ")
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0 and "check" in capsys.readouterr().out


def test_fmt_check_write_and_stdout(tmp_path, capsys):
    f = tmp_path / "messy.tbt"
    f.write_text("signal x:real\ntbt main=G[0,3](x>1)\n")
    code, out, err = run(capsys, "fmt", "--check", str(f))
    assert code == 1 and "would be reformatted" in err
    code, out, _ = run(capsys, "fmt", str(f))
    assert code == 0 and out == "signal x : real\ntbt main = G[0, 3] x > 1\n"
    assert f.read_text() == "signal x:real\ntbt main=G[0,3](x>1)\n"   # stdout mode writes nothing
    code, out, _ = run(capsys, "fmt", "--write", str(f))
    assert code == 0 and f.read_text() == "signal x : real\ntbt main = G[0, 3] x > 1\n"
    assert list(tmp_path.iterdir()) == [f]                             # no temp file left
    assert run(capsys, "fmt", "--check", str(f))[0] == 0


def test_fmt_of_broken_file_reports_and_keeps_it(tmp_path, capsys):
    f = tmp_path / "broken.tbt"
    f.write_text("tbt main = G x >\n")
    code, _, err = run(capsys, "fmt", "--write", str(f))
    assert code == 1 and "missing operand" in err and f.read_text() == "tbt main = G x >\n"


def test_console_script_prints_no_traceback(tmp_path):
    bad = tmp_path / "bad.tbt"
    bad.write_bytes(b"\xff\xfe not utf8")
    proc = subprocess.run([sys.executable, "-m", "tbtc.cli", "check", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "cannot read it" in proc.stderr


def test_compile_python_writes_a_standalone_module_equal_to_tbtc(tmp_path, capsys):
    import importlib.util

    import numpy as np

    import tbtc

    out = tmp_path / "gw.py"
    grid = str(ROOT / "specs" / "gridworld.tbt")
    assert main(["compile", grid, "--target", "python", "-o", str(out)]) == 0
    src = out.read_text()
    assert "import tbtc" not in src and "from tbtc" not in src
    mod_spec = importlib.util.spec_from_file_location("gw", out)
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    trace = {"x": np.array([0.0, 1, 2, 2, 2]), "y": np.array([0.0, 0, 0, 1, 2])}
    assert mod.robustness(trace) == tbtc.load(grid).robustness(trace)


def test_compile_json_and_usage_errors(tmp_path, capsys):
    import json

    grid = str(ROOT / "specs" / "gridworld.tbt")
    assert main(["compile", grid, "--target", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "tbtc-ir"
    assert main(["compile", grid, "--target", "python", "-o", str(tmp_path / "no" / "x.py")]) == 2
    assert main(["compile", grid, "--target", "python", "--tree", "nope"]) == 2


@pytest.mark.parametrize("target", ["mps", "lp"])
def test_compile_milp_writes_a_model_any_solver_reads(tmp_path, capsys, target):
    import highspy

    out = tmp_path / f"grid.{target}"
    grid = str(ROOT / "specs" / "gridworld.tbt")
    gmap = str(ROOT / "examples" / "maps" / "grid10.txt")
    # HiGHS needs 15-30 s for the 20-step model and about 1 s for 8 steps (same optimum)
    length = 20 if IN_CI else 8
    assert main(["compile", grid, "--target", target, "--length", str(length), "--model",
                 f"grid:{gmap}", "-o", str(out)]) == 0
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.readModel(str(out))
    h.run()
    assert h.modelStatusToString(h.getModelStatus()) == "Optimal"
    # max robustness over the free-start steps: stand on the goal, away from obstacles -> 0.5
    assert h.getInfo().objective_function_value == pytest.approx(-0.5)


def test_compile_milp_needs_length_model_and_file(tmp_path, capsys):
    grid = str(ROOT / "specs" / "gridworld.tbt")
    assert main(["compile", grid, "--target", "mps", "-o", str(tmp_path / "a.mps")]) == 2
    assert "--length N and --model" in capsys.readouterr().err
    assert main(["compile", grid, "--target", "mps", "--length", "5",
                 "--model", "grid:x.txt"]) == 2
