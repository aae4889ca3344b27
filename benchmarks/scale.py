"""Many episodes on one machine: the local process pool against Ray, eval and repair.

    python benchmarks/scale.py [--grid 10000] [--grid-repair 10000] [--cont 1000]
                               [--steps 301] [--only grid cont] [--batch K] [--repeat 3]
                               [--memory N1 N2 ...] [--no-ray] [--old]

Workloads (generated one episode at a time from a seed, never held whole):

* grid: monotone 301-step walks on the 10×10 map of specs/gridworld.tbt that ignore
  its obstacles (benchmarks/repair.py's demos), repaired exactly on ``grid:grid10.txt``;
* cont: noisy 301-step straight runs through a square hazard that stop short of the goal
  (a reach-avoid spec), repaired under ``integrator:v=1,dt=0.1`` (method auto: a landmark
  LP, then 0.1 s of MILP).

Each is evaluated and repaired by :func:`tbtc.engine.stream` (what ``tbtc eval``/``tbtc
repair`` of a dataset run) with the local engine at ``--jobs 1`` and ``--jobs 2`` and with
Ray at 1 and 2 workers (a local instance of that many CPUs, started as ``RayEngine`` starts
one, before the clock runs).  ``--repeat`` rounds run every engine on every workload in
turn, so a change of the machine's load falls on all of them alike; each figure is printed
as min/median/max over the rounds.  Per run, after the warm-up results (4 tasks per
worker: process start, spec compilation):

* the steady rate in episodes/s (wall), and for 2 workers its ratio to 1 worker's, round
  by round;
* the CPU seconds per episode of the driver and all its descendants (pool workers, Ray's
  daemons and workers: Linux /proc and RUSAGE_CHILDREN), which a loaded machine inflates
  far less than wall time; from them Ray's overhead against the local pool with as many
  workers, as a share of one episode's CPU at ``--jobs 1`` (also less the CPU that the
  idle Ray instance uses anyway, measured for 3 s after its start), and a CPU model of the
  2-worker speed-up: 2 × (1 worker's CPU per episode outside the driver) / (2 workers'
  CPU per episode), what two free cores would give when the workers are the bottleneck;
* the driver's own CPU per episode (reading, sending, collecting: what one driver feeds);
* the overhead from the tasks' own clocks (:mod:`task_clocks`): of the ``W × wall``
  seconds of the steady interval, those not spent inside task bodies (timed in the
  workers), as a share of the bodies; split into the gaps between a worker's consecutive
  tasks (a task's cost around its body) and its idle ends (before its first task, after
  its last: the tail), with the body per episode and its CPU share (below 100 %: the
  worker was preempted), episodes per task and the driver's seconds submitting and
  waiting; for Ray, the difference to the pool's overhead and its body time over the
  pool's (1 worker: against ``--jobs 1``, in process).  A loaded machine slows bodies and
  gaps alike, so this share moves far less than a ratio of wall-clock totals.  ``--old``
  also runs the pool and Ray under the chunking before (tasks of about 0.25 s, the count
  of episodes not used), in the same rounds.

The results of every run are checked equal to ``--jobs 1``'s, episode by episode.  Last,
the driver's peak RSS when ``tbtc eval SPEC minari:ID --out minari:NEW --engine ray
--jobs 2`` streams local grid datasets of each ``--memory`` size (a fresh process each):
flat in N when the driver streams.  Every figure depends on the machine and its load; the
counts and the load average are printed with them.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from tbtc import engine_tasks  # noqa: E402
from tbtc.engine import Episode, LocalEngine, RayEngine, local_priority, stream  # noqa: E402
from tbtc.episode_jobs import EvalJob, RepairJob  # noqa: E402
from repair import demo  # noqa: E402
from task_clocks import Attribution, Clocks, summary  # noqa: E402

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


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def tree_cpu() -> float:
    """CPU seconds (user + system) of this process and all its descendants: those alive
    now (the pool's workers, or Ray's gcs_server, raylet and workers: Linux /proc) and
    those that ended and were waited for (a pool's workers after its shutdown)."""
    parent, cpu = {}, {}
    for d in Path("/proc").glob("[0-9]*"):
        try:
            f = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d.name)], cpu[int(d.name)] = int(f[1]), (int(f[11]) + int(f[12])) / _TICK
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    me, total = os.getpid(), kids.ru_utime + kids.ru_stime
    for pid in cpu:
        p = pid
        while p not in (me, 0, 1) and p in parent:
            p = parent[p]
        total += cpu[pid] if p == me else 0.0
    return total


