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


def test_usage_errors_exit_2_and_main_returns_instead_of_exiting(capsys):
    assert main(["check"]) == 2
    assert main(["frobnicate"]) == 2
    assert main([]) == 2


def test_version_and_help_return_0(capsys):
    assert main(["--version"]) == 0 and capsys.readouterr().out.startswith("tbtc ")
    assert main(["--help"]) == 0 and "check" in capsys.readouterr().out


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


# ------------------------------------------------------------------ files tbtc writes
SIMPLE = "signal x : real in [0, 10]\ntbt main = F x > 5\n"


@pytest.fixture
def simple(tmp_path):
    spec = tmp_path / "s.tbt"
    spec.write_text(SIMPLE)
    return spec


def test_compiled_files_get_the_permissions_of_the_umask(tmp_path, simple, capsys):
    import os
    import stat

    old = os.umask(0o022)
    try:
        for target in ("python", "gym", "json"):
            out = tmp_path / f"m_{target}.out"
            assert main(["compile", str(simple), "--target", target, "-o", str(out)]) == 0
            assert stat.S_IMODE(out.stat().st_mode) == 0o644
    finally:
        os.umask(old)


def test_fmt_write_keeps_the_mode_of_the_file(tmp_path, capsys):
    import stat

    f = tmp_path / "messy.tbt"
    f.write_text("signal x:real\ntbt main=G x>1\n")
    f.chmod(0o640)
    assert main(["fmt", "--write", str(f)]) == 0
    assert stat.S_IMODE(f.stat().st_mode) == 0o640


@pytest.mark.parametrize("where, fragment", [
    (lambda d: d, "it is a folder"),
    (lambda d: d / "none" / "m.py", "does not exist"),
    (lambda d: d / "s.tbt" / "m.py", "is not a folder"),
    (lambda d: Path("/proc/tbtc-test/m.py"), "does not exist"),
])
def test_an_output_that_cannot_be_written_is_a_usage_error_naming_it(simple, capsys, where,
                                                                    fragment):
    out = where(simple.parent)
    code, _, err = run(capsys, "compile", str(simple), "--target", "python", "-o", str(out))
    assert code == 2 and fragment in err and repr(str(out)) in err
    assert "Traceback" not in err and ".tmp" not in err


def test_compile_milp_checks_the_output_before_encoding(simple, capsys):
    code, _, err = run(capsys, "compile", str(simple), "--target", "mps", "--length", "5",
                       "--model", "integrator:v=1,dt=1,signals=x", "-o", str(simple.parent))
    assert code == 2 and "it is a folder" in err


@pytest.mark.parametrize("length", ["0", "-3", "x"])
def test_compile_length_must_be_a_whole_number_of_at_least_1(simple, capsys, length):
    code, _, err = run(capsys, "compile", str(simple), "--target", "mps", "--length", length,
                       "--model", "integrator:v=1,dt=1,signals=x", "-o", "m.mps")
    assert code == 2 and "--length" in err


# ------------------------------------------------------------------ compile and hostile paths
HOSTILE_NAMES = ["back\\Nslash\\x41", 'three """ quotes', "it's", "new\nline", "tab\tand\x07bell",
                 "ünïcödé ρ"]


@pytest.mark.parametrize("name", HOSTILE_NAMES)
@pytest.mark.parametrize("target", ["python", "gym"])
def test_a_module_compiled_from_a_hostile_path_imports_and_names_it(tmp_path, capsys, name,
                                                                   target):
    import importlib.util

    folder = tmp_path / name
    folder.mkdir()
    spec = folder / "s.tbt"
    spec.write_text(SIMPLE)
    out = tmp_path / "m.py"
    assert main(["compile", str(spec), "--target", target, "-o", str(out)]) == 0
    mod_spec = importlib.util.spec_from_file_location("m", out)
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    assert str(spec) in mod.__doc__
    assert mod.robustness({"x": [1.0, 7.0]}) == 2.0


