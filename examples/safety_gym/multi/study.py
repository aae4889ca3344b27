"""The multi-agent study of issue #15 as resumable jobs: ``python -m examples.safety_gym multi
[--quick] [--seeds 5] [--jobs 2] [--out DIR]`` (``./run sg-multi``).

The single-agent study's machinery (:mod:`examples.safety_gym.study`: job files, result files
that make a rerun skip finished jobs, Ctrl-C handling, two at a time) runs this study's jobs
(:mod:`examples.safety_gym.multi.jobs`):

1. ``demo_agent`` (PPO on the env's reward, no cost penalty), the ``expert`` runs and, when
   OmniSafe is installed, the ``safe_ppo`` runs (PPOLag, :mod:`examples.safety_gym.safe_ppo`)
   (``--quick`` takes its demos from a scripted controller instead, ``agents.go_to_goals``);
2. ``demos``: 50 episodes, the violating ones repaired (one LP over both robots), potentials;
3. the shaped conditions: ``tbt`` (repaired demos), ``unrepaired``;
4. results.json, results.md, learning_curves.png in ``--out``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from examples.safety_gym.agents import PPO_SETTINGS
from examples.safety_gym.multi import results_md
from examples.safety_gym.multi.jobs import POTENTIAL_KEYS
from examples.safety_gym.study import NO_DEMOS, add_plot, collect, execute

__all__ = ["MultiConfig", "QUICK", "FULL", "plan", "run", "RESULTS", "TRAINED"]

RESULTS = Path(__file__).resolve().parents[1] / "results" / "multi"
TRAINED = ("expert", "tbt", "unrepaired")
MODULE = "examples.safety_gym.multi.jobs"


@dataclass
class MultiConfig:
    mode: str = "full"
    env: dict = field(default_factory=lambda: dict(hazards=20, vases=1, max_steps=1000))
    seeds: int = 5
    steps: int = 500_000
    demo_steps: int = 500_000
    demo_episodes: int = 50
    demo_source: str = "agent"      # or "scripted": agents.go_to_goals (the --quick default)
    eval_episodes: int = 100
    ppo: dict = field(default_factory=lambda: dict(PPO_SETTINGS))
    alpha: float = 0.4
    beta: float = 0.2
    eps: float = 1.0
    repair_time_limit: float = 30.0
    jobs: int = 2
    engine: str = "local"           # or "ray" (examples/safety_gym/runner.py)
    address: str | None = None      # the Ray cluster; None: a local Ray instance
    progress_every: float = 60.0
    out: Path = RESULTS


FULL = MultiConfig()
QUICK = MultiConfig(mode="quick", env=dict(hazards=20, vases=1, max_steps=250), seeds=1,
                    steps=2048, demo_steps=2048, demo_episodes=4, demo_source="scripted",
                    eval_episodes=4,
                    ppo=dict(PPO_SETTINGS, n_steps=1024), repair_time_limit=4.0,
                    progress_every=5.0, out=Path("/tmp/sg-multi-quick"))


def _job(cfg: MultiConfig, command: str, kind: str, name: str, **kw: Any) -> dict:
    return dict(kind=kind, module=MODULE, name=name, env=cfg.env, dir=str(cfg.out),
                result=str(cfg.out / "runs" / f"{name}.json"), command=command, **kw)


def plan(cfg: MultiConfig, command: str, conditions: tuple[str, ...] = TRAINED
         ) -> list[list[dict]]:
    """The jobs in stages: a stage starts when the one before it has finished."""
    train = dict(ppo=cfg.ppo, eval_episodes=cfg.eval_episodes, progress_every=cfg.progress_every,
                 potentials=str(cfg.out / "potentials.npz"),
                 potential=dict(alpha=cfg.alpha, beta=cfg.beta, eps=cfg.eps))
    demo = _job(cfg, command, "train", "demo_agent", condition="demo", seed=0,
                steps=cfg.demo_steps, **train)
    agent = str(cfg.out / "demo_agent.zip") if cfg.demo_source == "agent" else "scripted"
    demos = _job(cfg, command, "demos", "demos", agent=agent,
                 episodes=cfg.demo_episodes, seed=500, repair_time_limit=cfg.repair_time_limit)
    runs = [_job(cfg, command, "safe_ppo" if c == "safe_ppo" else "train", f"{c}_s{s}",
                 condition=c, seed=s, steps=cfg.steps, **train)
            for s in range(1, cfg.seeds + 1) for c in conditions]
    first = [j for j in runs if j["condition"] in NO_DEMOS]
    return [([demo] if cfg.demo_source == "agent" else []) + first, [demos],
            [j for j in runs if j["condition"] not in NO_DEMOS]]


def aggregate(cfg: MultiConfig, command: str, not_run: dict[str, str]) -> dict:
    """Read every finished run of ``cfg.out``; write results.json, results.md and the plot."""
    results, trained = collect(cfg, command, not_run, results_md.setup(cfg, not_run))
    results["claim"] = results_md.claim(results["aggregate"])
    add_plot(results, trained, cfg.out)
    results_md.write(results, cfg.out)
    return results


def run(cfg: MultiConfig, command: str, safe_ppo: tuple[bool, str], log=print) -> int:
    """The whole study; 0 when every job finished, 1 when one failed, 130 on Ctrl-C."""
    return execute(cfg, command, safe_ppo, TRAINED, plan, POTENTIAL_KEYS, aggregate, log)
