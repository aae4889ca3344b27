"""tbtc.data: Minari datasets read as traces, repaired episodes written as a new dataset.

Datasets are made in a temporary MINARI_DATASETS_PATH with Minari's own writer
(``create_dataset_from_buffers``; its DataCollector where jax is installed); nothing is
downloaded.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pytest

minari = pytest.importorskip("minari")

import tbtc  # noqa: E402
from minari_maps import NCOL, grid_cell, grid_dataset, grid_signals  # noqa: E402
from tbtc import __version__  # noqa: E402
from tbtc.data import (MinariWriter, datasets_at, from_minari, open_dataset,  # noqa: E402
                       remove_dataset, to_minari)
from tbtc.engine import EpisodeResult  # noqa: E402
from tbtc.episode_jobs import spec_hash  # noqa: E402
from tbtc.errors import UsageError  # noqa: E402
from tbtc.rl.signals import simplegrid_signals  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "gridworld.tbt"
MAP = f"grid:{ROOT / 'examples' / 'maps' / 'grid10.txt'}"


@pytest.fixture
def datasets(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    return tmp_path


def test_an_episode_of_t_steps_is_a_trace_of_t_plus_1_samples(datasets) -> None:
    ds = grid_dataset("tests/grid-v0", 3)
    traces = list(from_minari("tests/grid-v0", grid_signals))
    assert [k for k, _ in traces] == [0, 1, 2]
    for (_, tr), ep in zip(traces, ds.iterate_episodes()):
        assert tr.length == len(ep.rewards) + 1
        assert np.array_equal(tr["y"] * NCOL + tr["x"], ep.observations)


def test_the_rl_signal_maps_read_datasets_too(datasets) -> None:
    grid_dataset("tests/grid-v0", 2)
    mine = [tr for _, tr in from_minari("tests/grid-v0", grid_signals)]
    # simplegrid_signals without an env decodes the cell with info["agent_xy"]
    theirs = [tr for _, tr in from_minari("tests/grid-v0", simplegrid_signals)]
    by_ncol = [tr for _, tr in from_minari(open_dataset("tests/grid-v0"),
                                           functools.partial(simplegrid_signals, ncol=NCOL))]
    for a, b, c in zip(mine, theirs, by_ncol, strict=True):
        assert all(np.array_equal(a[n], b[n]) and np.array_equal(a[n], c[n]) for n in "xy")


def test_without_a_signal_map_a_discrete_observation_is_refused_with_a_hint(datasets) -> None:
    grid_dataset("tests/grid-v0", 1)
    with pytest.raises(UsageError) as err:
        list(from_minari("tests/grid-v0"))
    assert "signals=\"MODULE:FUNCTION\"" in err.value.hint


def test_a_dataset_that_is_not_local_is_a_usage_error_and_nothing_is_downloaded(
        datasets) -> None:
    with pytest.raises(UsageError) as err:
        open_dataset("mujoco/pusher/expert-v0")
    assert "downloads nothing" in err.value.hint
    assert not (datasets / "mujoco").exists()


def _repairs(spec, dataset_id: str):
    return [spec.repair(tr, MAP) for _, tr in from_minari(dataset_id, grid_signals)]


def test_to_minari_writes_repaired_cells_back_and_records_the_spec(datasets) -> None:
    spec = tbtc.load(SPEC)
    src = grid_dataset("tests/grid-v0", 4)
    results = _repairs(spec, "tests/grid-v0")
    out = to_minari("tests/grid-v0", "tests/grid-repaired-v0", results, signals=grid_signals,
                    inverse=grid_cell, spec_text=SPEC.read_text(), options={"method": "auto"})
    meta = out.storage.metadata
    assert meta["tbtc_spec"] == SPEC.read_text()
    assert meta["tbtc_spec_sha256"] == spec_hash(SPEC.read_text())
    assert meta["tbtc_version"] == __version__ and meta["tbtc_repair_options"] == {
        "method": "auto"}
    assert meta["tbtc_source_dataset"] == "tests/grid-v0" and meta["author"] == {"tbtc tests"}
    per = list(out.storage.get_episode_metadata(range(4)))
    for res, m, new, old in zip(results, per, out.iterate_episodes(), src.iterate_episodes()):
        assert m["tbtc_status"] == "repaired" and m["tbtc_cost"] == pytest.approx(res.cost)
        assert m["tbtc_robustness_before"] == res.robustness_before <= 0
        assert m["tbtc_robustness_after"] == res.robustness_after > 0
        cells = np.round(res.trace["y"]) * NCOL + np.round(res.trace["x"])
        assert np.array_equal(new.observations, cells)
        assert np.array_equal(new.infos["tbtc"]["x"], res.trace["x"])
        assert np.array_equal(new.actions, old.actions) and m["seed"] == old.id
        tr = {"x": new.observations % NCOL, "y": new.observations // NCOL}
        assert spec.robustness(tr) > 0


def test_failed_and_unchanged_episodes_are_copied_as_recorded(datasets) -> None:
    spec = tbtc.load(SPEC)
    src = grid_dataset("tests/grid-v0", 3, bad=(1,))
    results = [spec.repair(tr, MAP) if k != 1 else
               EpisodeResult(k, "episode 1", "failed", error="TraceError: off the map")
               for k, tr in from_minari("tests/grid-v0", grid_signals)]
    once = to_minari(src, "tests/once-v0", results, signals=grid_signals, inverse=grid_cell)
    m = list(once.storage.get_episode_metadata(range(3)))
    assert [x["tbtc_status"] for x in m] == ["repaired", "failed", "repaired"]
    assert m[1]["tbtc_error"] == "TraceError: off the map"
    copied, original = list(once.iterate_episodes())[1], list(src.iterate_episodes())[1]
    assert np.array_equal(copied.observations, original.observations)
    assert np.array_equal(copied.infos["agent_xy"], original.infos["agent_xy"])
    # repaired once, the episodes are unchanged by a second repair and copied as they are
    again = [spec.repair(tr, MAP) for k, tr in from_minari(once, grid_signals) if k != 1]
    assert [str(r.status.value) for r in again] == ["unchanged", "unchanged"]
    twice = to_minari(once, "tests/twice-v0", [again[0], results[1], again[1]],
                      signals=grid_signals, inverse=grid_cell)
    for a, b in zip(once.iterate_episodes(), twice.iterate_episodes(), strict=True):
        assert np.array_equal(a.observations, b.observations)
    assert [x["tbtc_status"] for x in twice.storage.get_episode_metadata(range(3))] == [
        "unchanged", "failed", "unchanged"]


def test_an_error_while_writing_leaves_no_dataset_and_no_temporary_folder(datasets) -> None:
    src = grid_dataset("tests/grid-v0", 2)

    def broken():
        yield from _repairs(tbtc.load(SPEC), "tests/grid-v0")[:1]
        raise RuntimeError("solver crashed")

    with pytest.raises(RuntimeError):
        to_minari(src, "tests/half-v0", broken(), signals=grid_signals, chunk=1)
    assert sorted(p.name for p in (datasets / "tests").iterdir()) == [
        "grid-v0", "namespace_metadata.json"]


def test_an_existing_dataset_is_never_overwritten(datasets) -> None:
    src = grid_dataset("tests/grid-v0", 1)
    with pytest.raises(UsageError):
        MinariWriter(src, "tests/grid-v0", {})


def test_a_dataset_recorded_by_the_data_collector_is_read(datasets) -> None:
    pytest.importorskip("jax", reason="minari's DataCollector needs jax (minari[create])")
    gym = pytest.importorskip("gymnasium")
    env = minari.DataCollector(gym.make("CartPole-v1"), record_infos=True)
    env.reset(seed=0)
    for _ in range(20):
        if any(env.step(env.action_space.sample())[2:4]):
            env.reset()
    env.create_dataset("tests/cartpole-v0", algorithm_name="random", author="t",
                       author_email="t@t", code_permalink="t", description="t")

    def pole(obs, info, env):
        return {"x": float(obs[0]), "theta": float(obs[2])}

    spec = tbtc.loads("signal x : real\nsignal theta : real\ntbt main = G abs(theta) < 1")
    traces = list(from_minari("tests/cartpole-v0", pole))
    assert traces and all(spec.robustness(tr) > 0 for _, tr in traces)


def test_episodes_are_read_in_chunks_in_order(datasets, monkeypatch) -> None:
    import tbtc.data.minari_io as io
    ds = grid_dataset("tests/grid-v0", 5)
    monkeypatch.setattr(io._chunked, "__defaults__", (2,))    # chunks of 2, 2 and 1
    read = [ep for ep, _ in io.minari_episodes(ds, grid_signals)]
    assert [ep.index for ep in read] == list(range(5))
    for ep, raw in zip(read, ds.iterate_episodes(), strict=True):
        assert np.array_equal(ep.columns["y"] * NCOL + ep.columns["x"], raw.observations)


def test_datasets_at_names_the_folder_inside_the_block_and_restores_it(tmp_path, monkeypatch):
    monkeypatch.delenv("MINARI_DATASETS_PATH", raising=False)
    with datasets_at(tmp_path / "a") as root:
        assert root == tmp_path / "a" and os.environ["MINARI_DATASETS_PATH"] == str(root)
    assert "MINARI_DATASETS_PATH" not in os.environ
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "b"))
    with pytest.raises(RuntimeError), datasets_at(tmp_path / "a"):
        raise RuntimeError
    assert os.environ["MINARI_DATASETS_PATH"] == str(tmp_path / "b")


def test_remove_dataset_deletes_a_local_dataset_and_ignores_a_missing_one(datasets) -> None:
    grid_dataset("tests/grid-v0", 1)
    remove_dataset("tests/grid-v0")
    remove_dataset("tests/grid-v0")
    with pytest.raises(UsageError, match="no local Minari dataset"):
        open_dataset("tests/grid-v0")
