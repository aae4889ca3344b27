"""The grid-world pipeline: expert demos → TBT repair → potentials → PPO sparse vs shaped.

``python -m examples.gridworld --quick`` (see README.md and :mod:`examples.gridworld.cli`).  Every step prints its
progress and wall time; seeds are fixed; torch uses one thread per process and
the PPO runs and repairs spread over ``--workers`` processes.
"""
from __future__ import annotations

import os
import platform
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from examples.gridworld import report
from examples.gridworld.dataset import (datasets_at, expert_columns, read_traces, spec_text,
                                        write_demos, write_repaired)
from examples.gridworld.env import ROOT, SPEC_10, load_world
from examples.gridworld.repair_step import REPAIRED_OK, repair_available, repair_one
from examples.gridworld.train import PPO_KWARGS, train_condition, train_expert

__all__ = ["Config", "QUICK", "FULL", "run"]

HERE = Path(__file__).resolve().parent


@dataclass
class Config:
    mode: str = "quick"
    sizes: tuple[int, ...] = (10,)
    seeds: int = 3
    steps: dict = field(default_factory=lambda: {10: 10_000})
    horizon: int = 300
    expert_steps: dict = field(default_factory=lambda: {10: 10_240})
    checkpoints: int = 10
    demos_per_checkpoint: int = 5
    demo_policy: str = "eps:0.2"
    eval_episodes: int = 10
    repair_method: str = "milp"
    repair_time_limit: float = 30.0
    alpha: float = 0.5
    beta: float = 0.5
    eps: float = 1.0
    metric: str = "euclidean"
    ablations: bool = False
    workers: int = 2
    engine: str = "local"           # or "ray": the jobs as Ray tasks (ray_jobs.py)
    address: str | None = None      # the Ray cluster (engine "ray"); None: a local instance
    results: Path = HERE / "results"
    out: Path = HERE / "out" / "quick"


QUICK = Config()
FULL = Config(mode="full", sizes=(10, 15, 20), seeds=5,
              steps={10: 10_000, 15: 30_000, 20: 50_000},
              expert_steps={10: 10_240, 15: 30_720, 20: 51_200}, eval_episodes=20,
              repair_method="milp+landmark", repair_time_limit=60.0, ablations=True, results=HERE / "results" / "full",
              out=HERE / "out" / "full")


def log(msg: str) -> None:
    print(msg, flush=True)


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


def _map(fn: Callable[[dict], dict], jobs: list[dict], workers: int, label: Callable[[dict],
         str], pool: ProcessPoolExecutor | None) -> Iterable[tuple[dict, dict]]:
    """(job, result) pairs as the jobs finish, in worker processes or inline."""
    if pool is None:
        for job in jobs:
            yield job, fn(job)
        return
    if hasattr(pool, "map_jobs"):                  # examples.gridworld.ray_jobs.RayJobs
        yield from pool.map_jobs(fn, jobs)
        return
    futures = {pool.submit(fn, job): job for job in jobs}
    for fut in as_completed(futures):
        yield futures[fut], fut.result()


# ---- steps ----------------------------------------------------------------------------

def step_expert(cfg: Config, size: int) -> dict:
    """Step 2 for one world (a pool job): expert PPO and the demonstrations."""
    _init_worker()
    t0 = time.perf_counter()
    out = cfg.out / f"grid{size}"
    (out / "demos").mkdir(parents=True, exist_ok=True)
    lines: list[str] = []
    demos, curve = train_expert(size, cfg.expert_steps[size], cfg.checkpoints,
                                cfg.demos_per_checkpoint, seed=0, horizon=cfg.horizon,
                                model_path=str(out / "expert.zip"), log=lines.append,
                                demo_policy=cfg.demo_policy)
    from tbtc.trace import write_trace

    with datasets_at(cfg.out / "datasets"):
        data_id = write_demos(size, load_world(size).shape, demos)
    records = []
    for i, (step, ep) in enumerate(demos):
        tr = ep.trace()
        write_trace(tr, out / "demos" / f"demo_{i:02d}.csv")
        records.append(dict(index=i, checkpoint_step=step, length=len(ep.cells),
                            reached=ep.reached, robustness=ep.robustness, bumps=ep.bumps,
                            env_return=ep.env_return, violates=not ep.robustness > 0,
                            columns={k: v.tolist() for k, v in tr.items()}))
    return dict(size=size, demos=records, curve=curve, log=lines,
                runtime=time.perf_counter() - t0, dir=str(out / "demos"), dataset=data_id)


