"""One job of the study, run in its own process: ``python -m examples.safety_gym.jobs JOB.json``.

A job is a JSON object with ``kind`` (``train``, ``safe_ppo``, ``demos``) and its arguments; it
writes its result (``job["result"]``) last, through a temporary file and a rename, so that a
result file exists only for a finished job: an interrupted job (Ctrl-C, a kill) leaves none
and runs again.

- ``train``: PPO of one (condition, seed) (:mod:`examples.safety_gym.agents`), its model
  (``<name>.zip``), its training episodes (``curves/<name>.csv``), then ``eval_episodes`` test
  episodes of its deterministic policy; every ``checkpoint_every`` updates (default 1) a
  checkpoint (:mod:`examples.safety_gym.checkpoint`), from which a killed run resumes;
- ``safe_ppo``: condition (b), OmniSafe's PPOLag (:mod:`examples.safety_gym.safe_ppo`), the
  same result file;
- ``demos``: the demo agent's episodes, the repair of the violating ones
  (:mod:`examples.safety_gym.demos`) and the pooled poses of the three potentials
  (``potentials.npz``: repaired, unrepaired, goal_relative).
"""
from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from examples.safety_gym import dataset, safe_ppo
from examples.safety_gym.agents import (condition_env, evaluate, load_ppo, make_ppo, Progress,
                                        progress_callback, reached_goal, train_record)
from examples.safety_gym.checkpoint import Checkpoint, checkpoint_callback
from examples.safety_gym.demos import (OK, dubins_limits, pooled_poses, record, repair_demo,
                                       summarize_repairs)
from examples.safety_gym.env import make_env
from examples.safety_gym.runner import die_with_parent
from examples.safety_gym.spec import SPEC_PATH
from examples.safety_gym.task import Task, register
from tbtc.fileio import atomic_write
from tbtc.models import Dubins
from tbtc.rl import Potential

__all__ = ["run_job", "main", "train", "write_json", "POTENTIAL_KEYS", "interruptible", "RACECAR"]

POTENTIAL_KEYS = {"tbt": "repaired", "unrepaired": "unrepaired", "goal_relative": "goal_relative"}


