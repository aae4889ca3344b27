"""examples/safety_gym/checkpoint.py: a train job killed mid-run resumes from its checkpoint.

Needs the experiment's own environment (``./run sg-test``); skipped where safety-gymnasium is
not installed.  The job runs as the study runs it, a subprocess, and is killed (SIGKILL, no
clean-up) as soon as its first checkpoint exists; the same job run again must continue from
that step, not from zero, and its counters and training-episode log must add up.  The
restore of the episode log is checked on a 3-step stand-in env (no safety-gymnasium needed).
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

import gymnasium as gym
import numpy as np

from examples.safety_gym import jobs, study
from examples.safety_gym.agents import EpisodeLog
from examples.safety_gym.checkpoint import Checkpoint

needs_sg = pytest.mark.skipif(
    importlib.util.find_spec("safety_gymnasium") is None,
    reason="safety-gymnasium is not installed here (it needs gymnasium 0.28 and its own "
           "environment): ./run sg-test runs these tests in .venv-sg")

N_STEPS = 128
STEPS = 8 * N_STEPS


def _job(out: Path) -> tuple[dict, Path]:
    (out / "runs").mkdir(parents=True)
    job = dict(kind="train", name="expert_s1", level="SafetyRacecarGoal1", hazards=20,
               dir=str(out), result=str(out / "runs" / "expert_s1.json"), command="test",
               condition="expert", seed=1, steps=STEPS, eval_episodes=1, progress_every=1e9,
               checkpoint_every=1, potentials="", potential={},
               ppo=dict(study.QUICK.ppo, n_steps=N_STEPS, batch_size=64, n_epochs=1))
    path = out / "runs" / "expert_s1.job.json"
    path.write_text(json.dumps(job), encoding="utf-8")
    return job, path


def _kill_at_first_checkpoint(path: Path, ckpt: Checkpoint) -> int:
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join(filter(None, [str(study.ROOT),
                                                        os.environ.get("PYTHONPATH")])))
    proc = subprocess.Popen([sys.executable, "-m", "examples.safety_gym.jobs", str(path)],
                            cwd=study.ROOT, env=env, stdout=subprocess.DEVNULL)
    try:
        while proc.poll() is None and ckpt.load() is None:
            time.sleep(0.02)
        assert proc.poll() is None, "the job finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    return ckpt.load()["steps"]


@needs_sg
def test_a_killed_train_job_resumes_from_its_checkpoint(tmp_path, capsys):
    job, path = _job(tmp_path)
    ckpt = Checkpoint(tmp_path / "checkpoints", job["name"])
    at = _kill_at_first_checkpoint(path, ckpt)
    assert at > 0 and at % N_STEPS == 0 and at < STEPS
    assert not Path(job["result"]).exists()

    result = jobs.run_job(job)
    assert f"resuming from the checkpoint at step {at}" in capsys.readouterr().out
    assert result["resumed_from"] == at
    assert result["steps"] == STEPS and result["train"]["env_steps"] == STEPS
    with open(tmp_path / result["curve"], newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["step"]) for r in rows]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)   # none written twice
    assert all(k <= STEPS for k in steps) and result["train"]["episodes"] == len(rows)
    assert result["train"]["successes"] == sum(int(r["success"]) for r in rows)
    assert result["train"]["cost_total"] >= sum(float(r["cost"]) for r in rows)
    assert ckpt.load() is None and not list(ckpt.folder.glob("*"))   # a finished run clears
    assert (tmp_path / result["checkpoint"]).exists()


@needs_sg
def test_without_a_checkpoint_a_job_starts_from_zero(tmp_path):
    job, _ = _job(tmp_path)
    job["steps"] = N_STEPS
    result = jobs.run_job(job)
    assert result["resumed_from"] == 0 and result["train"]["env_steps"] == result["steps"]


class _Walk(gym.Env):
    """Episodes of 3 steps, cost 1 per step, never at the goal."""
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        info = dict(cost=1.0, x=0.0, y=0.0, goal=np.array([5.0, 5.0]), collision=False)
        return np.zeros(1, np.float32), 0.0, self.t == 3, False, info


def _episodes(log: EpisodeLog, steps: int) -> None:
    log.reset()
    for _ in range(steps):
        if log.step(np.zeros(1))[2]:
            log.reset()


def test_restore_keeps_the_counters_and_drops_the_rows_written_after_the_checkpoint(tmp_path):
    path = tmp_path / "curve.csv"
    log = EpisodeLog(_Walk(), path)
    _episodes(log, 7)                      # episodes end at steps 3 and 6; step 7 in progress
    state = log.state()
    _episodes(log, 6)                      # then a killed run wrote more: steps 10 and 13
    assert len(path.read_text().splitlines()) == 1 + 4
    resumed = EpisodeLog(_Walk(), path, state)
    assert resumed.state() == state == dict(steps=7, cost=7.0, episodes=2, successes=0,
                                            recent=[0, 0])
    assert [r.split(",")[0] for r in path.read_text().splitlines()[1:]] == ["3", "6"]
    _episodes(resumed, 3)                  # a new episode from step 8, ends at 10
    assert path.read_text().splitlines()[-1].startswith("10,")
    assert resumed.steps == 10 and resumed.episodes == 3
