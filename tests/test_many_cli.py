"""``tbtc eval`` / ``tbtc repair`` over many episodes (minari:ID, folders) on the local
engine; Ray's runs of the same commands are in test_engine.py."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from tbtc.cli import main
from tbtc.many_cli import Tally, load_callable
from tbtc.engine import EpisodeResult
from tbtc.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
SPEC = str(ROOT / "specs" / "gridworld.tbt")
MAP = f"grid:{ROOT / 'examples' / 'maps' / 'grid10.txt'}"
SIG = ["--signals", "minari_maps:grid_signals"]


@pytest.fixture
def grid(tmp_path, monkeypatch) -> str:
    pytest.importorskip("minari")
    from minari_maps import grid_dataset
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    grid_dataset("tests/grid-v0", 5, bad=(3,))
    return "minari:tests/grid-v0"


def _lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if not line.startswith("total")]


def test_eval_of_a_dataset_prints_each_episode_then_the_table_and_jobs_agree(grid,
                                                                             capsys) -> None:
    assert main(["eval", SPEC, grid, *SIG, "--jobs", "1"]) == 1      # one bad episode
    one = capsys.readouterr()
    assert main(["eval", SPEC, grid, *SIG, "--jobs", "2", "--batch", "2"]) == 1
    assert _lines(capsys.readouterr().out) == _lines(one.out)
    lines = one.out.splitlines()
    assert lines[0] == "episode 0: robustness -0.5 (violated)"
    assert lines[3].startswith("episode 3: failed: TraceError") and "--allow-out-of-bounds" \
        in lines[3]
    assert "violated       4" in one.out and "failed         1" in one.out
    assert "evaluating 5/5" in one.err


def test_eval_json_is_one_object_per_episode(grid, capsys) -> None:
    main(["eval", SPEC, grid, *SIG, "--jobs", "1", "--json"])
    objs = [json.loads(line) for line in capsys.readouterr().out.splitlines()[:5]]
    assert [o["status"] for o in objs] == ["violated"] * 3 + ["failed", "violated"]
    assert objs[0] == {"episode": "episode 0", "status": "violated", "robustness": -0.5,
                       "satisfied": False}


def test_eval_check_exits_3_when_an_episode_is_violated(tmp_path, capsys) -> None:
    folder = tmp_path / "traces"
    folder.mkdir()
    for name in ("gridworld_demo.csv", "gridworld_bad.csv"):
        (folder / name).write_text((ROOT / "examples" / "traces" / name).read_text())
    assert main(["eval", SPEC, str(folder), "--jobs", "1", "--check"]) == 3
    out = capsys.readouterr().out
    assert "gridworld_demo.csv: robustness" in out and "satisfied      1" in out


def test_eval_out_copies_the_dataset_with_each_robustness(grid, capsys) -> None:
    import minari
    assert main(["eval", SPEC, grid, *SIG, "--jobs", "1", "--out", "minari:tests/scored-v0"]) \
        == 1
    meta = list(minari.load_dataset("tests/scored-v0").storage.get_episode_metadata(range(5)))
    assert [m["tbtc_status"] for m in meta] == ["violated"] * 3 + ["failed", "violated"]
    assert meta[0]["tbtc_robustness_before"] == -0.5


def test_repair_of_a_dataset_writes_a_new_one_whose_episodes_satisfy_the_spec(grid,
                                                                              capsys) -> None:
    import minari
    assert main(["repair", SPEC, grid, "--model", MAP, *SIG, "--inverse",
                 "minari_maps:grid_cell", "--out", "minari:tests/fixed-v0", "--jobs", "1"]) == 1
    out = capsys.readouterr().out
    assert "repaired       4" in out and "written to minari:tests/fixed-v0" in out
    assert main(["eval", SPEC, "minari:tests/fixed-v0", *SIG, "--jobs", "1"]) == 1
    assert "satisfied      4" in capsys.readouterr().out
    meta = minari.load_dataset("tests/fixed-v0").storage.metadata
    assert meta["tbtc_model"] == MAP and meta["tbtc_repair_options"]["method"] == "auto"


def test_a_dataset_is_repaired_into_a_dataset_only(grid, tmp_path, capsys) -> None:
    assert main(["repair", SPEC, grid, "--model", MAP, *SIG, "--out", str(tmp_path / "o")]) \
        == 2
    assert "minari:" in capsys.readouterr().err


def test_a_signal_map_that_cannot_be_imported_is_a_usage_error(grid, capsys) -> None:
    assert main(["eval", SPEC, grid, "--signals", "no_such_module:f"]) == 2
    assert "--signals" in capsys.readouterr().err
    with pytest.raises(UsageError):
        load_callable("minari_maps", "--signals")


def test_without_minari_a_dataset_says_how_to_get_it(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)
    assert main(["eval", SPEC, "minari:tests/grid-v0"]) == 2
    assert "pip install 'tbtc[data]'" in capsys.readouterr().err


def test_the_tally_keeps_failures_and_one_number_per_finished_episode() -> None:
    t = Tally(("repaired", "unchanged", "failed"))
    for k in range(5):
        t.add(EpisodeResult(k, f"e{k}", "failed" if k == 2 else "repaired", seconds=k))
    assert t.total == 5 and [r.label for r in t.results] == ["e2"]
    assert np.median(np.frombuffer(t.seconds)) == 2.0
    assert "repaired       4" in t.table() and "  e2: None" in t.table()


def test_without_signals_a_discrete_dataset_asks_for_the_flag(grid, capsys) -> None:
    assert main(["eval", SPEC, grid, "--jobs", "1"]) == 2
    assert "--signals MODULE:FUNCTION" in capsys.readouterr().err


def test_an_episode_the_signal_map_fails_on_fails_alone_and_is_copied(grid, capsys) -> None:
    import minari
    assert main(["repair", SPEC, grid, "--model", MAP, "--signals", "minari_maps:picky_signals",
                 "--out", "minari:tests/picky-v0", "--jobs", "1"]) == 1
    out = capsys.readouterr().out
    assert "episode 2: the signal map failed: KeyError" in out and "repaired       3" in out
    assert "failed         2" in out
    assert minari.load_dataset("tests/picky-v0").total_episodes == 5
