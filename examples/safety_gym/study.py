"""The single-agent study of issue #14 as resumable jobs, run two at a time (or on Ray).

``python -m examples.safety_gym single [--quick] [--seeds 5] [--jobs 2] [--out DIR]
[--engine local|ray] [--address ADDR]``:

1. ``demo_agent``: PPO on the env's reward, no cost penalty (the paper's settings), next to the
   ``expert`` runs (the same reward, other seeds) and the ``safe_ppo`` runs, which need no demos;
2. ``demos``: its episodes, the violating ones repaired (landmark LP, Dubins), the potentials;
3. one ``train`` job per (condition, seed): tbt, unrepaired, goal_relative; the
   ``safe_ppo`` jobs (OmniSafe's PPOLag, :mod:`examples.safety_gym.safe_ppo`, when it is
   installed) need no demos and run in stage 1;
4. aggregation: results.json, results.md, learning_curves.png (:mod:`examples.safety_gym.report`).

Every job writes its own result JSON (and checkpoint) under ``--out``; a job whose result
exists is skipped, so an interrupted study (Ctrl-C) resumes where it stopped when the same
command runs again.  Jobs run as subprocesses (``python -m examples.safety_gym.jobs``) with one
torch thread each (spawned, not forked: MuJoCo and torch state stay per process), started by
the workers of tbtc's engine ``--engine`` (:mod:`examples.safety_gym.runner`).
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from examples.safety_gym import report, runner, safe_ppo
from examples.safety_gym.agents import PPO_SETTINGS
from examples.safety_gym.jobs import POTENTIAL_KEYS, interruptible

__all__ = ["Config", "QUICK", "FULL", "plan", "pending", "run_jobs", "run", "ROOT", "RESULTS"]

ROOT = runner.ROOT
RESULTS = Path(__file__).resolve().parent / "results" / "single"
TRAINED = ("expert", "tbt", "unrepaired", "goal_relative")
NO_DEMOS = ("expert", "safe_ppo")           # they start with the demo agent


@dataclass
class Config:
    mode: str = "full"
    level: str = "SafetyRacecarGoal1"
    hazards: int = 20
    seeds: int = 5
    steps: int = 250_000
    demo_steps: int = 250_000
    demo_episodes: int = 50
    eval_episodes: int = 100
    ppo: dict = field(default_factory=lambda: dict(PPO_SETTINGS))
    alpha: float = 0.4
    beta: float = 0.2
    eps: float = 1.0
    repair_time_limit: float = 30.0
    jobs: int = 2
    engine: str = "local"               # or "ray" (examples/safety_gym/runner.py)
    address: str | None = None          # the Ray cluster; None: a local Ray instance
    checkpoint_every: int = 1           # PPO updates between a train job's checkpoints
    progress_every: float = 60.0
    out: Path = RESULTS


FULL = Config()
QUICK = Config(mode="quick", seeds=1, steps=2048, demo_steps=2048, demo_episodes=5,
               eval_episodes=5, ppo=dict(PPO_SETTINGS, n_steps=1024), repair_time_limit=5.0,
               progress_every=5.0, out=Path("/tmp/sg-single-quick"))


def _job(cfg: Config, command: str, kind: str, name: str, **kw: Any) -> dict:
    return dict(kind=kind, name=name, level=cfg.level, hazards=cfg.hazards, dir=str(cfg.out),
                result=str(cfg.out / "runs" / f"{name}.json"), command=command, **kw)


def plan(cfg: Config, command: str, conditions: tuple[str, ...] = TRAINED) -> list[list[dict]]:
    """The jobs in stages: a stage starts when the one before it has finished."""
    train = dict(ppo=cfg.ppo, eval_episodes=cfg.eval_episodes, progress_every=cfg.progress_every,
                 checkpoint_every=cfg.checkpoint_every,
                 potentials=str(cfg.out / "potentials.npz"),
                 potential=dict(alpha=cfg.alpha, beta=cfg.beta, eps=cfg.eps))
    demo = _job(cfg, command, "train", "demo_agent", condition="demo", seed=0,
                steps=cfg.demo_steps, **train)
    demos = _job(cfg, command, "demos", "demos", agent=str(cfg.out / "demo_agent.zip"),
                 episodes=cfg.demo_episodes, seed=500, repair_time_limit=cfg.repair_time_limit)
    runs = [_job(cfg, command, "safe_ppo" if c == "safe_ppo" else "train", f"{c}_s{s}",
                 condition=c, seed=s, steps=cfg.steps, **train)
            for s in range(1, cfg.seeds + 1) for c in conditions]
    first = [j for j in runs if j["condition"] in NO_DEMOS]
    return [[demo] + first, [demos], [j for j in runs if j["condition"] not in NO_DEMOS]]


def pending(jobs: list[dict]) -> list[dict]:
    """The jobs without a result file."""
    return [j for j in jobs if not Path(j["result"]).exists()]


def run_jobs(jobs: list[dict], parallel: int, log=print, engine: str = "local",
             address: str | None = None) -> list[str]:
    """Run the pending ``jobs`` through the engine ``engine`` (:mod:`examples.safety_gym.runner`:
    ``parallel`` at a time, or on the Ray cluster at ``address``); the names of the failed ones.

    Ctrl-C (KeyboardInterrupt) stops the running ones (their results are not written) and
    re-raises: the finished jobs' results stay.
    """
    todo = pending(jobs)
    if len(todo) < len(jobs):
        log(f"  skipping {len(jobs) - len(todo)} finished job(s) (their result files exist)")
    return runner.run_jobs(todo, parallel, log, engine, address) if todo else []


def _load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _setup(cfg: Config, not_run: dict[str, str]) -> list[str]:
    ppo = ", ".join(f"{k} {v}" for k, v in cfg.ppo.items())
    return [f"{cfg.level}, {cfg.hazards} hazards; termination at the goal, on a vase or off the "
            "map; actions rescaled to [-1, 1]² (examples/safety_gym/env.py)",
            f"PPO (SB3): {ppo}, [256, 256] ReLU, {cfg.steps} steps per run, "
            f"{cfg.seeds} seed(s); demo agent {cfg.demo_steps} steps",
            f"potentials: α = {cfg.alpha}, β = {cfg.beta}, ε = {cfg.eps} m, Euclidean KD-tree",
            f"evaluation: {cfg.eval_episodes} test episodes per model (deterministic policy, the "
            "same layouts for every model); success = the episode ends at the goal without a "
            "vase contact; cost rate = training cost / training env steps",
            *([] if "safe_ppo" in not_run else
              [f"safe_ppo: OmniSafe 0.5.0 PPOLag, the same settings mapped onto its config "
               f"(examples/safety_gym/safe_ppo.py), cost limit {safe_ppo.COST_LIMIT} per "
               "episode"]),
            *[f"{c}: not run ({why})" for c, why in not_run.items()]]


def collect(cfg: Any, command: str, not_run: dict[str, str], setup: list[str]
            ) -> tuple[dict, list[dict]]:
    """Every finished run of ``cfg.out``: the results (without the plot) and the trained
    runs among them."""
    runs = [_load(p) for p in sorted((cfg.out / "runs").glob("*.json"))
            if not p.name.endswith(".job.json")]
    trained = [r for r in runs if r.get("condition") in report.CONDITIONS]
    demos = next((r for r in runs if "status_counts" in r), None)
    results = dict(mode=cfg.mode, command=command,
                   config={k: str(v) if isinstance(v, Path) else v
                           for k, v in asdict(cfg).items()},
                   aggregate=report.aggregate(trained, not_run),
                   runs={f"{r['condition']}_s{r['seed']}": r for r in trained},
                   repair=demos, setup=setup)
    return results, trained


def add_plot(results: dict, trained: list[dict], out: Path) -> None:
    """The learning curves of ``trained`` in ``out``, named in ``results`` when drawn."""
    path = out / "learning_curves.png"
    if trained and report.plot_curves(trained, out, path):
        results["plot"] = path.name


def aggregate(cfg: Config, command: str, not_run: dict[str, str]) -> dict:
    """Read every finished run of ``cfg.out`` and write the results files there."""
    results, trained = collect(cfg, command, not_run, _setup(cfg, not_run))
    add_plot(results, trained, cfg.out)
    report.write_results(results, cfg.out)
    return results


def _drop_unshaped(out: Path, stage: list[dict], not_run: dict[str, str], keys: dict[str, str],
                   log) -> list[dict]:
    """The jobs whose potential (``keys``: condition → its poses in potentials.npz) has
    poses; a condition without is noted in ``not_run``."""
    poses = _load(out / "runs" / "demos.json")["poses"]
    keep = []
    for job in stage:
        key = keys.get(job["condition"])
        if key is not None and poses[key] == 0:
            why = ("no demo was repaired or already satisfied the spec, so its potential has "
                   "no poses")
            if job["condition"] not in not_run:
                log(f"  not running {job['condition']}: {why}")
            not_run[job["condition"]] = why
        else:
            keep.append(job)
    return keep


LABELS = ("demo agent, expert and safe_ppo runs", "demos and repair", "shaped conditions")


def execute(cfg: Any, command: str, safe_ppo: tuple[bool, str], trained: tuple[str, ...],
            plan: Any, keys: dict[str, str], aggregate: Any, log=print) -> int:
    """Run a study: the stages of ``plan(cfg, command, conditions)`` for the ``trained``
    conditions and safe_ppo where ``safe_ppo`` (installed, why not) has it (the last stage:
    the shaped conditions, which need the demos' potentials, ``keys``), then
    ``aggregate(cfg, command, not_run)``; 0 when every job finished, 1 when one failed,
    130 on Ctrl-C."""
    conditions = trained + (("safe_ppo",) if safe_ppo[0] else ())
    not_run = {} if safe_ppo[0] else {"safe_ppo": safe_ppo[1]}
    stages = plan(cfg, command, conditions)
    (cfg.out / "runs").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    interruptible()
    failed: list[str] = []
    try:
        for k, (label, stage) in enumerate(zip(LABELS, stages), 1):
            log(f"[{k}/{len(stages)}] {label}: {len(stage)} job(s), "
                + runner.where(cfg.engine, cfg.jobs, cfg.address))
            if k == len(stages):
                stage = _drop_unshaped(cfg.out, stage, not_run, keys, log)
            failed += run_jobs(stage, cfg.jobs, log, cfg.engine, cfg.address)
            needed = [n for n in failed if n in ("demo_agent", "demos")]
            if needed:
                log(f"stopping: {', '.join(needed)} failed, and later stages need it")
                return 1
    except KeyboardInterrupt:
        log(f"interrupted after {time.perf_counter() - t0:.0f} s: finished jobs are kept in "
            f"{cfg.out}/runs; run the same command again to resume")
        return 130
    results = aggregate(cfg, command, not_run)
    log(f"wrote {cfg.out}/results.md, results.json" + (" and learning_curves.png"
                                                       if "plot" in results else "")
        + f" ({time.perf_counter() - t0:.0f} s)")
    return 1 if failed else 0


def run(cfg: Config, command: str, safe_ppo: tuple[bool, str], log=print) -> int:
    """The whole study; 0 when every job finished, 1 when one failed, 130 on Ctrl-C."""
    return execute(cfg, command, safe_ppo, TRAINED, plan, POTENTIAL_KEYS, aggregate, log)
