"""The command line: ``python -m examples.gridworld [--quick | --full] [overrides]``."""
from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from examples.gridworld.pipeline import FULL, QUICK, Config, run

__all__ = ["main"]


def _budget(text: str) -> int | dict[int, int]:
    """``N`` or ``size=N,size=N`` (sizes 10, 15, 20)."""
    if "=" not in text:
        return int(float(text))
    return {int(k): int(float(v)) for k, v in (p.split("=") for p in text.split(","))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m examples.gridworld",
                                 description="Grid world: expert demos → TBT repair → potentials → PPO sparse vs shaped.")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="10×10, 3 seeds × 1e4 steps (default)")
    g.add_argument("--full", action="store_true", help="10/15/20 maps, 5 seeds, ablations")
    ap.add_argument("--sizes", type=int, nargs="+", help="grid sizes (10, 15, 20)")
    ap.add_argument("--seeds", type=int)
    ap.add_argument("--steps", type=_budget, help="PPO steps per run: N (every size) or "
                    "10=N,15=M,...")
    ap.add_argument("--expert-steps", type=_budget, help="as --steps, for the expert")
    ap.add_argument("--checkpoints", type=int)
    ap.add_argument("--demos-per-checkpoint", type=int)
    ap.add_argument("--demo-policy", help="'eps:<p>' (greedy, random action with "
                    "probability p; default eps:0.2) or 'sampled' (the stochastic policy)")
    ap.add_argument("--eval-episodes", type=int)
    ap.add_argument("--repair-method", choices=("milp", "landmark", "milp+landmark"))
    ap.add_argument("--repair-time-limit", type=float)
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--results", type=Path, help="where the small outputs go")
    ap.add_argument("--out", type=Path, help="where demos, repaired demos, models go")
    ap.add_argument("--engine", choices=("local", "ray"),
                    help="where the jobs run: local worker processes (--workers, the "
                         "default) or Ray tasks (--address, else a local Ray instance of "
                         "--workers CPUs)")
    ap.add_argument("--address", help="the Ray cluster for --engine ray")
    a = ap.parse_args(argv)
    base = FULL if a.full else QUICK
    cfg = Config(**{k: getattr(base, k) for k in base.__dataclass_fields__})
    if a.sizes:
        cfg.sizes = tuple(a.sizes)
    for name in ("seeds", "checkpoints", "demos_per_checkpoint", "demo_policy", "eval_episodes",
                 "repair_method", "repair_time_limit", "workers", "results", "out", "engine",
                 "address"):
        if getattr(a, name) is not None:
            setattr(cfg, name, getattr(a, name))
    for name in ("steps", "expert_steps"):
        value = getattr(a, name)
        if isinstance(value, int):
            setattr(cfg, name, {s: value for s in cfg.sizes})
        elif value:
            setattr(cfg, name, {**getattr(cfg, name), **value})
    missing = [s for s in cfg.sizes if s not in cfg.steps or s not in cfg.expert_steps]
    if missing:
        ap.error(f"no step budget for sizes {missing}: pass --steps and --expert-steps")
    if cfg.address is not None and cfg.engine != "ray":
        ap.error("--address names a Ray cluster: add --engine ray")
    if a.no_ablations:
        cfg.ablations = False
    cfg.results, cfg.out = cfg.results.resolve(), cfg.out.resolve()
    if importlib.util.find_spec("minari") is None:
        print("error: the grid-world pipeline stores its demonstrations as Minari datasets "
              "and needs minari; pip install 'tbtc[data]'", file=sys.stderr)
        return 2
    run(cfg, "python -m examples.gridworld " + " ".join(argv if argv is not None
                                                         else sys.argv[1:]))
    return 0
