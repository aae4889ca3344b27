"""The command line: ``python -m examples.safety_gym single|multi [--quick] [--seeds N]
[--jobs N] [--out DIR] [--engine local|ray] [--address ADDR]``: the single-agent study of issue #14 (:mod:`examples.safety_gym.study`)
or the multi-agent one of issue #15 (:mod:`examples.safety_gym.multi.study`)."""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
from pathlib import Path

from examples.safety_gym import runner, safe_ppo
from examples.safety_gym.multi import study as multi
from examples.safety_gym.study import FULL, QUICK, run
from tbtc.errors import UsageError

__all__ = ["main", "safe_ppo_available"]


def safe_ppo_available() -> tuple[bool, str]:
    """Whether condition (b), OmniSafe's PPOLag, can run here, and why not."""
    return safe_ppo.available()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m examples.safety_gym",
                                 description="Safety-Gymnasium Racecar reach-avoid (issue #14)")
    sub = ap.add_subparsers(dest="study", required=True)
    s = sub.add_parser("single", help="the single-agent study: demos → repair → PPO conditions")
    m = sub.add_parser("multi", help="the multi-agent study (issue #15): two robots, two goals")
    for p, full, quick in ((s, FULL, QUICK), (m, multi.FULL, multi.QUICK)):
        p.add_argument("--quick", action="store_true",
                       help=f"a smoke run: {quick.seeds} seed, a few thousand steps, "
                            f"{quick.demo_episodes} demos and test episodes")
        p.add_argument("--seeds", type=int,
                       help=f"seeds per condition (default {full.seeds}; quick {quick.seeds})")
        p.add_argument("--steps", type=int, help=f"PPO steps per run (default {full.steps})")
        p.add_argument("--jobs", type=int, help=f"runs at a time (default {full.jobs})")
        p.add_argument("--out", type=Path, help="where runs, checkpoints and results go (default "
                       f"{full.out.relative_to(runner.ROOT)}; quick {quick.out})")
    m.add_argument("--demo-source", choices=("agent", "scripted"),
                   help="demos from the PPO demo agent (default) or the scripted controller")
    m.add_argument("--demo-episodes", type=int,
                   help=f"demos recorded (default {multi.FULL.demo_episodes})")
    m.add_argument("--eval-episodes", type=int,
                   help=f"test episodes per model (default {multi.FULL.eval_episodes})")
    for p in (s, m):
        p.add_argument("--engine", choices=runner.ENGINES,
                       help="where the jobs run: local worker processes (--jobs at a time, the "
                            "default) or Ray tasks (on the cluster at --address, else a local "
                            "Ray instance of --jobs CPUs)")
        p.add_argument("--address", help="the Ray cluster for --engine ray (HOST:PORT, as "
                                         "`ray start --head` prints it)")
    a = ap.parse_args(argv)
    if a.study == "multi":
        cfg = dataclasses.replace(multi.QUICK if a.quick else multi.FULL)
    else:
        cfg = dataclasses.replace(QUICK if a.quick else FULL)
    for name in ("seeds", "steps", "jobs", "out", "demo_source", "demo_episodes",
                 "eval_episodes", "engine", "address"):
        if getattr(a, name, None) is not None:
            setattr(cfg, name, getattr(a, name))
    budget = dataclasses.replace(cfg, out=multi.FULL.out, jobs=multi.FULL.jobs,
                                 engine=multi.FULL.engine, address=multi.FULL.address)
    if a.study == "multi" and not a.quick and budget != multi.FULL:
        cfg.mode = "reduced"             # results.md says it is not the paper's budget
    if cfg.seeds < 1 or cfg.jobs < 1 or cfg.steps < 1:
        ap.error("--seeds, --steps and --jobs are whole numbers >= 1")
    if cfg.address is not None and cfg.engine != "ray":
        ap.error("--address names a Ray cluster: add --engine ray")
    needs = ("stable_baselines3",) if a.study == "multi" else (
        "safety_gymnasium", "mujoco", "stable_baselines3")
    missing = [m for m in needs if importlib.util.find_spec(m) is None]
    if missing:                      # before any job starts: one message, no job tracebacks
        print(f"python -m examples.safety_gym: error: {', '.join(missing)} not installed in "
              f"this Python ({sys.executable}); the experiment has its own environment: "
              f"./run sg-setup, then ./run sg-{a.study}", file=sys.stderr)
        return 2
    if cfg.engine == "ray" and importlib.util.find_spec("ray") is None:
        print("python -m examples.safety_gym: error: "
              + runner.RAY_MISSING.format(python=sys.executable), file=sys.stderr)
        return 2
    cfg.out = cfg.out.resolve()
    study = multi.run if a.study == "multi" else run
    try:
        return study(cfg, "python -m examples.safety_gym " + " ".join(argv),
                     safe_ppo_available())
    except UsageError as err:        # the Ray cluster at --address cannot be reached
        print(f"python -m examples.safety_gym: error: {err}", file=sys.stderr)
        return 2
