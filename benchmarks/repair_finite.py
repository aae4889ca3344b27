"""Exact grid repair at scale: tbtc's automaton shortest path against plain HiGHS, same run.

    python benchmarks/repair_finite.py [--demos 10] [--peer-demos 5] [--peer-limit 60]
                                       [--quick]

Cases (each a spec written two ways — obstacles as ``at()`` macros and as
``not (x == cx and y == cy)`` — on the bundled maps):

* the paper's horizon: 301-step monotone demos from (0, 0) towards the goal that ignore
  the obstacles (benchmarks/repair.py's generator) on the 10×10, 15×15 and 20×20 maps;
* random walks of 10³ and 10⁴ samples on the 20×20 map (clipped to the map, through
  obstacles), repaired to reach the far corner and stay there.

tbtc: ``repair(spec, demo, Grid)`` as shipped (method "auto" = the exact DP of
:mod:`tbtc.milp.finite`).  Peer: the same MILP on HiGHS, the plain encoding with the
Grid's rows (no domain, no steps: tbtc's encoder and HiGHS only), on the first
``--peer-demos`` demos with ``--peer-limit`` seconds each; the ratio is over those demos,
costs must be equal (checked; a peer that hits its limit prints '>limit').  Printed per
case: median / p95 seconds of tbtc, the peer's median, the ratio, the peak traced memory
of one tbtc repair (tracemalloc: numpy arrays included) and the automaton's size.
"""
from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import tbtc  # noqa: E402
from tbtc.milp.dynamics import Grid  # noqa: E402
from tbtc.milp.repair import repair  # noqa: E402
from repair import Plain, demo  # noqa: E402


def grid_spec(obstacles: np.ndarray, goal: tuple[int, int], equality: bool) -> tbtc.Spec:
    rows, cols = obstacles.shape
    if equality:
        parts = [f"not (x == {x} and y == {y})" for y, x in np.argwhere(obstacles)]
        safe = " and ".join(parts) or "true"
    else:
        parts = [f"at({x}, {y})" for y, x in np.argwhere(obstacles)]
        safe = f"not ({' or '.join(parts)})" if parts else "true"
    text = (f"signal x : int in [0, {cols - 1}]\nsignal y : int in [0, {rows - 1}]\n"
            "let at(cx, cy) = abs(x - cx) + abs(y - cy) < 0.5\n"
            f"let reach = F G at({goal[0]}, {goal[1]})\nlet safe = G ({safe})\n"
            "tbt main = par[2](reach, safe)\n")
    return tbtc.loads(text)


def random_walk(steps: int, rng: np.random.Generator, shape: tuple[int, int]) -> dict:
    rows, cols = shape
    moves = np.array([(0, 1), (1, 0), (0, -1), (-1, 0), (0, 0)])[rng.integers(0, 5, steps - 1)]
    xs, ys = [0], [0]
    for dx, dy in moves:
        xs.append(min(max(xs[-1] + dx, 0), cols - 1))
        ys.append(min(max(ys[-1] + dy, 0), rows - 1))
    return {"x": np.array(xs, float), "y": np.array(ys, float)}


def run_case(name: str, spec, grid: Grid, demos: list[dict], peers: int,
             limit: float) -> None:
    times, costs, states = [], [], 0
    for d in demos:
        t0 = time.perf_counter()
        res = repair(spec, d, grid)
        times.append(time.perf_counter() - t0)
        costs.append(round(res.cost, 6) if res.ok else str(res.status))
        states = res.solver_stats.get("automaton_states", states)
    tracemalloc.start()
    repair(spec, demos[0], grid)
    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    tracemalloc.stop()
    peer_t, peer_note, mismatch = [], "", []
    plain = Plain(grid.obstacles)
    for i, d in enumerate(demos[:peers]):
        t0 = time.perf_counter()
        res = repair(spec, d, plain, method="milp", time_limit=limit)
        peer_t.append(time.perf_counter() - t0)
        if res.status == "time limit" or res.solver_stats.get("status_solver") == "feasible":
            peer_note = ">limit"
        elif (round(res.cost, 6) if res.ok else str(res.status)) != costs[i]:
            mismatch.append(i)
    t = np.array(times)
    if peer_t:
        ratio = np.median(peer_t) / np.median(t[:len(peer_t)])
        peer = f"{np.median(peer_t):>9.3f}{peer_note:>7}{ratio:>9.0f}×"
    else:
        peer = f"{'—':>9}{'':>7}{'—':>10}"
    check = (f"COSTS DIFFER at {mismatch}" if mismatch else
             "peer unproven: costs not compared" if peer_note else
             "costs equal" if peer_t else "")
    print(f"{name:<34}{np.median(t):>9.4f}{np.percentile(t, 95):>9.4f}{peer}"
          f"{peak:>9.1f}{states:>7}   {check}")
    if mismatch:
        raise SystemExit("a cost differs from the peer's: a bug")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--peer-demos", type=int, default=3)
    ap.add_argument("--peer-limit", type=float, default=60.0)
    ap.add_argument("--quick", action="store_true", help="3 demos, no 10⁴-step case")
    args = ap.parse_args()
    if args.quick:
        args.demos, args.peer_demos = 3, 1
    rng = np.random.default_rng(2024)
    print(f"{'case':<34}{'median s':>9}{'p95 s':>9}{'HiGHS s':>9}{'':>7}{'ratio':>10}"
          f"{'peak MB':>9}{'states':>7}")
    for size in (10, 15, 20):
        grid = Grid.from_file(ROOT / "examples" / "maps" / f"grid{size}.txt")
        demos = [demo(301, rng, size) for _ in range(args.demos)]
        for eq in (False, True):
            spec = grid_spec(grid.obstacles, (size - 1, size - 1), eq)
            run_case(f"{size}×{size} 301 steps {'==' if eq else 'at()'}", spec, grid, demos,
                     args.peer_demos, args.peer_limit)
    grid = Grid.from_file(ROOT / "examples" / "maps" / "grid20.txt")
    spec = grid_spec(grid.obstacles, (19, 19), False)
    for steps, peers in ((1000, 1), (10000, 0)):
        if args.quick and steps > 1000:
            continue
        demos = [random_walk(steps, rng, grid.obstacles.shape)
                 for _ in range(max(2, args.demos // 3))]
        run_case(f"20×20 random walk {steps} at()", spec, grid, demos,
                 min(peers, args.peer_demos), args.peer_limit)
    print("\nratio: peer median / tbtc median over the demos both ran; '>limit': the peer "
          "stopped at --peer-limit (the ratio is then a lower bound); the 10⁴-step peer is not "
          "run (its encoding alone is ~10⁶ rows)")


if __name__ == "__main__":
    main()