def test_a_spec_path_that_is_not_utf8_compiles_to_python_and_json(tmp_path, capsys):
    import json
    import os

    raw = os.fsencode(tmp_path) + b"/\xff.tbt"
    with open(raw, "w") as f:
        f.write(SIMPLE)
    spec = os.fsdecode(raw)
    for target in ("python", "json"):
        out = tmp_path / f"m.{target}"
        assert main(["compile", spec, "--target", target, "-o", str(out)]) == 0
    compile(out.with_suffix(".python").read_text(encoding="utf-8"), "m", "exec")
    assert json.loads((tmp_path / "m.json").read_text(encoding="utf-8"))["file"] == spec


# ------------------------------------------------------------------ exit statuses
def test_a_missing_spec_is_status_2_in_every_subcommand(tmp_path, capsys):
    gone = str(tmp_path / "none.tbt")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\n")
    for argv in (["check", gone], ["fmt", gone], ["eval", gone, str(trace)],
                 ["monitor", gone, str(trace)], ["compile", gone, "--target", "json"],
                 ["repair", gone, str(trace), "--model", "integrator:v=1,dt=1,signals=x",
                  "--out", str(tmp_path / "o.csv")]):
        assert main(argv) == 2, argv


def test_a_missing_or_folder_trace_is_status_2_in_every_subcommand(tmp_path, simple, capsys):
    for trace in (str(tmp_path / "none.csv"), str(tmp_path)):
        for argv in (["eval", str(simple), trace], ["monitor", str(simple), trace]):
            assert main(argv) == 2, argv
    assert main(["repair", str(simple), str(tmp_path / "none.csv"), "--model",
                 "integrator:v=1,dt=1,signals=x", "--out", str(tmp_path / "o.csv")]) == 2