@dataclass
class Run:
    wall: float          # steady wall seconds per episode (after the warm-up results)
    idle: float          # CPU seconds per second that Ray uses when idle (0: no Ray)
    cpu: float           # steady CPU seconds per episode of the driver and its descendants
    driver: float        # steady CPU seconds per episode of the driver alone
    clocks: Attribution  # the steady interval's worker time, from the tasks' own clocks


OLD_TASK_SECONDS = 0.25
"""``--old``: the chunking before the tasks' clocks were read: about 0.25 s of work per
task, the count of episodes not used (no shrinking at the end)."""


@contextlib.contextmanager
def _chunking(old: bool) -> Iterator[None]:
    seconds = engine_tasks.TASK_SECONDS
    engine_tasks.TASK_SECONDS = OLD_TASK_SECONDS if old else seconds
    try:
        yield
    finally:
        engine_tasks.TASK_SECONDS = seconds


def _run(make, workers: int, job, source: Callable[[], Iterator], total: int, skip: int,
         idle: float = 0.0, old: bool = False) -> tuple[Run, list]:
    clocks = Clocks()
    engine = make(clocks)
    keys = []
    t0, c0, d0, w0 = time.perf_counter(), tree_cpu(), time.process_time(), time.time()
    with _chunking(old):
        for k, (_, _, r) in enumerate(stream(engine, job, source(), None if old else total), 1):
            keys.append(_key(r))
            if k == skip:               # the clocks restart once the workers are warm
                t0, c0, d0, w0 = (time.perf_counter(), tree_cpu(), time.process_time(),
                                  time.time())
    t1, w1 = time.perf_counter(), time.time()
    n = len(keys) - (skip if len(keys) > skip else 0)
    cpu, driver = (tree_cpu() - c0) / n, (time.process_time() - d0) / n
    return Run((t1 - t0) / n, idle, cpu, driver, clocks.attribute(w0, w1, workers)), keys


def _engines(ray, batch: int | None, old: bool = False):
    """(label, workers, make(observer)); ``old``: also the pool and Ray under the old
    chunking (labels "old jobs 2", "old ray 1", ...)."""
    yield "jobs 1", 1, lambda obs: LocalEngine(1, batch, observe=obs)
    for prefix in ("", "old ")[:1 + old]:
        yield f"{prefix}jobs 2", 2, lambda obs: LocalEngine(2, batch, observe=obs)
        if ray is not None:
            yield f"{prefix}ray 1", 1, lambda obs: RayEngine(jobs=1, batch=batch, observe=obs)
            yield f"{prefix}ray 2", 2, lambda obs: RayEngine(jobs=2, batch=batch, observe=obs)


def _start_ray(ray, cpus: int) -> tuple[float, float]:
    """(start-up seconds, CPU seconds per second that the idle instance then uses: its
    daemons and the driver's Ray threads, measured over 3 s)."""
    if ray.is_initialized():
        ray.shutdown()
    t0 = time.perf_counter()
    with local_priority():          # as RayEngine starts a local instance: workers at nice 0
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    up = time.perf_counter() - t0
    time.sleep(1.0)
    c0, t0 = tree_cpu(), time.perf_counter()
    time.sleep(3.0)
    return up, (tree_cpu() - c0) / (time.perf_counter() - t0)


def _mmw(values: list[float], fmt: str) -> str:
    """min / median / max of ``values``."""
    v = sorted(values)
    return "/".join(format(x, fmt) for x in (v[0], float(np.median(v)), v[-1]))


