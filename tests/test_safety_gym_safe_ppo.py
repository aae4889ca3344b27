"""examples/safety_gym/safe_ppo.py: condition (b), OmniSafe's PPOLag on the study's task.

The config mapping and the study's plan are pure Python (they run in the main .venv too); the
quick training run needs the experiment's own environment with OmniSafe (``./run sg-test``:
requirements/safety_gym.lock installs omnisafe 0.5.0) and is skipped elsewhere.
"""
from __future__ import annotations

import csv
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from examples.safety_gym import report, safe_ppo, study
from examples.safety_gym.agents import PPO_SETTINGS
from tbtc.errors import UsageError

needs_omnisafe = pytest.mark.skipif(
    importlib.util.find_spec("safety_gymnasium") is None
    or importlib.util.find_spec("omnisafe") is None,
    reason="needs safety-gymnasium and OmniSafe (the experiment's environment: ./run sg-test)")


def test_the_papers_ppo_settings_map_onto_ppolag_keys(tmp_path):
    cfg = safe_ppo.omnisafe_config(PPO_SETTINGS, 250_000, 3, tmp_path, {"hazards": 20})
    algo, model = cfg["algo_cfgs"], cfg["model_cfgs"]
    assert (algo["steps_per_epoch"], algo["update_iters"], algo["batch_size"]) == (8192, 10, 256)
    assert (algo["target_kl"], algo["gamma"], algo["cost_gamma"]) == (0.2, 0.99, 0.99)
    for net in (model["actor"], model["critic"]):
        assert net == dict(hidden_sizes=[256, 256], activation="relu", lr=3e-4)
    assert model["linear_lr_decay"] is False and algo["obs_normalize"] is False
    # SB3 runs whole rollouts until it has at least the budget: 31 × 8192
    assert cfg["train_cfgs"]["total_steps"] == 253_952
    assert cfg["logger_cfgs"]["use_wandb"] is False and cfg["seed"] == 3
    assert cfg["lagrange_cfgs"]["cost_limit"] == safe_ppo.COST_LIMIT
    assert cfg["env_cfgs"] == {"hazards": 20}


def test_a_rollout_shorter_than_the_horizon_is_refused(tmp_path):
    with pytest.raises(UsageError, match="n_steps >= 1000"):
        safe_ppo.omnisafe_config(dict(PPO_SETTINGS, n_steps=512), 2048, 1, tmp_path, {"hazards": 20})


def test_safe_ppo_jobs_need_no_demos_and_run_in_the_first_stage(tmp_path):
    cfg = study.Config(out=tmp_path, seeds=2)
    stages = study.plan(cfg, "cmd", study.TRAINED + ("safe_ppo",))
    first = {j["name"]: j["kind"] for j in stages[0]}
    assert first["safe_ppo_s1"] == first["safe_ppo_s2"] == "safe_ppo"
    assert not any(j["condition"] == "safe_ppo" for j in stages[2])
    assert "safe_ppo" in report.CONDITIONS


def _job(out: Path, steps: int) -> dict:
    (out / "runs").mkdir()
    return dict(kind="safe_ppo", name="safe_ppo_s1", level="SafetyRacecarGoal1", hazards=20,
                dir=str(out), result=str(out / "runs" / "safe_ppo_s1.json"),
                command="test", condition="safe_ppo", seed=1, steps=steps, eval_episodes=2,
                progress_every=1e9, checkpoint_every=1,
                ppo=dict(PPO_SETTINGS, n_steps=1024, batch_size=256, n_epochs=1))


