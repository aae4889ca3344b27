"""The batch runner with dummy workers: outputs, failures, crashes, progress and the summary."""
from __future__ import annotations

import io
import os
from pathlib import Path

import pytest

from tbtc.errors import RepairFailed, UsageError
from tbtc.file_runner import BatchSummary, FileResult, TextOutput, repair_many


def upper(path: Path) -> TextOutput:
    """Repairs a file by upper-casing it; a file already upper-case is unchanged."""
    text = path.read_text()
    return TextOutput(text.upper(), changed=text != text.upper())


def picky(path: Path) -> TextOutput:
    if "bad" in path.name:
        raise RepairFailed("no repair within the time limit")
    return upper(path)


def crashing(path: Path) -> TextOutput:
    if "crash" in path.name:
        os._exit(3)                      # the worker process dies without an exception
    return upper(path)


def not_an_outcome(path: Path) -> str:
    return "plain text"


class TTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def make(tmp_path: Path, names: list[str]) -> list[tuple[Path, Path]]:
    src = tmp_path / "in"
    src.mkdir(exist_ok=True)
    tasks = []
    for n in names:
        (src / n).write_text(n.removesuffix(".csv"))
        tasks.append((src / n, tmp_path / "out" / n))
    return tasks


@pytest.mark.parametrize("jobs", [1, 2])
def test_every_file_is_written_and_counted(tmp_path: Path, jobs: int) -> None:
    tasks = make(tmp_path, ["a.csv", "B.csv", "c.csv"])
    s = repair_many(tasks, upper, jobs=jobs, progress=False)
    assert [r.status for r in s.results] == ["repaired", "unchanged", "repaired"]
    assert (s.repaired, s.unchanged, s.failed, s.total) == (2, 1, 0, 3)
    assert [o.read_text() for _, o in tasks] == ["A", "B", "C"]
    assert [i.read_text() for i, _ in tasks] == ["a", "B", "c"]        # inputs untouched
    assert sorted(os.listdir(tmp_path / "out")) == ["B.csv", "a.csv", "c.csv"]


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_file_does_not_stop_the_others(tmp_path: Path, jobs: int) -> None:
    tasks = make(tmp_path, ["a.csv", "bad.csv", "c.csv"])
    s = repair_many(tasks, picky, jobs=jobs, progress=False)
    assert [r.status for r in s.results] == ["repaired", "failed", "repaired"]
    assert s.results[1].error == "RepairFailed: no repair within the time limit"
    assert not (tmp_path / "out" / "bad.csv").exists()
    assert "bad.csv: RepairFailed" in s.table()


def test_a_crashing_worker_fails_only_its_own_file(tmp_path: Path) -> None:
    tasks = make(tmp_path, ["a.csv", "crash.csv", "c.csv", "d.csv"])
    s = repair_many(tasks, crashing, jobs=2, progress=False)
    assert [r.status for r in s.results] == ["repaired", "failed", "repaired", "repaired"]
    assert s.results[1].error == "worker process died"


def test_a_result_without_write_is_a_failure(tmp_path: Path) -> None:
    s = repair_many(make(tmp_path, ["a.csv"]), not_an_outcome, progress=False)
    assert s.failed == 1 and "not an Outcome" in s.results[0].error


def test_outputs_may_not_overwrite_inputs_or_each_other(tmp_path: Path) -> None:
    (a, _), (b, _) = make(tmp_path, ["a.csv", "b.csv"])
    with pytest.raises(UsageError, match="overwrite an input"):
        repair_many([(a, a)], upper, progress=False)
    with pytest.raises(UsageError, match="overwrite an input"):
        repair_many([(a, tmp_path / "in" / "." / "b.csv"), (b, tmp_path / "x")], upper,
                    progress=False)
    with pytest.raises(UsageError, match="would both write"):
        repair_many([(a, tmp_path / "o"), (b, tmp_path / "o")], upper, progress=False)
    assert a.read_text() == "a" and b.read_text() == "b"


def test_unpicklable_work_is_refused_for_worker_processes(tmp_path: Path) -> None:
    tasks = make(tmp_path, ["a.csv", "b.csv"])
    with pytest.raises(UsageError, match="module-level function"):
        repair_many(tasks, lambda p: upper(p), jobs=2, progress=False)
    assert repair_many(tasks, lambda p: upper(p), jobs=1, progress=False).repaired == 2


def test_progress_prints_one_line_per_tenth_when_not_a_terminal(tmp_path: Path) -> None:
    tasks = make(tmp_path, [f"f{i}.csv" for i in range(20)])
    err = io.StringIO()
    repair_many(tasks, upper, progress=True, stream=err)
    lines = err.getvalue().splitlines()
    assert len(lines) == 11                     # 0 % is never printed; 5 %, 10 %, ..., 100 %
    assert lines[-1] == "repairing 20/20 [====================] 100%"
    assert lines[0] == "repairing 1/20 [=>                  ] 5%"


def test_progress_updates_in_place_on_a_terminal(tmp_path: Path) -> None:
    tasks = make(tmp_path, ["a.csv", "b.csv", "c.csv", "d.csv"])
    err = TTY()
    repair_many(tasks, upper, progress=True, stream=err)
    text = err.getvalue()
    assert text.count("\r") == 4 and text.endswith("100%\n")
    assert "\rrepairing 2/4 [==========>         ] 50%" in text


def test_progress_can_be_silenced(tmp_path: Path) -> None:
    err = io.StringIO()
    repair_many(make(tmp_path, ["a.csv"]), upper, progress=False, stream=err)
    assert err.getvalue() == ""


def test_summary_reports_median_and_p95_of_completed_files() -> None:
    rs = [FileResult(Path(f"{i}"), Path(f"o{i}"), "repaired", float(i)) for i in range(1, 21)]
    rs.append(FileResult(Path("x"), Path("ox"), "failed", 100.0, "boom"))
    s = BatchSummary(rs)
    assert s.median_seconds == pytest.approx(10.5)
    assert s.p95_seconds == pytest.approx(19.05)
    table = s.table()
    assert "repaired      20" in table and "failed         1" in table
    assert "median 10.500 s" in table and "x: boom" in table
    assert "median -" in BatchSummary([]).table()


def interrupted_at_c(path: Path) -> TextOutput:
    if path.name == "c.csv":
        raise KeyboardInterrupt
    return upper(path)


def test_ctrl_c_raises_batch_interrupted_with_the_finished_files(tmp_path: Path) -> None:
    from tbtc.file_runner import BatchInterrupted

    tasks = make(tmp_path, ["a.csv", "b.csv", "c.csv", "d.csv"])
    with pytest.raises(BatchInterrupted) as info:
        repair_many(tasks, interrupted_at_c, jobs=1, progress=False)
    assert [r.input.name for r in info.value.summary.results] == ["a.csv", "b.csv"]
    assert info.value.total == 4 and isinstance(info.value, KeyboardInterrupt)
    assert sorted(os.listdir(tmp_path / "out")) == ["a.csv", "b.csv"]     # no temporary


def test_a_failure_records_the_class_of_its_error(tmp_path: Path) -> None:
    s = repair_many(make(tmp_path, ["bad.csv"]), picky, jobs=1, progress=False)
    assert s.results[0].error_type is RepairFailed
