"""tbtc.fileio: atomic writes with the umask's permissions, errors that name the target."""
from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from tbtc.errors import UsageError
from tbtc.fileio import atomic_path, atomic_write, check_output, remove_temporaries


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield
    os.umask(old)


def mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_a_new_file_gets_the_mode_the_umask_gives(tmp_path: Path, umask_027) -> None:
    atomic_write(tmp_path / "a.txt", "x")
    assert mode(tmp_path / "a.txt") == 0o640


def test_a_replaced_file_keeps_its_mode(tmp_path: Path, umask_027) -> None:
    f = tmp_path / "a.txt"
    f.write_text("old")
    f.chmod(0o604)
    atomic_write(f, "new")
    assert f.read_text() == "new" and mode(f) == 0o604


def test_nothing_but_the_target_is_left(tmp_path: Path) -> None:
    atomic_write(tmp_path / "a.bin", b"\x00\x01")
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path, error) -> None:
    f = tmp_path / "a.txt"
    f.write_text("old")
    with pytest.raises(error):
        with atomic_path(f) as tmp:
            tmp.write_text("half")
            raise error()
    assert f.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_folder_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="it is a folder") as info:
        atomic_write(tmp_path, "x")
    assert str(tmp_path) in str(info.value) and ".tmp" not in str(info.value)


def test_a_missing_folder_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="does not exist"):
        check_output(tmp_path / "no" / "a.txt")


def test_a_path_under_a_regular_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("")
    with pytest.raises(UsageError, match="is not a folder"):
        atomic_write(tmp_path / "f" / "a.txt", "x")


def test_a_folder_that_cannot_take_files_is_refused(tmp_path: Path) -> None:
    # /proc refuses new files even to root, so this holds whoever runs the tests
    with pytest.raises(UsageError, match="cannot write '/proc/tbtc-test.txt'"):
        atomic_write("/proc/tbtc-test.txt", "x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_a_read_only_folder_is_refused(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(UsageError, match="no permission"):
        atomic_write(ro / "a.txt", "x")


def test_a_device_is_written_in_place_not_replaced() -> None:
    atomic_write(os.devnull, "discarded")
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_leftover_temporaries_of_a_target_are_removed_and_nothing_else(tmp_path: Path) -> None:
    target = tmp_path / "a.csv"
    mine = [tmp_path / ".a.csv.abcd_123.csv", tmp_path / "..a.csv.abcd_123.csv.zyxw9876.csv"]
    others = [tmp_path / ".b.csv.abcd_123.csv", tmp_path / "a.csv.bak", target]
    for p in mine + others:
        p.write_text("")
    assert sorted(remove_temporaries(target)) == sorted(mine)
    assert sorted(tmp_path.iterdir()) == sorted(others)


def test_a_symbolic_link_stays_a_link_to_the_new_content(tmp_path: Path) -> None:
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