@needs_omnisafe
def test_a_quick_run_writes_a_valid_result_file(tmp_path):
    from examples.safety_gym import jobs

    job = _job(tmp_path, 1024)
    jobs.run_job(job)
    r = json.loads(Path(job["result"]).read_text(encoding="utf-8"))
    assert (r["condition"], r["seed"], r["steps"]) == ("safe_ppo", 1, 1024)
    train = r["train"]
    assert train["env_steps"] == 1024
    assert train["cost_rate"] == pytest.approx(train["cost_total"] / train["env_steps"])
    with open(tmp_path / r["curve"], newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == train["episodes"] >= 1        # the builder truncates at 1000 steps
    assert all(int(row["step"]) <= 1024 for row in rows)
    assert train["successes"] == sum(int(row["success"]) for row in rows)
    ev = r["eval"]
    assert ev["episodes"] == 2 and 0.0 <= ev["success_rate"] <= 1.0 and ev["cost_mean"] >= 0.0
    assert (tmp_path / r["checkpoint"]).exists()
    assert r["omnisafe"]["cost_limit"] == safe_ppo.COST_LIMIT
    assert r["omnisafe"]["lagrange_multiplier"] >= 0.0
    # the study's aggregation reads it like every other condition's
    agg = report.aggregate([r], {})
    assert agg["conditions"]["safe_ppo"]["seeds"] == [1]


@needs_omnisafe
def test_a_killed_run_resumes_from_its_checkpoint(tmp_path, capsys):
    from examples.safety_gym import jobs

    job = _job(tmp_path, 3 * 1024)
    path = tmp_path / "runs" / "safe_ppo_s1.job.json"
    path.write_text(json.dumps(job), encoding="utf-8")
    ckpt = tmp_path / "checkpoints" / "safe_ppo_s1.pt"
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join(filter(None, [str(study.ROOT),
                                                        os.environ.get("PYTHONPATH")])))
    proc = subprocess.Popen([sys.executable, "-m", "examples.safety_gym.jobs", str(path)],
                            cwd=study.ROOT, env=env, stdout=subprocess.DEVNULL)
    try:
        while proc.poll() is None and not ckpt.exists():
            time.sleep(0.02)
        assert proc.poll() is None, "the job finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not Path(job["result"]).exists()

    r = jobs.run_job(job)
    assert "resuming from the checkpoint at step 1024" in capsys.readouterr().out
    assert r["resumed_from"] == 1024
    assert r["steps"] == r["train"]["env_steps"] == 3 * 1024
    with open(tmp_path / r["curve"], newline="", encoding="utf-8") as f:
        steps = [int(row["step"]) for row in csv.DictReader(f)]
    assert steps == sorted(steps) and len(steps) == r["train"]["episodes"]
    assert any(k <= 1024 for k in steps) and any(k > 1024 for k in steps)
    assert not ckpt.exists()


def test_the_multi_agent_study_runs_safe_ppo_in_its_first_stage_too(tmp_path):
    import dataclasses

    from examples.safety_gym.multi import study as multi

    cfg = dataclasses.replace(multi.FULL, out=tmp_path, seeds=2)
    stages = multi.plan(cfg, "cmd", multi.TRAINED + ("safe_ppo",))
    first = {j["name"]: (j["kind"], j["module"]) for j in stages[0]}
    assert first["safe_ppo_s2"] == ("safe_ppo", "examples.safety_gym.multi.jobs")
    assert not any(j["condition"] == "safe_ppo" for j in stages[2])


@needs_omnisafe
def test_a_quick_multi_agent_run_trains_ppolag_on_the_two_robot_env(tmp_path, capsys):
    from examples.safety_gym.multi import jobs as multi_jobs

    (tmp_path / "runs").mkdir()
    job = dict(kind="safe_ppo", module="examples.safety_gym.multi.jobs", name="safe_ppo_s1",
               env=dict(hazards=20, vases=1, max_steps=200), dir=str(tmp_path),
               result=str(tmp_path / "runs" / "safe_ppo_s1.json"), command="test",
               condition="safe_ppo", seed=1, steps=1024, eval_episodes=2, progress_every=0.0,
               ppo=dict(PPO_SETTINGS, n_steps=1024, batch_size=256, n_epochs=1))
    from examples.safety_gym import jobs

    r = jobs.run_job(job, multi_jobs.KINDS)
    assert (r["condition"], r["steps"]) == ("safe_ppo", 1024)
    assert r["train"]["env_steps"] == 1024 and r["train"]["episodes"] >= 5   # 200-step cap
    assert r["eval"]["episodes"] == 2 and r["omnisafe"]["lagrange_multiplier"] >= 0.0
    assert report.aggregate([r], {})["conditions"]["safe_ppo"]["seeds"] == [1]
    # progress lines come from inside OmniSafe's learn loop, not only the final one
    steps = [line for line in capsys.readouterr().out.splitlines()
             if line.startswith("[safe_ppo_s1]") and "/1024 steps" in line]
    assert len(steps) > 2, steps
