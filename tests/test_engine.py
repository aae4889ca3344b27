"""tbtc.engine: every engine gives the in-process results, episode by episode; one
episode's failure or a dead worker costs only that episode; the driver's memory is bounded.

Ray runs as a local instance of 2 CPUs started once for this file (``ray.init``) and shut
down after it; the command line's engine uses that instance.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from tbtc.cli import main
from tbtc.engine import (CHUNKS_PER_WORKER, LEAST_TASK_SECONDS, MOST_PER_TASK, TASK_SECONDS,
                         WORKER_DIED, Chunker, Episode, EpisodeResult, LocalEngine, RayEngine,
                         make_engine, stream)
from tbtc.episode_jobs import EvalJob, RepairJob
from tbtc.errors import UsageError
from minari_maps import grid_walk

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "gridworld.tbt"
MAP = f"grid:{ROOT / 'examples' / 'maps' / 'grid10.txt'}"


def _episodes(n: int = 10, bad: tuple[int, ...] = (3,)) -> list[Episode]:
    rng = np.random.default_rng(1)
    out = []
    for k in range(n):
        xy = grid_walk(31, rng).astype(float)
        if k in bad:
            xy[-1, 1] = 15.0                       # off the map: this episode fails alone
        out.append(Episode(k, f"e{k}", {"x": xy[:, 0], "y": xy[:, 1]}))
    return out


def _repair_job() -> RepairJob:
    return RepairJob(SPEC.read_text(), str(SPEC), model=MAP, options={"method": "auto"})


def _same(a, b) -> None:
    assert [r.index for r in a] == [r.index for r in b]
    for x, y in zip(a, b):
        assert (x.status, x.error) == (y.status, y.error)
        for f in ("robustness_before", "robustness_after", "cost"):
            assert np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True), f
        assert (x.columns is None) == (y.columns is None)
        if x.columns is not None:
            assert x.columns.keys() == y.columns.keys()
            assert all(np.array_equal(x.columns[n], y.columns[n]) for n in x.columns)


@pytest.fixture(scope="module")
def in_process():
    eps = _episodes()
    return eps, list(LocalEngine(1).run(_repair_job(), eps))


def test_in_process_repair_reports_the_bad_episode_and_repairs_the_others(in_process):
    eps, res = in_process
    assert [r.status for r in res].count("failed") == 1
    assert res[3].status == "failed" and "outside the bounds" in res[3].error
    assert all(r.status == "repaired" and r.robustness_after > 0 for i, r in enumerate(res)
               if i != 3)


def test_the_local_pool_gives_the_in_process_results_episode_by_episode(in_process):
    eps, ref = in_process
    _same(list(LocalEngine(2, batch=3).run(_repair_job(), eps)), ref)


def test_without_a_batch_size_the_pool_sizes_its_tasks_and_gives_the_same_results(in_process):
    eps, ref = in_process
    _same(list(LocalEngine(2).run(_repair_job(), eps)), ref)


def test_tasks_grow_to_about_task_seconds_of_work_within_the_bounds() -> None:
    sizer = Chunker(None)
    assert sizer.size == 2                          # nothing measured yet
    sizer.saw([EpisodeResult(0, "a", "ok", 0.01), EpisodeResult(1, "b", "ok", 0.03)])
    assert sizer.size == round(TASK_SECONDS / 0.02)
    sizer.saw([EpisodeResult(2, "c", "ok", 0.0)] * 10_000)
    assert sizer.size == MOST_PER_TASK
    sizer.saw([EpisodeResult(3, "d", "ok", 1e4)])
    assert sizer.size == 1
    assert Chunker(5).size == 5


def test_with_the_count_known_the_chunks_shrink_to_the_end_and_cover_every_episode() -> None:
    chunker = Chunker(None, workers=2, total=1000)
    sizes = []
    for chunk in chunker.chunks(range(1000)):
        sizes.append(len(chunk))
        chunker.saw([EpisodeResult(0, "a", "ok", 0.001)] * len(chunk))
    assert sum(sizes) == 1000 and sizes[0] == 2                 # nothing measured at first
    steady = sizes[1:]
    assert steady == sorted(steady, reverse=True)
    assert steady[0] == -(-998 // (2 * CHUNKS_PER_WORKER)) < min(MOST_PER_TASK,
                                                                round(TASK_SECONDS / 0.001))
    assert min(steady[:-1]) == round(LEAST_TASK_SECONDS / 0.001)    # the floor, but the last
    assert len(sizes) >= 2 * CHUNKS_PER_WORKER                  # several chunks per worker


def _check_clocks(clocks: list, n: int, workers: int) -> None:
    assert sum(t.episodes for t in clocks) == n
    assert len({t.worker for t in clocks}) <= workers
    assert all(t.body >= 0 and t.cpu >= 0 and t.submit >= 0 and t.wait >= 0 for t in clocks)


def test_every_engine_reports_its_tasks_clocks_and_the_same_results(in_process) -> None:
    eps, ref = in_process
    one: list = []
    _same(list(LocalEngine(1, observe=one.append).run(_repair_job(), eps)), ref)
    assert [t.episodes for t in one] == [1] * len(eps)
    two: list = []
    _same(list(LocalEngine(2, observe=two.append).run(_repair_job(), eps, len(eps))), ref)
    _check_clocks(two, len(eps), 2)


def test_a_job_compiles_its_spec_once_per_process() -> None:
    job = EvalJob(SPEC.read_text(), str(SPEC))
    assert job.setup() is job.setup()
    assert EvalJob(SPEC.read_text(), str(SPEC), {"gx": 8.0}).key != job.key


class _DiesOn:
    """A job whose worker process dies on one episode (always, or only the first time)."""

    def __init__(self, index: int, marker: str | None = None) -> None:
        self.index, self.marker, self.inner = index, marker, EvalJob(SPEC.read_text(),
                                                                      str(SPEC))

    def __call__(self, ep: Episode):
        if ep.index == self.index and (self.marker is None or not os.path.exists(self.marker)):
            if self.marker is not None:
                Path(self.marker).touch()
            os._exit(1)
        return self.inner(ep)


def test_a_worker_that_dies_fails_only_its_own_episode_in_the_local_pool() -> None:
    eps = _episodes(6, bad=())
    res = list(LocalEngine(2, batch=2).run(_DiesOn(2), eps))
    assert [r.index for r in res] == list(range(6))
    assert res[2].status == "failed" and res[2].error == WORKER_DIED
    assert all(r.status == "violated" for i, r in enumerate(res) if i != 2)


def test_the_driver_holds_a_bounded_number_of_episodes_in_flight() -> None:
    pulled, most = [0], [0]

    def source():
        for ep in _episodes(40, bad=()):
            pulled[0] += 1
            yield ep, None

    done = 0
    for _, _, _ in stream(LocalEngine(2, batch=2, window=3), EvalJob(SPEC.read_text(),
                                                                    str(SPEC)), source()):
        done += 1
        most[0] = max(most[0], pulled[0] - done)
    assert done == 40 and most[0] <= 3 * 2


def test_without_ray_the_ray_engine_says_how_to_get_it(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(UsageError) as err:
        make_engine("ray")
    assert "pip install 'tbtc[ray]'" in str(err.value.hint)
    assert main(["eval", str(SPEC), str(ROOT / "examples" / "traces"), "--engine", "ray"]) == 2
    assert "tbtc[ray]" in capsys.readouterr().err


def test_address_without_the_ray_engine_is_a_usage_error() -> None:
    with pytest.raises(UsageError):
        make_engine("local", address="127.0.0.1:6379")


# ---------------------------------------------------------------- ray
@pytest.fixture(scope="module")
def ray():
    ray = pytest.importorskip("ray")
    # the workers unpickle this file's jobs by module name: they need tests/ on their path
    path = os.pathsep.join([str(ROOT / "tests"), str(ROOT), os.environ.get("PYTHONPATH", "")])
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = path
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
    if old is None:
        os.environ.pop("PYTHONPATH")
    else:
        os.environ["PYTHONPATH"] = old


def test_ray_gives_the_in_process_results_episode_by_episode(ray, in_process):
    eps, ref = in_process
    _same(list(RayEngine(batch=3).run(_repair_job(), eps)), ref)
    _same(list(RayEngine().run(_repair_job(), eps)), ref)          # tasks sized as it goes
    clocks: list = []
    _same(list(RayEngine(observe=clocks.append).run(_repair_job(), eps, len(eps))), ref)
    _check_clocks(clocks, len(eps), 2)


def test_ray_retries_a_dead_worker_and_fails_only_an_episode_that_always_kills_it(
        ray, tmp_path) -> None:
    eps = _episodes(6, bad=())
    once = list(RayEngine(batch=2).run(_DiesOn(4, str(tmp_path / "died")), eps))
    assert (tmp_path / "died").exists()
    assert [r.status for r in once] == ["violated"] * 6
    always = list(RayEngine(batch=2, max_retries=1).run(_DiesOn(1), eps))
    assert always[1].status == "failed" and always[1].error == WORKER_DIED
    assert [r.status for i, r in enumerate(always) if i != 1] == ["violated"] * 5


def test_ray_repair_of_a_folder_writes_the_files_of_jobs_1(ray, tmp_path, capsys) -> None:
    src = tmp_path / "in"
    src.mkdir()
    for ep in _episodes(5, bad=(2,)):
        rows = "\n".join(f"{x:g},{y:g}" for x, y in zip(ep.columns["x"], ep.columns["y"]))
        (src / f"{ep.label}.csv").write_text("x,y\n" + rows + "\n")
    common = ["repair", str(SPEC), str(src), "--model", MAP]
    assert main([*common, "--out", str(tmp_path / "a"), "--jobs", "1"]) == 1
    assert main([*common, "--out", str(tmp_path / "b"), "--engine", "ray"]) == 1
    shown = capsys.readouterr()
    table = shown.out
    assert "repairing 5/5 [====================] 100%" in shown.err      # the progress bar
    assert "repaired       4" in table and "failed         1" in table
    a, b = sorted((tmp_path / "a").iterdir()), sorted((tmp_path / "b").iterdir())
    assert [p.name for p in a] == [p.name for p in b] == [f"e{k}.csv" for k in (0, 1, 3, 4)]
    assert all(p.read_text() == q.read_text() for p, q in zip(a, b))


def _untimed(out: str) -> list[str]:
    return [line for line in out.splitlines() if not line.startswith("total")]


def test_ray_eval_and_repair_of_a_minari_dataset_match_jobs_1(ray, tmp_path, monkeypatch,
                                                              capsys) -> None:
    pytest.importorskip("minari")
    from minari_maps import grid_dataset
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    grid_dataset("tests/grid-v0", 6, bad=(2,))
    ev = ["eval", str(SPEC), "minari:tests/grid-v0", "--signals", "minari_maps:grid_signals"]
    assert main([*ev, "--jobs", "1"]) == 1
    local = _untimed(capsys.readouterr().out)
    assert main([*ev, "--engine", "ray"]) == 1
    assert _untimed(capsys.readouterr().out) == local
    assert len(local) == 6 + 3 + 2            # episodes, counts, failures: and one failed
    rep = ["repair", str(SPEC), "minari:tests/grid-v0", "--model", MAP, "--signals",
           "minari_maps:grid_signals", "--inverse", "minari_maps:grid_cell"]
    assert main([*rep, "--out", "minari:tests/a-v0", "--jobs", "1"]) == 1
    assert main([*rep, "--out", "minari:tests/b-v0", "--engine", "ray"]) == 1
    import minari
    a, b = minari.load_dataset("tests/a-v0"), minari.load_dataset("tests/b-v0")
    for x, y in zip(a.iterate_episodes(), b.iterate_episodes(), strict=True):
        assert np.array_equal(x.observations, y.observations)
    ids = range(a.total_episodes)
    for x, y in zip(a.storage.get_episode_metadata(ids), b.storage.get_episode_metadata(ids)):
        assert x.keys() == y.keys()
        assert all(np.array_equal(x[k], y[k], equal_nan=True) if isinstance(x[k], float)
                   else x[k] == y[k] for k in x)
