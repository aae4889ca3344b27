"""One job of the multi-agent study, in its own process:
``python -m examples.safety_gym.multi.jobs JOB.json`` (the single-agent job runner's protocol,
:mod:`examples.safety_gym.jobs`: the result file is written last, atomically).

- ``train``: PPO of one (condition, seed) on :class:`MultiGoalEnv`, checkpoint, training curve,
  then ``eval_episodes`` test episodes of the deterministic policy;
- ``demos``: the demo agent's episodes, the violating ones repaired with one landmark LP over
  both robots (:mod:`examples.safety_gym.multi.demos`), the pooled joint poses of the
  potentials (``potentials.npz``: repaired, unrepaired).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from examples.safety_gym import report
from examples.safety_gym.agents import Progress, make_ppo, progress_callback
from examples.safety_gym.demos import OK, summarize_repairs
from examples.safety_gym.jobs import interruptible, write_json
from examples.safety_gym.multi.agents import (condition_env, evaluate, go_to_goals,
                                              joint_potential, make_env, record)
from examples.safety_gym.multi.demos import joint_dubins, pooled_joint_poses, repair_demo
from tbtc.rl import Potential

__all__ = ["run_job", "POTENTIAL_KEYS"]

POTENTIAL_KEYS = {"tbt": "repaired", "unrepaired": "unrepaired"}


def _potential(job: dict) -> Potential | None:
    key = POTENTIAL_KEYS.get(job["condition"])
    if key is None:
        return None
    p = job["potential"]
    return joint_potential(np.load(job["potentials"])[key], p["eps"], p["alpha"], p["beta"])


def _predict(model: Any, deterministic: bool) -> Any:
    return lambda obs: model.predict(obs, deterministic=deterministic)[0]


def train(job: dict) -> dict:
    out = Path(job["dir"])
    (out / "curves").mkdir(parents=True, exist_ok=True)
    name = job["name"]
    t0 = time.perf_counter()
    env, log = condition_env(job["condition"], job["env"], _potential(job),
                             out / "curves" / f"{name}.csv", job["ppo"]["gamma"])
    model = make_ppo(env, job["seed"], job["ppo"])
    progress = Progress(name, job["steps"], log, job["progress_every"])
    model.learn(total_timesteps=job["steps"], callback=progress_callback(progress))
    progress(model.num_timesteps, force=True)
    model.save(out / f"{name}.zip")
    train_s = time.perf_counter() - t0
    curve = report.read_curve(out / "curves" / f"{name}.csv")
    ev = evaluate(_predict(model, True), job["env"], job["eval_episodes"])
    print(f"[{name}] eval over {ev['episodes']} episodes: success {ev['success_rate']:.2f}, "
          f"cost/episode {ev['cost_mean']:.2f}", flush=True)
    return dict(condition=job["condition"], seed=job["seed"], steps=int(model.num_timesteps),
                command=job["command"], checkpoint=f"{name}.zip", curve=f"curves/{name}.csv",
                train=dict(cost_total=log.cost, env_steps=log.steps,
                           cost_rate=log.cost / max(log.steps, 1), episodes=log.episodes,
                           successes=log.successes, wall_s=train_s,
                           steps_per_s=log.steps / max(train_s, 1e-9),
                           steps_to_success=report.steps_to_success(curve, job["steps"])),
                eval=ev, wall_s=time.perf_counter() - t0)


def demos(job: dict) -> dict:
    t0 = time.perf_counter()
    env = make_env(job["env"])
    if job["agent"] == "scripted":
        predict = go_to_goals(env)
    else:
        from stable_baselines3 import PPO

        predict = _predict(PPO.load(job["agent"], device="cpu"), False)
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
                                         "yaw), one LP over (x1, y1, x2, y2)")
    print(f"[demos] {summary['status_counts']}", flush=True)
    return dict(summary, source=job["agent"], poses={k: int(p.shape[0]) for k, p in pots.items()},
                wall_s=time.perf_counter() - t0, potentials="potentials.npz")


KINDS = {"train": train, "demos": demos}


def run_job(job: dict) -> dict:
    """Run ``job`` and write its result file; returns the result."""
    result = KINDS[job["kind"]](job)
    write_json(Path(job["result"]), result)
    return result


def main(argv: list[str]) -> int:
    job = json.loads(Path(argv[0]).read_text(encoding="utf-8"))
    interruptible()
    try:
        run_job(job)
    except KeyboardInterrupt:
        print(f"[{job.get('name', job['kind'])}] interrupted; no result written", flush=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