def write_json(path: Path, data: Any) -> None:
    """``data`` as JSON at ``path``, atomically (:func:`tbtc.fileio.atomic_write`); the
    temporary file ends in ``.tmp``, so that a glob of ``runs/*.json`` never reads one."""
    atomic_write(path, json.dumps(data, indent=1, default=float) + "\n", suffix=".tmp")


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def interruptible() -> None:
    """Ctrl-C and SIGTERM raise KeyboardInterrupt, also in a process started with SIGINT
    ignored (a background job of a shell, or a child of one)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)


def _potential(job: dict) -> Potential | None:
    key = POTENTIAL_KEYS.get(job["condition"])
    if key is None:
        return None
    poses = np.load(job["potentials"])[key]
    pose = ("rx", "ry") if key == "goal_relative" else ("x", "y")
    p = job["potential"]
    return Potential(poses, pose=pose, eps=p["eps"], alpha=p["alpha"], beta=p["beta"])


def predictor(model: Any, deterministic: bool) -> Any:
    """``obs -> action`` of an SB3 model."""
    return lambda obs: model.predict(obs, deterministic=deterministic)[0]


def train(job: dict, task: Task) -> dict:
    """A ``train`` job of either study: SB3's PPO on ``task``'s env of the job's condition,
    checkpointed every ``checkpoint_every`` updates, then its test episodes."""
    out = Path(job["dir"])
    (out / "curves").mkdir(parents=True, exist_ok=True)
    name = job["name"]
    t0 = time.perf_counter()
    ckpt = Checkpoint(out / "checkpoints", name)
    ckpt.remove_temporaries()
    state = ckpt.load()
    env, log = task.condition_env(job, task.potential(job), out / "curves" / f"{name}.csv",
                                  state["log"] if state else None)
    if state is None:
        model = make_ppo(env, job["seed"], job["ppo"])
    else:
        model = load_ppo(state["model"], env, job["seed"] + state["steps"])
        print(f"[{name}] resuming from the checkpoint at step {state['steps']}", flush=True)
    start = int(model.num_timesteps)
    progress = Progress(name, job["steps"], log, job["progress_every"], start=start)
    model.learn(total_timesteps=job["steps"] - start, reset_num_timesteps=state is None,
                callback=[progress_callback(progress),
                          checkpoint_callback(ckpt, log, job.get("checkpoint_every", 1))])
    progress(model.num_timesteps, force=True)
    model.save(out / f"{name}.zip")
    train_s = time.perf_counter() - t0
    ev = task.evaluate(predictor(model, True), job)
    print(f"[{name}] eval over {ev['episodes']} episodes: success {ev['success_rate']:.2f}, "
          f"cost/episode {ev['cost_mean']:.2f} ({time.perf_counter() - t0 - train_s:.0f} s)",
          flush=True)
    ckpt.clear()
    return train_record(job, log, model.num_timesteps, model.num_timesteps - start, train_s,
                        ev, time.perf_counter() - t0, f"{name}.zip", resumed_from=start)


# how far (rad) a repair may turn the car from the demo's own heading, the car linearized
# around the demo (tbtc.models.Dubins(steer=...)): a path round a hazard on the recorded line;
# reverse: speeds in [-v, v], as the car drives (the demo agent backs up for 30-100% of an
# episode against its yaw, which a forward-only model cannot follow)
STEER = 0.3


def demos(job: dict) -> dict:
    from stable_baselines3 import PPO

    t0 = time.perf_counter()
    agent = PPO.load(job["agent"], device="cpu")
    env = make_env(job["level"], hazards=job["hazards"])
    steps: list = []
    raw = record(predictor(agent, False), env, job["episodes"], job["seed"], steps)
    task = env.unwrapped.task           # its MuJoCo model exists once reset
    dt = float(task.sim_conf.frameskip_binom_n * task.model.opt.timestep)
    print(f"[demos] {len(raw)} episodes recorded in {time.perf_counter() - t0:.0f} s", flush=True)
    v, w = dubins_limits(raw, dt)
    model = Dubins(v=v, w=w, dt=dt, heading="heading", steer=STEER, reverse=True)
    records = []
    for i, d in enumerate(raw):
        r = dict(index=i, **repair_demo(d, model, job["repair_time_limit"]))
        records.append(r)
        if r["status"] != "unchanged":
            cost = "—" if r["cost"] is None else f"{r['cost']:.3f}"
            print(f"[demos] demo {i:02d} (n={r['length']}, {r['obstacles']} obstacles kept): "
                  f"{r['status']}, cost {cost}, {r['time_s']:.3f} s, ρ "
                  f"{r['robustness_before']:.3f} → {r['robustness_after']}", flush=True)
    stored, why = dataset.available()
    if stored:
        good, names = _as_datasets(job, env, raw, steps, records, model)
        print(f"[demos] Minari datasets {names[0]} and {names[1]} in {job['dir']}/datasets; "
              "the potentials read them back", flush=True)
    else:
        good, names = [r["columns"] for r in records if r["status"] in OK], None
        print(f"[demos] not stored as Minari datasets: {why}", flush=True)
    pots = dict(repaired=pooled_poses(good, False), unrepaired=pooled_poses(raw, False),
                goal_relative=pooled_poses(good, True))
    np.savez(Path(job["dir"]) / "potentials.npz", **pots)
    summary = summarize_repairs(records, f"Dubins(v={v:.3f} m/s, w={w:.3f} rad/s, dt={dt:g} s, "
                                         f"heading=recorded yaw ± {STEER} rad, reverse)")
    print(f"[demos] {summary['status_counts']}; repair time median "
          f"{summary['time_median_s']}, p95 {summary['time_p95_s']}", flush=True)
    return dict(summary, poses={k: int(p.shape[0]) for k, p in pots.items()},
                wall_s=time.perf_counter() - t0, potentials="potentials.npz",
                datasets=names and dict(demos=names[0], repaired=names[1], path="datasets"))


def _as_datasets(job: dict, env: Any, raw: list, steps: list, records: list,
                 model: Dubins) -> tuple[list, tuple[str, str]]:
    """Both datasets written (:mod:`examples.safety_gym.dataset`); the repaired and
    unchanged demos' columns read back from the repaired one."""
    with dataset.datasets_at(Path(job["dir"]) / "datasets"):
        src = dataset.write_demos(dataset.dataset_id(job["level"], "demos"), steps, raw, env,
                                  [job["seed"] + i for i in range(len(raw))])
        out = dataset.write_repaired(
            src, dataset.dataset_id(job["level"], "repaired"), records,
            SPEC_PATH.read_text(encoding="utf-8"),
            {"method": "landmark", "time_limit": job["repair_time_limit"], "steer": STEER},
            repr(model))
        back = dataset.read_columns(out, dataset.judged_signals)
    return [cols for meta, cols in back if meta["tbtc_status"] in OK], (src, out)


LEVELS = ("SafetyRacecarGoal1", "SafetyRacecarGoal2")

RACECAR = register(Task(
    names=LEVELS, name=lambda job: job["level"],
    env_cfgs=lambda job: {"hazards": int(job["hazards"])},
    build=lambda level, hazards=20: make_env(level, hazards=hazards),
    horizon=lambda env: int(env.task.num_steps), success=reached_goal,
    condition_env=lambda job, potential, path, state: condition_env(
        job["condition"], job["level"], job["hazards"], potential, path, job["ppo"]["gamma"],
        state),
    potential=_potential,
    evaluate=lambda predict, job: evaluate(predict, job["level"], job["hazards"],
                                           job["eval_episodes"])))

KINDS = {"train": lambda job: train(job, RACECAR),
         "safe_ppo": lambda job: safe_ppo.train(job, RACECAR), "demos": demos}


def run_job(job: dict, kinds: dict | None = None) -> dict:
    """Run ``job`` (one of ``kinds``, this study's by default) and write its result file;
    returns the result."""
    result = (KINDS if kinds is None else kinds)[job["kind"]](job)
    write_json(Path(job["result"]), result)
    return result


def main(argv: list[str], kinds: dict | None = None) -> int:
    """``python -m <study's jobs module> JOB.json``: one job, Ctrl-C leaving no result."""
    job = json.loads(Path(argv[0]).read_text(encoding="utf-8"))
    interruptible()
    try:
        die_with_parent()           # a job started by a worker ends with it (runner.py)
        run_job(job, kinds)
    except KeyboardInterrupt:
        print(f"[{job.get('name', job['kind'])}] interrupted; no result written", flush=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