def _expert_job(job: dict) -> dict:
    return step_expert(job["cfg"], job["size"])


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize_repairs(records: list[dict], wall: float, available: bool, why: str) -> dict:
    attempted = [r for r in records if r["status"] != "unchanged"]
    times = [r["runtime"] for r in attempted if r["status"] != "unavailable"]
    costs = [r["cost"] for r in attempted if r["status"] == "repaired"]
    return dict(available=available, why=why, attempted=len(attempted),
                status_counts=dict(Counter(r["status"] for r in records)),
                runtime_median_s=_pct(times, 50), runtime_p95_s=_pct(times, 95),
                runtime_max_s=max(times) if times else None,
                cost_median=_pct(costs, 50), cost_p95=_pct(costs, 95), wall_time_s=wall,
                per_demo=[{k: v for k, v in r.items() if k != "columns"} for r in records])


def potential_poses(traces: list[dict]) -> np.ndarray:
    return np.concatenate([np.stack([np.asarray(t["x"]), np.asarray(t["y"])], axis=1)
                           for t in traces])


def _potential(poses: np.ndarray, cfg: Config, **over: float) -> dict:
    p = dict(poses=poses.tolist(), metric=cfg.metric, eps=cfg.eps, alpha=cfg.alpha,
             beta=cfg.beta)
    p.update(over)
    return p


# ---- the run -----------------------------------------------------------------------------

def run(cfg: Config, command: str) -> dict:
    t_start = time.perf_counter()
    cfg.results.mkdir(parents=True, exist_ok=True)
    cfg.out.mkdir(parents=True, exist_ok=True)
    if cfg.engine == "ray":
        from examples.gridworld.ray_jobs import RayJobs
        pool = RayJobs(cfg.workers, cfg.address)
    else:
        pool = (ProcessPoolExecutor(cfg.workers, mp_context=get_context("spawn"),
                                    initializer=_init_worker) if cfg.workers > 1 else None)
    try:
        return _run(cfg, command, pool, t_start)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


