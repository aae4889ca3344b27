"""Smoke test of examples/gridworld: the whole pipeline on tiny budgets, inline (no pool)."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MISSING = [m for m in ("gymnasium", "gym_simplegrid", "stable_baselines3", "torch", "matplotlib",
                        "minari")
           if importlib.util.find_spec(m) is None]
pytestmark = pytest.mark.skipif(bool(MISSING), reason="the grid-world pipeline needs "
                                f"{', '.join(MISSING)} "
                                "(pip install 'tbtc[rl,data]' gym-simplegrid)")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from examples.gridworld.cli import main

    base = tmp_path_factory.mktemp("gridworld")
    results, out = base / "results", base / "out"
    assert main(["--quick", "--seeds", "1", "--steps", "1024", "--expert-steps", "1024",
                 "--checkpoints", "1", "--demos-per-checkpoint", "2", "--demo-policy", "sampled",
                 "--eval-episodes", "2",
                 "--repair-time-limit", "5", "--workers", "1", "--results", str(results),
                 "--out", str(out)]) == 0
    return results, out


def test_pipeline_writes_results_plots_and_demos(outputs):
    results, out = outputs
    for name in ("results.md", "results.json", "learning_curves.png",
                 "potential_grid10_unrepaired.png"):
        assert (results / name).stat().st_size > 0, name
    assert len(list((out / "grid10" / "demos").glob("demo_*.csv"))) == 2
    header = (out / "grid10" / "demos" / "demo_00.csv").read_text().splitlines()[0]
    assert header.split(",") == ["t", "x", "y"]


def test_results_json_has_every_step(outputs):
    r = json.loads((outputs[0] / "results.json").read_text())
    for key in ("env", "demos", "repair", "potential", "summary", "verdicts", "conditions_doc"):
        assert key in r, key
    assert r["demos"]["count"] == 2
    assert {"status_counts", "runtime_median_s", "runtime_p95_s", "per_demo"} <= set(r["repair"])
    usable = any(d["status"] in ("repaired", "unchanged") for d in r["repair"]["per_demo"])
    assert usable, "the seeded sampled demos include one that reaches the goal"
    assert set(r["summary"]) == {"grid10/sparse", "grid10/shaped"}
    assert (outputs[0] / "potential_grid10_repaired.png").stat().st_size > 0
    for s in r["summary"].values():
        assert {"success_greedy_at_budget", "success_at_budget", "env_return_at_budget",
                "steps_to_90_success_greedy", "steps_to_90_success"} <= set(s)
        assert s["budget_steps"] == 1024
    assert "grid10" in r["verdicts"]
    assert "Verdict" in (outputs[0] / "results.md").read_text()


def test_repair_statuses_are_honest(outputs):
    r = json.loads((outputs[0] / "results.json").read_text())
    for d, rep in zip(r["demos"]["per_demo"], r["repair"]["per_demo"]):
        if not d["violates"]:
            assert rep["status"] == "unchanged"
        else:
            assert rep["status"] != "unchanged"
        if rep["status"] in ("repaired", "unchanged"):
            assert rep["robustness_after"] > 0


def test_demos_are_minari_datasets_read_back_through_tbtc_data(outputs):
    import minari

    from examples.gridworld.dataset import cell_signals, datasets_at
    from tbtc.data import from_minari
    r = json.loads((outputs[0] / "results.json").read_text())
    spec = __import__("tbtc").load(ROOT / "specs" / "gridworld.tbt")
    with datasets_at(outputs[1] / "datasets"):
        expert = minari.load_dataset(r["demos"]["dataset"])
        fixed = minari.load_dataset(r["demos"]["repaired_dataset"])
        assert expert.total_episodes == fixed.total_episodes == 2
        for ep in expert.iterate_episodes():     # the cell index is gym-simplegrid's agent_xy
            xy = ep.infos["agent_xy"]
            assert np.array_equal(ep.observations, xy[:, 0] * 10 + xy[:, 1])
        metas = list(fixed.storage.get_episode_metadata(range(2)))
        per_demo = r["repair"]["per_demo"]
        assert [m["tbtc_status"] for m in metas] == [d["status"] for d in per_demo]
        assert fixed.storage.metadata["tbtc_spec"] == (ROOT / "specs" / "gridworld.tbt"
                                                       ).read_text()
        for meta, (_, trace) in zip(metas, from_minari(fixed, cell_signals(10))):
            rho = spec.robustness({n: trace[n] for n in ("x", "y")})
            if meta["tbtc_status"] in ("repaired", "unchanged"):
                assert rho > 0 and rho == meta["tbtc_robustness_after"]


def test_on_ray_the_pipeline_records_and_repairs_the_same_demos(outputs, tmp_path):
    pytest.importorskip("ray")
    from examples.gridworld.cli import main

    r, o = tmp_path / "results", tmp_path / "out"
    assert main(["--quick", "--seeds", "1", "--steps", "1024", "--expert-steps", "1024",
                 "--checkpoints", "1", "--demos-per-checkpoint", "2", "--demo-policy", "sampled",
                 "--eval-episodes", "2", "--repair-time-limit", "5", "--workers", "2",
                 "--engine", "ray", "--results", str(r), "--out", str(o)]) == 0
    local = json.loads((outputs[0] / "results.json").read_text())
    ray = json.loads((r / "results.json").read_text())
    assert ray["config"]["engine"] == "ray"
    assert set(ray["summary"]) == set(local["summary"])
    for key in ("per_demo",):
        assert ray["demos"][key] == local["demos"][key]
    strip = [{k: v for k, v in d.items() if k not in ("runtime", "hit_time_limit")}
             for d in local["repair"]["per_demo"]]
    assert [{k: v for k, v in d.items() if k not in ("runtime", "hit_time_limit")}
            for d in ray["repair"]["per_demo"]] == strip
