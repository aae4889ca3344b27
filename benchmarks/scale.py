"""Many episodes on one machine: the local process pool against Ray, eval and repair.

    python benchmarks/scale.py [--grid 10000] [--grid-repair 10000] [--cont 1000]
                               [--steps 301] [--only grid cont] [--batch 8]

Workloads (generated one episode at a time from a seed, never held whole):

* grid: monotone 301-step walks on the 10×10 map of specs/gridworld.tbt that ignore
  its obstacles (benchmarks/repair.py's demos), repaired exactly on ``grid:grid10.txt``;
* cont: noisy 301-step straight runs through a square hazard that stop short of the goal
  (a reach-avoid spec), repaired under ``integrator:v=1,dt=0.1`` (method auto: a landmark
  LP, then 0.1 s of MILP).

Each is evaluated and repaired by :func:`tbtc.engine.stream` (what ``tbtc eval``/``tbtc
repair`` of a dataset run) with the local engine at ``--jobs 1`` and ``--jobs 2`` and with
Ray at 1 and 2 workers (a local instance of that many CPUs, started before the clock
runs; its start-up is printed apart).  Printed per run: the steady rate in episodes/s
(after the first two batches per worker, which pay for starting worker processes and
compiling the spec; the wall time includes them), the speed-up over the same engine with 1
worker, and for Ray the per-episode overhead against the local pool with as many workers
(the difference of their steady seconds per episode, also as a share of one episode's time
at ``--jobs 1``), and the driver's own CPU time per episode (reading, sending, collecting:
what one driver can feed, whatever the number of workers).  The results of every run are checked equal to ``--jobs 1``'s, episode by episode.
Last, the driver's peak traced memory (tracemalloc) for Ray at 2 workers on N/4 and N eval
episodes: flat in N when the driver streams.  Every figure depends on the machine and its
load; the counts run are printed with them.
"""
from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from tbtc.engine import Episode, LocalEngine, RayEngine, stream  # noqa: E402
from tbtc.episode_jobs import EvalJob, RepairJob  # noqa: E402
from repair import demo  # noqa: E402

GRID_SPEC = ROOT / "specs" / "gridworld.tbt"
GRID_MODEL = f"grid:{ROOT / 'examples' / 'maps' / 'grid10.txt'}"
CONT_SPEC = """signal x, y : real in [-1, 11]
let goal = x >= 9 and y >= 9
let hazard = abs(x - 5) < 1 and abs(y - 5) < 1
tbt main = par[2](F goal, G not hazard)
"""
CONT_MODEL = "integrator:v=1,dt=0.1"


def grid_episodes(n: int, steps: int) -> Iterator[tuple[Episode, None]]:
    rng = np.random.default_rng(0)
    for k in range(n):
        yield Episode(k, f"grid {k}", demo(steps, rng, 10)), None


def cont_episodes(n: int, steps: int) -> Iterator[tuple[Episode, None]]:
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, steps)
    for k in range(n):
        end = rng.uniform(7.5, 8.8, 2)
        x = end[0] * t + rng.normal(0, 0.002, steps).cumsum()
        y = end[1] * t + rng.normal(0, 0.002, steps).cumsum()
        x[0] = y[0] = 0.0
        yield Episode(k, f"cont {k}", {"x": x, "y": y}), None


def _key(r) -> tuple:
    cols = None if r.columns is None else tuple(np.asarray(r.columns[n]).tobytes()
                                                for n in sorted(r.columns))
    nums = tuple(np.float64(v).tobytes() for v in (r.robustness_before, r.robustness_after,
                                                   r.cost))      # NaN equals NaN here
    return (r.index, r.status, nums, cols)


def _run(engine, job, source: Callable[[], Iterator], skip: int = 0) -> tuple[float, float,
                                                                               list]:
    """(wall seconds, steady seconds per episode after the first ``skip`` results, keys)."""
    t0, c0 = time.perf_counter(), time.process_time()
    keys, stamps = [], []
    for _, _, r in stream(engine, job, source()):
        keys.append(_key(r))
        stamps.append(time.perf_counter())
    wall = stamps[-1] - t0
    _run.driver_cpu = (time.process_time() - c0) / len(stamps)
    if len(stamps) > skip + 1 and skip > 0:
        return wall, (stamps[-1] - stamps[skip - 1]) / (len(stamps) - skip), keys
    return wall, wall / len(stamps), keys