def bench(workloads: dict, ray, batch: int | None, repeat: int, old: bool = False) -> None:
    """Every (engine, workload) ``repeat`` times, interleaved: one round runs each engine
    on each workload, so a change of the machine's load falls on all of them alike."""
    runs: dict[tuple[str, str], list[Run]] = {}
    refs: dict[str, list] = {}
    ups, idles = [], []
    for _ in range(repeat):
        for label, workers, make in _engines(ray, batch, old):
            idle = 0.0
            if "ray" in label:
                up, idle = _start_ray(ray, workers)
                ups.append(up)
                idles.append(idle)
            for name, (job, source, total) in workloads.items():
                skip = 0 if label == "jobs 1" else 4 * workers * (batch or 2)
                run, keys = _run(make, workers, job, source, total, skip, idle,
                                 label.startswith("old"))
                ref = refs.setdefault(name, keys)
                if keys != ref:
                    print(f"  {name} {label}: results DIFFERENT from jobs 1", flush=True)
                runs.setdefault((name, label), []).append(run)
                print(f"  .. {name:<12} {label:<10} {1 / run.wall:8.1f} episodes/s, "
                      f"CPU {run.cpu * 1e3:6.2f} ms/episode (driver {run.driver * 1e3:5.2f}); "
                      f"overhead {100 * run.clocks.overhead:+.1f} % of the task bodies",
                      flush=True)
        if ray is not None and ray.is_initialized():   # no idle instance under the next round
            ray.shutdown()
            time.sleep(2.0)
    if ups:
        print(f"  ray start-up (not in the rates): {_mmw(ups, '.1f')} s (min/median/max); "
              f"an idle instance then uses {_mmw([1e3 * i for i in idles], '.0f')} ms CPU/s")
    print(f"  every run's results were {'checked equal to' if refs else ''} --jobs 1's, "
          "episode by episode (a difference is printed above)")
    print("  episodes/s and CPU ms/episode as min/median/max over the rounds:")
    for name in workloads:
        base = runs[(name, "jobs 1")]
        work = float(np.median([r.cpu for r in base]))      # one episode's CPU, in process
        for label, _, _ in _engines(ray, batch):
            rs = runs[(name, label)]
            line = (f"  {name:<12} {label:<7} {_mmw([1 / r.wall for r in rs], '7.1f')} /s  CPU "
                    f"{_mmw([r.cpu * 1e3 for r in rs], '.2f')} ms, driver "
                    f"{_mmw([r.driver * 1e3 for r in rs], '.2f')} ms")
            if label.endswith("2"):
                one = runs[(name, label.replace("2", "1"))]
                ratio = [a.wall / b.wall for a, b in zip(one, rs)]   # paired by round
                line += f"; 2 vs 1 worker {_mmw(ratio, '.2f')}x"
                if label.startswith("ray"):     # 1 worker: its CPU is outside the driver
                    c1 = float(np.median([r.cpu - r.driver for r in one]))
                    c2 = float(np.median([r.cpu for r in rs]))
                    line += f" (CPU model {2 * c1 / c2:.2f}x)"
            if label.startswith("ray"):
                pool = runs[(name, label.replace("ray", "jobs"))]
                over = [(a.cpu - b.cpu) / work for a, b in zip(rs, pool)]
                busy = [(a.cpu - a.idle * a.wall - b.cpu) / work for a, b in zip(rs, pool)]
                line += (f"; overhead vs pool {_mmw([100 * o for o in over], '+.1f')} % CPU, "
                         f"less the idle instance's {_mmw([100 * o for o in busy], '+.1f')} %")
            print(line, flush=True)
    attributed(workloads, runs, ray, batch, old)


def attributed(workloads: dict, runs: dict, ray, batch: int | None, old: bool) -> None:
    """Each engine's overhead from its tasks' clocks, median (worst) over the rounds."""
    print("  overhead from the tasks' own clocks: W x wall - task bodies, as % of the "
          "bodies (median (worst) over the rounds); split into the gaps between a worker's "
          "tasks and its idle ends (before its first task, after its last);\n  body ms and "
          "its CPU share per episode, episodes per task, the driver's submit and wait ms "
          "per episode (median):")
    for name in workloads:
        for label, _, _ in _engines(ray, batch, old):
            cs = [r.clocks for r in runs[(name, label)]]

            def med(f, fmt=".2f"):
                return format(float(np.median([f(c) for c in cs])), fmt)
            line = (f"  {name:<12} {label:<10} overhead {summary([c.overhead for c in cs])} %: "
                    f"between tasks {summary([c.between for c in cs])}, ends "
                    f"{summary([c.ends for c in cs])}; gap {med(lambda c: c.gap_ms)} ms, body "
                    f"{med(lambda c: c.body_ms)} ms (CPU {med(lambda c: 100 * c.cpu_share, '.0f')}"
                    f" %), {med(lambda c: c.per_task, '.1f')}/task, submit "
                    f"{med(lambda c: c.submit_ms, '.3f')} wait {med(lambda c: c.wait_ms, '.2f')}")
            if "ray" in label:
                peer = label.replace("ray", "jobs")    # 1 worker: in process, no chunks
                pool = [r.clocks for r in runs.get((name, peer), runs[(name, "jobs 1")])]
                diff = [a.overhead - b.overhead for a, b in zip(cs, pool)]
                body = [a.body_ms / b.body_ms for a, b in zip(cs, pool)]
                line += (f"; - pool's {summary(diff)} points, body / pool's "
                         f"{summary(body, '.2f', 1.0)}")
            print(line, flush=True)


_PEAK = """import os, resource, sys
sys.argv = ["tbtc", *sys.argv[1:]]
from tbtc.cli import main
rc = main(sys.argv[1:])
print("peak-rss-kib", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(rc)
"""


