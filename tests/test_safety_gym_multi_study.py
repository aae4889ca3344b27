"""examples/safety_gym/multi: the repair of two-robot demos and the study end to end (issue #15).

Needs stable-baselines3 (the main .venv and .venv-sg both have it), not safety-gymnasium: the
env is numpy.  The study runs on a tiny budget (one seed, 256 PPO steps, scripted demos as in
``--quick``): its jobs run as subprocesses, write results and checkpoints, a second run skips
them, and results.json holds per condition the per-seed success rate, cost rate, evaluation
cost, steps and command.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

import tbtc
from examples.safety_gym.multi import study
from examples.safety_gym.multi.agents import go_to_goals, record
from examples.safety_gym.multi.demos import joint_dubins, repair_demo
from examples.safety_gym.multi.env import MultiGoalEnv
from examples.safety_gym.multi.spec import SPEC_PATH

needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                               reason="stable-baselines3 is not installed here")


@pytest.fixture(scope="module")
def scripted_demos():
    env = MultiGoalEnv(max_steps=300)
    return [e["columns"] for e in record(go_to_goals(env), env, 6, 0)]


def test_a_repaired_demo_satisfies_the_spec_within_both_robots_dynamics(scripted_demos):
    model = joint_dubins(scripted_demos, 0.02)
    spec = tbtc.load(SPEC_PATH)
    repaired = 0
    for demo in scripted_demos:
        r = repair_demo(demo, model, 20.0)
        if r["status"] != "repaired":
            continue
        repaired += 1
        cols = {k: np.asarray(v) for k, v in r["columns"].items()}
        assert r["robustness_before"] <= 0 < r["robustness_after"]
        assert spec.robustness(cols) == pytest.approx(r["robustness_after"])
        for j in (1, 2):               # each step within the linearized, steered Dubins model
            dyn = model.models[j - 1]
            th = np.unwrap(np.asarray(demo[f"heading{j}"]))[:-1]
            x0, y0 = np.asarray(demo[f"x{j}"]), np.asarray(demo[f"y{j}"])
            vbar = np.clip((np.diff(x0) * np.cos(th) + np.diff(y0) * np.sin(th)) / dyn.dt,
                           -dyn.v, dyn.v)       # the recording's signed speed (reverse)
            dx, dy = np.diff(cols[f"x{j}"]), np.diff(cols[f"y{j}"])
            along = dx * np.cos(th) + dy * np.sin(th)          # dt · v_t, |v_t| <= v
            assert np.all(np.abs(along) <= dyn.v * dyn.dt + 1e-6)
            lateral = -dx * np.sin(th) + dy * np.cos(th)       # dt · v̄ · (θ_t − θ̄_t)
            assert np.all(np.abs(lateral) <= dyn.dt * np.abs(vbar) * dyn.steer + 1e-6)
            assert cols[f"x{j}"][0] == demo[f"x{j}"][0]
            np.testing.assert_array_equal(cols[f"heading{j}"], demo[f"heading{j}"])
    assert repaired >= 1


def test_quick_plan_takes_scripted_demos_and_trains_no_demo_agent(tmp_path):
    cfg = dataclasses.replace(study.QUICK, out=tmp_path)
    stages = study.plan(cfg, "cmd")
    assert [j["name"] for j in stages[0]] == ["expert_s1"]
    assert stages[1][0]["agent"] == "scripted"
    assert {j["condition"] for j in stages[2]} == {"tbt", "unrepaired"}
    assert all(j["module"] == "examples.safety_gym.multi.jobs" for s in stages for j in s)
    full = study.plan(dataclasses.replace(study.FULL, out=tmp_path), "cmd")
    assert full[0][0]["name"] == "demo_agent" and full[1][0]["agent"].endswith("demo_agent.zip")
    assert len(full[2]) == 2 * study.FULL.seeds


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("multi")
    cfg = dataclasses.replace(study.QUICK, out=out, steps=256, eval_episodes=2,
                              env=dict(study.QUICK.env, max_steps=200),
                              ppo=dict(study.QUICK.ppo, n_steps=128, batch_size=64, n_epochs=1),
                              progress_every=1e9)
    lines: list[str] = []
    rc = study.run(cfg, "test", (False, "not under test"), lines.append)
    return cfg, rc, lines


@needs_sb3
def test_every_stage_runs_and_results_json_has_each_conditions_per_seed_numbers(tiny):
    cfg, rc, lines = tiny
    assert rc == 0, lines
    demos = json.loads((cfg.out / "runs" / "demos.json").read_text())
    assert demos["demos"] == cfg.demo_episodes and demos["source"] == "scripted"
    assert demos["poses"]["unrepaired"] > 0
    results = json.loads((cfg.out / "results.json").read_text())
    conds = results["aggregate"]["conditions"]
    assert set(conds) | set(results["aggregate"]["not_run"]) == set(study.TRAINED) | {"safe_ppo"}
    assert "expert" in conds and "unrepaired" in conds
    for c in conds.values():
        assert c["seeds"] == [1] and c["steps"][0] >= 256 and c["commands"] == ["test"]
        for key in ("success_rate", "cost_mean", "cost_rate"):
            assert len(c[key]["per_seed"]) == 1 and c[key]["per_seed"][0] >= 0
    for r in results["runs"].values():
        assert (cfg.out / r["checkpoint"]).exists() and r["eval"]["episodes"] == 2
        assert r["train"]["env_steps"] == r["steps"]
    assert "claim" in results and "47% lower" in (cfg.out / "results.md").read_text()


@needs_sb3
def test_a_second_run_skips_every_finished_job(tiny):
    cfg, _, _ = tiny
    lines: list[str] = []
    assert study.run(cfg, "test", (False, "not under test"), lines.append) == 0
    assert not any(line.startswith("  queued") for line in lines), lines