def _engines(ray, batch: int):
    yield "jobs 1", 1, lambda: LocalEngine(1, batch)
    yield "jobs 2", 2, lambda: LocalEngine(2, batch)
    if ray is not None:
        yield "ray 1", 1, lambda: RayEngine(jobs=1, batch=batch)
        yield "ray 2", 2, lambda: RayEngine(jobs=2, batch=batch)


def _start_ray(ray, cpus: int) -> float:
    if ray.is_initialized():
        ray.shutdown()
    t0 = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    return time.perf_counter() - t0


def bench(name: str, job, source, n: int, ray, batch: int) -> None:
    """Steady rates skip the first 2 batches per worker (process start, spec compile)."""
    per: dict[str, float] = {}
    ref = None
    for label, workers, make in _engines(ray, batch):
        if label.startswith("ray"):
            up = _start_ray(ray, workers)
            print(f"  (ray start-up with {workers} CPU{'s' * (workers > 1)}: {up:.1f} s)")
        skip = 0 if label == "jobs 1" else 2 * workers * batch
        wall, steady, keys = _run(make(), job, source, skip)
        ref = keys if ref is None else ref
        same = "same as jobs 1" if keys == ref else "DIFFERENT from jobs 1"
        per[label] = steady
        base = per.get(label.replace("2", "1"), steady)
        line = (f"  {name:<12} {label:<7} {1 / steady:8.1f} episodes/s (wall {wall:6.1f} s, "
                f"driver CPU {_run.driver_cpu * 1e3:5.2f} ms/episode) speed-up "
                f"{base / steady:4.2f}x")
        pool = per.get(label.replace("ray", "jobs"))
        if label.startswith("ray") and pool is not None:
            over = steady - pool
            line += (f"  overhead vs pool {over * 1e3:+7.2f} ms/episode "
                     f"({100 * over / per['jobs 1']:+.1f} % of one episode)")
        print(line + f"  [{same}]", flush=True)


def driver_memory(ray, job, source_of, n: int, batch: int) -> None:
    if ray is None:
        return
    _start_ray(ray, 2)
    for count in (max(1, n // 4), n):
        tracemalloc.start()
        done = sum(1 for _ in stream(RayEngine(jobs=2, batch=batch), job, source_of(count)))
        assert done == count
        peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
        print(f"  driver peak memory, ray 2, {count:>6} grid eval episodes: {peak:6.1f} MiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=10_000, help="grid episodes to evaluate")
    ap.add_argument("--grid-repair", type=int, default=None,
                    help="grid episodes to repair (default: --grid)")
    ap.add_argument("--cont", type=int, default=1_000, help="continuous episodes")
    ap.add_argument("--steps", type=int, default=301)
    ap.add_argument("--batch", type=int, default=8, help="episodes per task")
    ap.add_argument("--only", nargs="*", default=["grid", "cont"], choices=("grid", "cont"))
    ap.add_argument("--no-ray", action="store_true")
    args = ap.parse_args()
    try:
        import ray
    except ModuleNotFoundError:
        ray = None
        print("ray is not installed (pip install 'tbtc[ray]'): local engine only")
    ray = None if args.no_ray else ray
    n_rep = args.grid if args.grid_repair is None else args.grid_repair
    text = GRID_SPEC.read_text()
    print(f"steps {args.steps}, batch {args.batch}; grid eval {args.grid}, grid repair "
          f"{n_rep}, continuous {args.cont}")
    if "grid" in args.only:
        bench("grid eval", EvalJob(text, str(GRID_SPEC)),
              lambda: grid_episodes(args.grid, args.steps), args.grid, ray, args.batch)
        bench("grid repair", RepairJob(text, str(GRID_SPEC), model=GRID_MODEL),
              lambda: grid_episodes(n_rep, args.steps), n_rep, ray, args.batch)
        driver_memory(ray, EvalJob(text, str(GRID_SPEC)),
                      lambda c: grid_episodes(c, args.steps), args.grid, args.batch)
    if "cont" in args.only:
        bench("cont eval", EvalJob(CONT_SPEC), lambda: cont_episodes(args.cont, args.steps),
              args.cont, ray, args.batch)
        bench("cont repair", RepairJob(CONT_SPEC, model=CONT_MODEL),
              lambda: cont_episodes(args.cont, args.steps), args.cont, ray, args.batch)
    if ray is not None and ray.is_initialized():
        ray.shutdown()


if __name__ == "__main__":
    main()