def test_a_malformed_trace_is_status_1_in_every_subcommand(tmp_path, simple, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\noops\n")
    assert main(["eval", str(simple), str(trace)]) == 1
    assert main(["monitor", str(simple), str(trace)]) == 1
    assert main(["repair", str(simple), str(trace), "--model", "integrator:v=1,dt=1,signals=x",
                 "--out", str(tmp_path / "o.csv")]) == 1


def test_a_bug_is_one_paragraph_with_status_4_not_a_traceback(simple, capsys, monkeypatch):
    import tbtc.cli

    def broken(args):
        raise ZeroDivisionError("boom")
    monkeypatch.setattr(tbtc.cli, "cmd_check", broken)
    code, _, err = run(capsys, "check", str(simple))
    assert code == 4 and "internal error: ZeroDivisionError: boom" in err
    assert "Traceback" not in err and "TBTC_DEBUG" in err


def test_the_exit_status_table_covers_every_error_class():
    import tbtc.errors as errors
    from tbtc.exit_status import ExitStatus, status_of

    expected = {"TbtSyntaxError": 1, "TbtCheckError": 1, "TraceError": 1, "EncodingError": 1,
                "ModelError": 1, "EvaluationError": 1, "UsageError": 2,
                "SolverUnavailable": 2, "RepairFailed": 3}
    for name in errors.__all__:
        cls = getattr(errors, name)
        if isinstance(cls, type) and issubclass(cls, errors.TbtError) and cls is not \
                errors.TbtError:
            assert status_of(cls) == ExitStatus(expected[name]), name


def test_python_dash_m_tbtc_is_the_command(simple):
    proc = subprocess.run([sys.executable, "-m", "tbtc", "check", str(simple)],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and ": ok" in proc.stdout


# ------------------------------------------------------------------ --help
def _subparsers():
    import argparse

    from tbtc.cli import _build

    parser = _build()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices


def test_every_option_of_every_subcommand_has_help_text():
    import argparse

    parser, commands = _subparsers()
    for name, sub in [("tbtc", parser), *commands.items()]:
        for action in sub._actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            assert action.help and action.help != argparse.SUPPRESS, \
                (name, action.option_strings or action.dest)
        assert name == "tbtc" or sub.description, name


def test_every_help_page_documents_the_exit_statuses():
    parser, commands = _subparsers()
    for sub in [parser, *commands.values()]:
        text = sub.format_help()
        assert "exit status:" in text
        for code in ("0 ", "1 ", "2 ", "3 ", "4 ", "130 "):
            assert f"\n  {code}" in text, (sub.prog, code)


def test_monitor_help_names_its_output_columns():
    text = _subparsers()[1]["monitor"].format_help()
    assert "k,ρ" in text and "k,ρ,verdict,lo,hi" in text


def test_repair_help_describes_every_model_and_every_key():
    from tbtc.model_syntax import _PARAMS

    text = " ".join(_subparsers()[1]["repair"].format_help().split())
    for kind, (optional, required) in _PARAMS.items():
        assert f"{kind}:" in text
        for key in optional | required:
            assert f"{key}=" in text, (kind, key)
    for choice in ("milp", "landmark", "l1", "linf", "l2", "highs", "gurobi"):
        assert f"{choice}:" in text or f"{choice} =" in text or f"{choice} (" in text, choice


def test_help_lines_fit_80_columns(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    parser, commands = _subparsers()
    for sub in [parser, *commands.values()]:
        assert max(map(len, sub.format_help().splitlines())) <= 80, sub.prog


# ------------------------------------------------------------------ messages speak flags
def test_library_keywords_become_flags():
    from tbtc.cli_help import to_flags

    assert to_flags('use method="milp", or solver="gurobi"') == "use --method milp, or --solver gurobi"
    assert to_flags("pass allow_out_of_bounds=True") == "pass --allow-out-of-bounds"
    assert to_flags("choose one with tree=NAME") == "choose one with --tree NAME"
    assert to_flags("e.g. margin=0.01 or time_limit=60") == "e.g. --margin 0.01 or --time-limit 60"
    assert to_flags("grid(stay=false), x=3") == "grid(stay=false), x=3"     # not options
    assert to_flags("the search path with include=DIR") == \
        "the search path with --include DIR or TBT_PATH"          # the command reads TBT_PATH too


def test_a_library_message_naming_a_keyword_reaches_the_cli_as_a_flag(tmp_path, capsys):
    spec = tmp_path / "two.tbt"
    spec.write_text("signal x : real\ntbt a = F x > 0\ntbt b = G x > 0\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\n")
    code, _, err = run(capsys, "eval", str(spec), str(trace))
    assert code == 2 and "--tree NAME" in err and "tree=" not in err


def test_no_library_message_mentions_a_flag():
    import ast
    import re

    flag = re.compile(r"(^|\s)--[a-z][a-z-]+")
    skip = {"cli.py", "cli_help.py", "repair_cli.py", "many_cli.py", "monitor_cli.py",
            "exit_status.py",
            "__main__.py"}
    for path in (ROOT / "tbtc").rglob("*.py"):
        if path.name in skip:
            continue
        tree = ast.parse(path.read_text())
        docs = {id(node.body[0].value) for node in ast.walk(tree)
                if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
                and node.body and isinstance(node.body[0], ast.Expr)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and id(node) not in docs and flag.search(node.value):
                raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")


def test_doctests_of_the_cli_modules():
    import doctest

    import tbtc.cli_help
    import tbtc.codegen.literals
    import tbtc.exit_status
    import tbtc.fileio

    for module in (tbtc.cli_help, tbtc.exit_status, tbtc.fileio, tbtc.codegen.literals):
        assert doctest.testmod(module).failed == 0, module.__name__


def test_without_pygls_the_command_says_how_to_install_it_and_fails() -> None:
    code = "import sys; sys.modules['pygls'] = None; from tbtc.cli import main; " \
           "sys.exit(main(['lsp']))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True,
                          text=True)
    assert done.returncode == 2
    assert "pip install 'tbtc[lsp]'" in done.stderr and "Traceback" not in done.stderr
