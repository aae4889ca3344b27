"""examples/safety_gym/study.py end to end on a tiny budget (issue #14).

Needs the experiment's own environment (``./run sg-test``); skipped where safety-gymnasium is
not installed, as in the main .venv.  One seed of every trained condition, 256 PPO steps, one
demo and one test episode: it checks that the jobs run as subprocesses, write their results
and checkpoints, that a second run skips them, and that the results files are written.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import json

import pytest

if importlib.util.find_spec("safety_gymnasium") is None:
    pytest.skip("safety-gymnasium is not installed here (it needs gymnasium 0.28 and its own "
                "environment): ./run sg-test runs these tests in .venv-sg", allow_module_level=True)

from examples.safety_gym import study  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("single")
    cfg = dataclasses.replace(study.QUICK, out=out, steps=256, demo_steps=256, demo_episodes=1,
                              eval_episodes=1, ppo=dict(study.QUICK.ppo, n_steps=128,
                                                        batch_size=64, n_epochs=1),
                              repair_time_limit=2.0, progress_every=1e9)
    lines: list[str] = []
    rc = study.run(cfg, "test", (False, "not under test"), lines.append)
    return cfg, rc, lines


def test_every_stage_runs_and_writes_its_results(tiny):
    cfg, rc, lines = tiny
    assert rc == 0, lines
    runs = cfg.out / "runs"
    assert (runs / "demo_agent.json").exists() and (cfg.out / "demo_agent.zip").exists()
    demos = json.loads((runs / "demos.json").read_text())
    assert demos["demos"] == 1 and sum(demos["status_counts"].values()) == 1
    results = json.loads((cfg.out / "results.json").read_text())
    conds = results["aggregate"]["conditions"]
    assert "expert" in conds and "unrepaired" in conds
    ran = set(conds) | set(results["aggregate"]["not_run"])
    assert ran == set(study.TRAINED) | {"safe_ppo"}
    for name, r in results["runs"].items():
        assert r["steps"] >= 256 and (cfg.out / r["checkpoint"]).exists()
        assert 0.0 <= r["eval"]["success_rate"] <= 1.0 and r["eval"]["episodes"] == 1
        assert r["train"]["env_steps"] == r["steps"]
    assert "| expert | 1 |" in (cfg.out / "results.md").read_text()


def test_a_second_run_skips_every_finished_job(tiny):
    cfg, _, _ = tiny
    lines: list[str] = []
    assert study.run(cfg, "test", (False, "not under test"), lines.append) == 0
    assert not any(line.startswith("  queued") for line in lines), lines
    assert sum("skipping" in line for line in lines) == 3
