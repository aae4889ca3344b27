"""Imports are confined (issue 11 §2): .tbt files inside the spec's folder or an include folder,
regular files of bounded size, chains of bounded depth; no other file's content is ever shown."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import tbtc
from tbtc.check import MAX_IMPORT_DEPTH, check_file
from tbtc.cli import main
from tbtc.errors import TbtCheckError, UsageError

SIG = "signal x : real\n"
MAIN = "tbt main = G x > 0\n"


def spec(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def import_error(path: Path, **kw) -> str:
    with pytest.raises(TbtCheckError) as info:
        check_file(path, **kw)
    d = info.value.diagnostics[0]
    assert d.span is not None and d.span.line >= 1        # located at the import
    return str(info.value)


def test_an_import_next_to_the_spec_or_below_it_is_read(tmp_path: Path) -> None:
    spec(tmp_path, "lib/s.tbt", SIG)
    top = spec(tmp_path, "task.tbt", 'import "lib/s.tbt"\n' + MAIN)
    assert check_file(top).trees == ["main"]


@pytest.mark.parametrize("written", ["/etc/passwd", "/etc/shadow", "/proc/self/environ",
                                     "../secret.txt", "notes.md"])
def test_an_import_of_a_file_that_is_not_tbt_is_refused_unread(tmp_path: Path,
                                                                written: str) -> None:
    spec(tmp_path, "notes.md", "SECRET-CONTENT\n")
    top = spec(tmp_path, "task.tbt", f'import "{written}"\n' + SIG + MAIN)
    message = import_error(top)
    assert "only .tbt files can be imported" in message and "SECRET" not in message


def test_dotdot_and_absolute_paths_that_leave_the_root_are_refused(tmp_path: Path) -> None:
    spec(tmp_path, "outside.tbt", SIG)
    top = spec(tmp_path, "proj/task.tbt", 'import "../outside.tbt"\n' + MAIN)
    assert "outside the spec's folder" in import_error(top)
    top = spec(tmp_path, "proj/abs.tbt", f'import "{tmp_path / "outside.tbt"}"\n' + MAIN)
    assert "outside the spec's folder" in import_error(top)


def test_an_absolute_path_inside_the_root_is_read(tmp_path: Path) -> None:
    spec(tmp_path, "proj/s.tbt", SIG)
    top = spec(tmp_path, "proj/task.tbt", f'import "{tmp_path / "proj" / "s.tbt"}"\n' + MAIN)
    assert check_file(top).trees == ["main"]


def test_include_folders_widen_the_root_and_are_searched(tmp_path: Path) -> None:
    spec(tmp_path, "shared/s.tbt", SIG)
    top = spec(tmp_path, "proj/task.tbt", 'import "s.tbt"\n' + MAIN)
    assert "no such file" in import_error(top)
    assert check_file(top, include=[tmp_path / "shared"]).trees == ["main"]
    dotdot = spec(tmp_path, "proj/dd.tbt", 'import "../shared/s.tbt"\n' + MAIN)
    assert tbtc.load(dotdot, include=[str(tmp_path / "shared")]).trees == ["main"]


def test_a_missing_include_folder_is_a_usage_error(tmp_path: Path) -> None:
    top = spec(tmp_path, "task.tbt", SIG + MAIN)
    with pytest.raises(UsageError, match="include folder"):
        check_file(top, include=[tmp_path / "nope"])


def test_loads_confines_imports_to_the_current_folder(tmp_path: Path, monkeypatch) -> None:
    spec(tmp_path, "here/s.tbt", SIG)
    spec(tmp_path, "there.tbt", SIG)
    monkeypatch.chdir(tmp_path / "here")
    assert tbtc.loads('import "s.tbt"\n' + MAIN).trees == ["main"]
    with pytest.raises(TbtCheckError, match="outside"):
        tbtc.loads('import "../there.tbt"\n' + MAIN)


def test_a_symlink_is_resolved_before_the_containment_check(tmp_path: Path) -> None:
    spec(tmp_path, "outside.tbt", SIG)
    (tmp_path / "proj").mkdir()
    os.symlink(tmp_path / "outside.tbt", tmp_path / "proj" / "link.tbt")
    os.symlink("/proc/self/environ", tmp_path / "proj" / "env.tbt")
    top = spec(tmp_path, "proj/task.tbt", 'import "link.tbt"\n' + MAIN)
    assert "outside" in import_error(top)
    top = spec(tmp_path, "proj/env.tbt.spec", 'import "env.tbt"\n' + MAIN)
    message = import_error(top)
    assert "outside" in message and "PATH=" not in message


def test_a_symlink_loop_is_a_clear_error(tmp_path: Path) -> None:
    os.symlink(tmp_path / "b.tbt", tmp_path / "a.tbt")
    os.symlink(tmp_path / "a.tbt", tmp_path / "b.tbt")
    top = spec(tmp_path, "task.tbt", 'import "a.tbt"\n' + SIG + MAIN)
    assert "cannot import" in import_error(top)


def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.tbt")
    top = spec(tmp_path, "task.tbt", 'import "pipe.tbt"\n' + SIG + MAIN)
    assert "FIFO, not a regular file" in import_error(top)
    with pytest.raises(UsageError, match="FIFO"):
        check_file(tmp_path / "pipe.tbt")


def test_a_large_import_is_refused_before_it_is_read(tmp_path: Path) -> None:
    with open(tmp_path / "big.tbt", "wb") as f:
        f.truncate(5 << 20)                   # sparse: 5 MiB of NUL bytes on no disk
    top = spec(tmp_path, "task.tbt", 'import "big.tbt"\n' + SIG + MAIN)
    assert "at most 4 MiB" in import_error(top)


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_a_device_as_the_top_level_spec_is_refused(device: str, capsys) -> None:
    assert main(["check", device]) == 2
    assert "not a regular file" in capsys.readouterr().err
    assert main(["fmt", device]) == 2


def test_proc_environ_as_the_top_level_spec_is_read_as_the_users_choice(capsys) -> None:
    # the user named it: it may be anywhere, but it is read bounded and it is not a spec
    assert main(["check", "/proc/self/environ"]) in (1, 2)
    assert "Traceback" not in capsys.readouterr().err


def test_a_thousand_deep_import_chain_ends_in_a_clear_error(tmp_path: Path) -> None:
    for k in range(1000):
        spec(tmp_path, f"m{k}.tbt", f'import "m{k + 1}.tbt"\n')
    spec(tmp_path, "m1000.tbt", SIG)
    top = spec(tmp_path, "task.tbt", 'import "m0.tbt"\n' + MAIN)
    message = import_error(top)
    assert f"import chain too deep: more than {MAX_IMPORT_DEPTH} files" in message


def test_a_chain_within_the_limit_is_read(tmp_path: Path) -> None:
    depth = MAX_IMPORT_DEPTH - 2
    for k in range(depth):
        spec(tmp_path, f"m{k}.tbt", f'import "m{k + 1}.tbt"\n')
    spec(tmp_path, f"m{depth}.tbt", SIG)
    top = spec(tmp_path, "task.tbt", 'import "m0.tbt"\n' + MAIN)
    assert check_file(top).trees == ["main"]


def test_the_cli_takes_include_and_tbt_path(tmp_path: Path) -> None:
    spec(tmp_path, "a/s.tbt", SIG)
    spec(tmp_path, "b/t.tbt", "const k = 1\n")
    top = spec(tmp_path, "proj/task.tbt", 'import "s.tbt"\nimport "t.tbt"\n' + MAIN)
    trace = tmp_path / "t.csv"
    trace.write_text("x\n1\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}

    def run(*args: str, tbt_path: str = "") -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "tbtc.cli", *args], capture_output=True,
                              text=True, env={**env, "TBT_PATH": tbt_path}, timeout=60)

    assert run("check", str(top)).returncode == 1
    assert run("check", "--include", str(tmp_path / "a"), "--include", str(tmp_path / "b"),
               str(top)).returncode == 0
    both = os.pathsep.join([str(tmp_path / "a"), str(tmp_path / "b")])
    assert run("check", str(top), tbt_path=both).returncode == 0
    done = run("eval", str(top), str(trace), "--include", str(tmp_path / "a"), tbt_path=str(
        tmp_path / "b"))
    assert done.returncode == 0 and "Traceback" not in done.stderr
    mon = run("monitor", str(top), str(trace), "--include", str(tmp_path / "a"),
              "--include", str(tmp_path / "b"))
    assert mon.returncode == 0 and mon.stdout.startswith("k,rho\n0,")