def driver_memory(counts: list[int], steps: int, engine: list[str]) -> None:
    """The driver's peak RSS when ``tbtc eval ... minari:ID --out minari:NEW`` streams a
    local grid dataset of each size through ``engine`` (a fresh process per size)."""
    import tempfile
    from examples.gridworld.dataset import grid_dataset_of_walks
    with tempfile.TemporaryDirectory() as root:
        env = dict(os.environ, MINARI_DATASETS_PATH=root,
                   PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        for count in counts:
            os.environ["MINARI_DATASETS_PATH"] = root
            t0 = time.perf_counter()
            grid_dataset_of_walks(f"bench/grid{count}-v0", count, steps, (10, 10))
            made = time.perf_counter() - t0
            cmd = [sys.executable, "-c", _PEAK, "eval", str(GRID_SPEC),
                   f"minari:bench/grid{count}-v0", "--signals",
                   "examples.gridworld.dataset:grid10_signals", "--out",
                   f"minari:bench/grid{count}-eval-v0", *engine]
            t0 = time.perf_counter()
            out = subprocess.run(cmd, env=env, capture_output=True, text=True)
            took = time.perf_counter() - t0
            peak = [ln for ln in out.stderr.splitlines() if ln.startswith("peak-rss-kib")]
            if not peak:
                print(f"  driver memory: the run failed ({out.returncode}):\n{out.stderr[-2000:]}")
                return
            kib = int(peak[0].split()[1])
            size = sum(f.stat().st_size for f in Path(root, "bench", f"grid{count}-v0")
                       .rglob("*") if f.is_file()) / 2 ** 20
            print(f"  driver peak RSS, tbtc eval {' '.join(engine)}, {count:>6} episodes "
                  f"({size:.0f} MiB of HDF5, made in {made:.0f} s): {kib / 1024:6.1f} MiB "
                  f"(run {took:.0f} s)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=10_000, help="grid episodes to evaluate")
    ap.add_argument("--grid-repair", type=int, default=None,
                    help="grid episodes to repair (default: --grid)")
    ap.add_argument("--cont", type=int, default=1_000, help="continuous episodes")
    ap.add_argument("--steps", type=int, default=301)
    ap.add_argument("--batch", type=int, default=None,
                    help="episodes per task (default: the engines' own sizing)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of every run (0: memory only)")
    ap.add_argument("--memory", type=int, nargs="*", default=None, metavar="N",
                    help="dataset sizes for the driver's peak RSS (default: N/4 and N of "
                         "--grid; none: skip)")
    ap.add_argument("--only", nargs="*", default=["grid", "cont"], choices=("grid", "cont"))
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--old", action="store_true",
                    help="also the pool and Ray under the old chunking (0.25 s tasks, the "
                         "count not used), in the same rounds")
    args = ap.parse_args()
    try:
        import ray
    except ModuleNotFoundError:
        ray = None
        print("ray is not installed (pip install 'tbtc[ray]'): local engine only")
    ray = None if args.no_ray else ray
    n_rep = args.grid if args.grid_repair is None else args.grid_repair
    text = GRID_SPEC.read_text()
    print(f"steps {args.steps}, batch {args.batch or 'auto'}, {args.repeat} rounds; grid "
          f"eval {args.grid}, grid repair {n_rep}, continuous {args.cont}; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    work = {}
    if "grid" in args.only:
        work["grid eval"] = (EvalJob(text, str(GRID_SPEC)),
                             lambda: grid_episodes(args.grid, args.steps), args.grid)
        work["grid repair"] = (RepairJob(text, str(GRID_SPEC), model=GRID_MODEL),
                               lambda: grid_episodes(n_rep, args.steps), n_rep)
    if "cont" in args.only:
        work["cont eval"] = (EvalJob(CONT_SPEC), lambda: cont_episodes(args.cont, args.steps),
                             args.cont)
        work["cont repair"] = (RepairJob(CONT_SPEC, model=CONT_MODEL),
                               lambda: cont_episodes(args.cont, args.steps), args.cont)
    if args.repeat > 0:
        bench(work, ray, args.batch, args.repeat, args.old)
    if ray is not None and ray.is_initialized():
        ray.shutdown()
    counts = ([max(1, args.grid // 4), args.grid] if args.memory is None else args.memory)
    if counts and "grid" in args.only:
        engine = ["--engine", "ray", "--jobs", "2"] if ray is not None else ["--jobs", "2"]
        driver_memory(counts, args.steps, engine)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
