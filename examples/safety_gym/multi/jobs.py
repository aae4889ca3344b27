"""One job of the multi-agent study, in its own process:
``python -m examples.safety_gym.multi.jobs JOB.json`` (the single-agent job runner's protocol,
:mod:`examples.safety_gym.jobs`: the result file is written last, atomically).

- ``train``: PPO of one (condition, seed) on :class:`MultiGoalEnv` (the single-agent study's
  :func:`examples.safety_gym.jobs.train` on the task :data:`MULTI`): checkpoints from which a
  killed run resumes, training curve, then ``eval_episodes`` test episodes of the
  deterministic policy;
- ``safe_ppo``: OmniSafe's PPOLag on the same task (:mod:`examples.safety_gym.safe_ppo`);
- ``demos``: the demo agent's episodes, the violating ones repaired with one landmark LP over
  both robots (:mod:`examples.safety_gym.multi.demos`), the pooled joint poses of the
  potentials (``potentials.npz``: repaired, unrepaired).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from examples.safety_gym import jobs, safe_ppo
from examples.safety_gym.demos import OK, summarize_repairs
from examples.safety_gym.multi.agents import (condition_env, evaluate, go_to_goals,
                                              joint_potential, make_env, record, succeeded)
from examples.safety_gym.multi.demos import STEER, joint_dubins, pooled_joint_poses, repair_demo
from examples.safety_gym.task import Task, register
from tbtc.rl import Potential

__all__ = ["KINDS", "MULTI", "POTENTIAL_KEYS"]

POTENTIAL_KEYS = {"tbt": "repaired", "unrepaired": "unrepaired"}


def _potential(job: dict) -> Potential | None:
    key = POTENTIAL_KEYS.get(job["condition"])
    if key is None:
        return None
    p = job["potential"]
    return joint_potential(np.load(job["potentials"])[key], p["eps"], p["alpha"], p["beta"])


MULTI = register(Task(
    names=("MultiGoal",), name=lambda job: "MultiGoal", env_cfgs=lambda job: dict(job["env"]),
    build=lambda name, **env_kw: make_env(env_kw), horizon=lambda env: int(env.max_steps),
    success=succeeded,
    condition_env=lambda job, potential, path, state: condition_env(
        job["condition"], job["env"], potential, path, job["ppo"]["gamma"], state),
    potential=_potential,
    evaluate=lambda predict, job: evaluate(predict, job["env"], job["eval_episodes"])))


def demos(job: dict) -> dict:
    t0 = time.perf_counter()
    env = make_env(job["env"])
    if job["agent"] == "scripted":
        predict = go_to_goals(env)
    else:
        from stable_baselines3 import PPO

        predict = jobs.predictor(PPO.load(job["agent"], device="cpu"), False)
    raw = [e["columns"] for e in record(predict, env, job["episodes"], job["seed"])]
    print(f"[demos] {len(raw)} episodes of {job['agent']} recorded in "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    model = joint_dubins(raw, env.dynamics.dt)
    records = []
    for i, d in enumerate(raw):
        r = dict(index=i, **repair_demo(d, model, job["repair_time_limit"]))
        records.append(r)
        if r["status"] != "unchanged":
            print(f"[demos] demo {i:02d} (n={r['length']}, {r['obstacles']} obstacles kept): "
                  f"{r['status']}, {r['time_s']:.2f} s, ρ {r['robustness_before']:.3f} → "
                  f"{r['robustness_after']}", flush=True)
    good = [r["columns"] for r in records if r["status"] in OK]
    pots = dict(repaired=pooled_joint_poses(good), unrepaired=pooled_joint_poses(raw))
    np.savez(Path(job["dir"]) / "potentials.npz", **pots)
    d1 = model.models[0]
    summary = summarize_repairs(records, f"Product of two Dubins(v={d1.v:.3f} m/s, "
                                         f"w={d1.w:.3f} rad/s, dt={d1.dt:g} s, heading=recorded "
                                         f"yaw ± {STEER} rad, reverse), one LP over "
                                         "(x1, y1, x2, y2)")
    print(f"[demos] {summary['status_counts']}", flush=True)
    return dict(summary, source=job["agent"], poses={k: int(p.shape[0]) for k, p in pots.items()},
                wall_s=time.perf_counter() - t0, potentials="potentials.npz")


KINDS = {"train": lambda job: jobs.train(job, MULTI),
         "safe_ppo": lambda job: safe_ppo.train(job, MULTI), "demos": demos}


if __name__ == "__main__":
    sys.exit(jobs.main(sys.argv[1:], KINDS))