def _run(cfg: Config, command: str, pool, t_start: float) -> dict:
    notes: list[str] = []
    # step 1
    t0 = time.perf_counter()
    worlds = {s: load_world(s) for s in cfg.sizes}
    for s, w in worlds.items():
        log(f"[1] env {w.name}: {w.shape[0]}×{w.shape[1]}, {int(w.obstacles.sum())} obstacles "
            f"from {w.source}; start {w.start}, goal {w.goal}, horizon {cfg.horizon}")
    log(f"[1] done in {time.perf_counter() - t0:.1f} s")

    # step 2
    t0 = time.perf_counter()
    experts: dict[int, dict] = {}
    for job, res in _map(_expert_job, [dict(cfg=cfg, size=s) for s in cfg.sizes],
                         cfg.workers, str, pool):
        experts[job["size"]] = res
        for line in res["log"]:
            log(f"[2] grid{job['size']}{line}")
        d = res["demos"]
        log(f"[2] grid{job['size']}: {len(d)} demos, {sum(r['violates'] for r in d)} violate "
            f"the spec, expert+recording {res['runtime']:.1f} s → {res['dir']}")
    log(f"[2] done in {time.perf_counter() - t0:.1f} s")

    # step 3
    t0 = time.perf_counter()
    available, why = repair_available()
    if not available:
        log(f"[3] repair UNAVAILABLE ({why}): violating demos are reported as 'unavailable' "
            "and left out of the potentials")
        notes.append(f"Repair was unavailable in this run ({why}); the shaped potentials use "
                     "only the demos that already satisfy the spec.")
    jobs = [dict(size=s, index=r["index"], columns=cols, method=cfg.repair_method,
                 time_limit=cfg.repair_time_limit)
            for s in cfg.sizes for r, cols in zip(experts[s]["demos"],
                                                  expert_columns(cfg.out / "datasets", experts[s],
                                                                 worlds[s].shape[1]),
                                                  strict=True)]
    repaired: dict[int, dict[int, dict]] = {s: {} for s in cfg.sizes}
    for job, res in _map(repair_one, jobs, cfg.workers, str, pool):
        repaired[job["size"]][job["index"]] = res
        if res["status"] != "unchanged":
            log(f"[3] grid{job['size']} demo {job['index']:02d} (n={res['length']}): "
                f"{res['status']} ({res.get('method', '-')}), cost {res['cost']}, {res['runtime']:.2f} s, ρ "
                f"{_r(res['robustness_before'])} → {_r(res['robustness_after'])}"
                + (f" ({res['message'][:80]})" if res['status'] not in REPAIRED_OK else ""))
    wall3 = time.perf_counter() - t0
    from tbtc.trace import write_trace

    repair_summary = {}
    for s in cfg.sizes:
        recs = [repaired[s][i] for i in sorted(repaired[s])]
        (cfg.out / f"grid{s}" / "repaired").mkdir(parents=True, exist_ok=True)
        for r in recs:
            if r["columns"] is not None:
                write_trace({k: np.asarray(v) for k, v in r["columns"].items()},
                            cfg.out / f"grid{s}" / "repaired" / f"demo_{r['index']:02d}.csv")
        with datasets_at(cfg.out / "datasets"):
            experts[s]["repaired_dataset"] = write_repaired(
                s, worlds[s].shape[1], recs, spec_text(worlds[s]),
                {"method": cfg.repair_method, "time_limit": cfg.repair_time_limit},
                f"grid:{worlds[s].map_path}" if worlds[s].map_path else "grid (spec cells)")
        repair_summary[s] = summarize_repairs(recs, wall3, available, why)
        rs = repair_summary[s]
        log(f"[3] grid{s}: {rs['status_counts']}; repair time median "
            f"{report._num(rs['runtime_median_s'])} s, p95 {report._num(rs['runtime_p95_s'])} s")
    log(f"[3] done in {wall3:.1f} s")

    # step 4
    t0 = time.perf_counter()
    from tbtc.plot import plot_heatmap
    from tbtc.rl import Potential

    pots: dict[int, dict[str, np.ndarray]] = {}
    heatmaps = []
    coverage: dict[str, dict] = {}
    for s in cfg.sizes:
        with datasets_at(cfg.out / "datasets"):       # the repaired demos, read back
            back = read_traces(experts[s]["repaired_dataset"], worlds[s].shape[1])
        good = [cols for meta, cols in back if meta["tbtc_status"] in REPAIRED_OK]
        raw = [r["columns"] for r in experts[s]["demos"]]
        pots[s] = {"repaired": potential_poses(good) if good else None,
                   "unrepaired": potential_poses(raw)}
        if not good:
            log(f"[4] grid{s}: no repaired or unchanged demo, so no repaired potential and no "
                "shaped run on this world")
            notes.append(f"grid{s}: no demo was repaired or already satisfied the spec, so "
                         "this world has no shaped run.")
        for kind, poses in pots[s].items():
            if poses is None:
                continue
            pot = Potential(poses, metric=cfg.metric, eps=cfg.eps, alpha=cfg.alpha,
                            beta=cfg.beta)
            path = cfg.results / f"potential_grid{s}_{kind}.png"
            plot_heatmap(pot, path, grid=(worlds[s].shape[1], worlds[s].shape[0]))
            heatmaps.append(_rel(path))
            cells = np.unique(poses, axis=0).shape[0]
            free = int((~worlds[s].obstacles).sum())
            coverage[f"grid{s}/{kind}"] = dict(poses=int(poses.shape[0]), cells=int(cells),
                                               free_cells=free)
            log(f"[4] grid{s} {kind}: {poses.shape[0]} poses ({cells} of {free} free cells) from "
                f"{len(good) if kind == 'repaired' else len(raw)} demos → {path.name}")
    log(f"[4] done in {time.perf_counter() - t0:.1f} s")

    # step 5
    t0 = time.perf_counter()
    jobs = []
    for s in cfg.sizes:
        conds: dict[str, dict | None] = {"sparse": None}
        if pots[s]["repaired"] is not None:
            conds["shaped"] = _potential(pots[s]["repaired"], cfg)
        if cfg.ablations and s == min(cfg.sizes) and "shaped" in conds:
            for a in (0.0, 0.25, 1.0):
                conds[f"shaped α={a:g}"] = _potential(pots[s]["repaired"], cfg, alpha=a)
            for b in (0.0, 1.0):
                conds[f"shaped β={b:g}"] = _potential(pots[s]["repaired"], cfg, beta=b)
            for e in (0.5, 2.0):
                conds[f"shaped ε={e:g}"] = _potential(pots[s]["repaired"], cfg, eps=e)
            conds["shaped, unrepaired demos"] = _potential(pots[s]["unrepaired"], cfg)
        for name, pot in conds.items():
            for seed in range(1, cfg.seeds + 1):
                jobs.append(dict(name=f"grid{s}/{name}", size=s, condition=name, seed=seed,
                                 steps=cfg.steps[s], horizon=cfg.horizon,
                                 eval_episodes=cfg.eval_episodes, potential=pot))
    jobs.sort(key=lambda j: (-j["steps"], j["seed"], j["condition"]))   # long ones first
    runs: dict[str, list[dict]] = {}
    for k, (job, res) in enumerate(_map(train_condition, jobs, cfg.workers, str, pool), 1):
        runs.setdefault(job["name"], []).append(res)
        last = res["curve"][-1]
        hit = report.steps_to(np.array([p["step"] for p in res["curve"]]),
                              np.array([p["success_greedy"] for p in res["curve"]]))
        log(f"[5] ({k}/{len(jobs)}) {job['name']} seed {job['seed']}: {res['runtime']:.1f} s; "
            f"at {last['step']} steps greedy success {last['success_greedy']:.0f}, sampled "
            f"{last['success']:.2f}, first greedy success at {hit}")
    log(f"[5] done in {time.perf_counter() - t0:.1f} s")

    # step 6
    t0 = time.perf_counter()
    order = [j["name"] for j in sorted(jobs, key=lambda j: (j["size"], j["condition"] !=
                                                            "sparse", j["condition"]))]
    order = list(dict.fromkeys(order))
    summary = {name: report.condition_summary(runs[name]) for name in order}
    plots, verdicts = [], {}
    for s in cfg.sizes:
        main = {n.split("/", 1)[1]: runs[n] for n in order if n.startswith(f"grid{s}/")
                and n.split("/", 1)[1] in ("sparse", "shaped")}
        name = "learning_curves.png" if s == 10 else f"learning_curves_grid{s}.png"
        report.plot_curves(main, cfg.results / name,
                           f"grid{s}: sparse vs shaped PPO ({cfg.seeds} seeds, 95% bands)")
        plots.append(_rel(cfg.results / name))
        verdicts[f"grid{s}"] = (report.verdict(summary[f"grid{s}/sparse"],
                                               summary[f"grid{s}/shaped"])
                                if f"grid{s}/shaped" in summary else
                                "NO SHAPED RUN: no repaired or unchanged demonstration")
        log(f"[6] grid{s}: {verdicts[f'grid{s}']}")
        abl = {n.split("/", 1)[1]: runs[n] for n in order if n.startswith(f"grid{s}/")
               and n.split("/", 1)[1] not in ("shaped",)}
        if len(abl) > 2:
            report.plot_curves(abl, cfg.results / f"ablations_grid{s}.png",
                               f"grid{s}: ablations ({cfg.seeds} seeds, means)", bands=False)
            plots.append(_rel(cfg.results / f"ablations_grid{s}.png"))
    w10 = worlds[min(cfg.sizes)]
    d0 = experts[min(cfg.sizes)]["demos"]
    results = dict(
        mode=cfg.mode, command=command, wall_time_s=time.perf_counter() - t_start,
        machine=dict(cpus=os.cpu_count(), python=platform.python_version(),
                     platform=platform.platform()),
        config={k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
        env=dict(map_source=w10.source, obstacle_map=w10.obstacle_map, start=w10.start,
                 goal=w10.goal, spec=str(SPEC_10.relative_to(ROOT)),
                 reward="gym-simplegrid's own reward: −0.1 a step, −1 for a move into an "
                        "obstacle or off the grid (the agent stays), +1 at the goal, which "
                        "terminates the episode."),
        conditions_doc=dict(
            sparse="the TBT sparse reward (TBTRewardWrapper mode='sparse'): 1 on an "
                   "episode's last step when ρ(spec, episode) > 0, i.e. the goal was reached "
                   "(and held: the episode ends there) with no obstacle entered; 0 otherwise. "
                   "The env's own step/bump reward is not used.",
            shaped=f"the same sparse reward plus γF(p') − F(p), γ = {PPO_KWARGS['gamma']}, "
                   f"F = αΦ_prox + βΦ_safe (α = {cfg.alpha}, β = {cfg.beta}, ε = {cfg.eps}, "
                   f"{cfg.metric} KD-tree distance to the poses of the repaired and unchanged "
                   "demos; F = 0 at the terminal state)."),
        ppo=dict(PPO_KWARGS, net_arch=[64, 64], activation="Tanh", policy="MlpPolicy "
                 "(one-hot cell index)"),
        demos=dict(count=len(d0), violating=sum(r["violates"] for r in d0),
                   not_reached=sum(not r["reached"] for r in d0),
                   bumps_total=sum(r["bumps"] for r in d0),
                   expert_steps=cfg.expert_steps[min(cfg.sizes)],
                   checkpoints=sorted({r["checkpoint_step"] for r in d0}),
                   per_checkpoint=cfg.demos_per_checkpoint, policy=_demo_doc(cfg.demo_policy),
                   expert_time_s=experts[min(cfg.sizes)]["runtime"],
                   dir=_rel(experts[min(cfg.sizes)]["dir"]),
                   dataset=experts[min(cfg.sizes)]["dataset"],
                   repaired_dataset=experts[min(cfg.sizes)]["repaired_dataset"],
                   datasets_path=_rel(cfg.out / "datasets"),
                   per_demo=[{k: v for k, v in r.items() if k != "columns"} for r in d0],
                   expert_curve=experts[min(cfg.sizes)]["curve"]),
        repair=repair_summary[min(cfg.sizes)],
        potential=dict(doc=f"Φ_prox = exp(−d), Φ_safe = −1[d > {cfg.eps}] with d the "
                           f"{cfg.metric} nearest distance to "
                           f"{_count(pots[min(cfg.sizes)]['repaired'])} repaired/unchanged "
                           f"poses (unrepaired: {pots[min(cfg.sizes)]['unrepaired'].shape[0]}"
                           " poses of all demos).", heatmaps=heatmaps, coverage=coverage),
        summary=summary, verdicts=verdicts, plots=plots, notes=notes,
        per_run={n: [dict(seed=r["seed"], runtime=r["runtime"], curve=r["curve"])
                     for r in runs[n]] for n in order})
    notes += _notes(results, cfg)
    if len(cfg.sizes) > 1:
        results["worlds"] = {
            f"grid{s}": dict(map_source=worlds[s].source, demos_violating=sum(
                r["violates"] for r in experts[s]["demos"]), repair=repair_summary[s])
            for s in cfg.sizes}
    report.write_results(results, cfg.results)
    log(f"[6] wrote {_rel(cfg.results)}/results.md, results.json and "
        f"{len(plots)} plot(s) in {time.perf_counter() - t0:.1f} s")
    log(f"total wall time {results['wall_time_s']:.1f} s")
    return results


def _count(poses: np.ndarray | None) -> int:
    return 0 if poses is None else int(poses.shape[0])


def _notes(r: dict, cfg: Config) -> list[str]:
    """What a reader must know to read the numbers, derived from this run's data."""
    out = ["gym-simplegrid blocks every move into an obstacle, so no demonstration occupies an "
           "obstacle cell: all violations are demos that never reach (and hold) the goal "
           "within the horizon."]
    for key, cov in r["potential"]["coverage"].items():
        if cov["cells"] >= 0.8 * cov["free_cells"]:
            out.append(f"The {key} demo poses cover {cov['cells']} of {cov['free_cells']} "
                       "free cells, so Φ_prox = 1 and Φ_safe = 0 on most of the grid: F is "
                       "nearly constant there and the shaping term is mostly the constant "
                       "(γ − 1)·F per step, not guidance towards the goal.")
    n = len(r["summary"][next(iter(r["summary"]))]["seeds"])
    if n < 5:
        out.append(f"{n} seeds: the 95% bands are wide and one seed moves the verdict.")
    return out


def _demo_doc(policy: str) -> str:
    if policy == "sampled":
        return "'sampled' (the checkpoint's stochastic PPO policy)"
    return (f"'{policy}' (the checkpoint's greedy action, a uniformly random one with "
            f"probability {policy[4:]})")


def _rel(p: Path | str) -> str:
    """``p`` relative to the repository root when it is inside it."""
    p = Path(p)
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def _r(v: Any) -> str:
    return "—" if v is None else f"{v:g}"
