"""Grid-world trace repair: tbtc's shortest-path search against HiGHS on the same demos.

    python benchmarks/repair.py [--demos 50] [--steps 50] [--method milp landmark]
                                [--map examples/maps/grid10.txt] [--time-limit 20]
                                [--only paths pruned highs]

Bad demonstrations are deterministic random monotone walks from (0, 0) towards the goal
(with random stays), which ignore the obstacles; each is repaired against
specs/gridworld.tbt with tbtc's Grid model in three ways, interleaved:

* ``paths``   tbtc as shipped: atoms decided on the free cells (the obstacle atoms vanish),
              landmarks solved by a shortest path in the time-expanded grid and the MILP
              by best-first branch and bound over the choices with shortest-path bounds
              (tbtc.milp.paths);
* ``pruned``  the same encoding solved by HiGHS (the Grid's rectangle-cover MILP);
* ``highs``   the plain encoding (obstacle atoms with their abs binaries) on HiGHS, as
              tbtc did before the shortest-path work; for landmarks that is now the
              witness program (tbtc.milp.witness: the first landmark's atoms, abs choices
              fixed, with the Grid's rows), the path tbtc takes for a model without a
              domain.

Every demo's MILP cost must agree across the three (checked, unless one hits the time
limit); landmark costs may differ (paths and pruned leave the abs choices inside
predicates free, so they are never worse).  Ratios first (median time of each way over
``paths``), then medians and p95, of the wall time and of the process CPU time (HiGHS's
threads included); absolute wall times on a shared machine are noise.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import tbtc  # noqa: E402
from tbtc.milp.dynamics import Grid  # noqa: E402
from tbtc.milp.repair import repair  # noqa: E402


class Pruned(Grid):
    """The Grid without steps(): the encoding keeps the decided atoms, HiGHS solves it."""

    steps = None


class Plain(Pruned):
    """Neither domain() nor steps(): tbtc's encoding and HiGHS as before."""

    domain = None


def demo(steps: int, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    moves = np.array([0] * (n - 1) + [1] * (n - 1))
    rng.shuffle(moves)
    path = [(0, 0)]
    for mv in moves:
        if rng.random() < 0.15:
            path.append(path[-1])
        x, y = path[-1]
        path.append((x + 1, y) if mv == 0 else (x, y + 1))
    path = path[:steps] + [path[-1]] * max(0, steps - len(path))
    arr = np.array(path, dtype=float)
    return {"x": arr[:, 0], "y": arr[:, 1]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=50)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--method", nargs="*", default=["milp", "landmark"],
                    choices=("milp", "landmark"))
    ap.add_argument("--map", default=str(ROOT / "examples" / "maps" / "grid10.txt"))
    ap.add_argument("--only", nargs="*", default=["paths", "pruned", "highs"],
                    choices=("paths", "pruned", "highs"))
    ap.add_argument("--time-limit", type=float, default=20.0)
    args = ap.parse_args()
    spec = tbtc.load(ROOT / "specs" / "gridworld.tbt")
    base = Grid.from_file(args.map)
    ways = {"paths": base, "pruned": Pruned(base.obstacles), "highs": Plain(base.obstacles)}
    rng = np.random.default_rng(2024)
    demos = [demo(args.steps, rng, base.obstacles.shape[0]) for _ in range(args.demos)]
    print(f"grid repair: {args.demos} demos × {args.steps} steps, {args.map}, HiGHS for the peers")
    for method in args.method:
        times: dict[str, list[float]] = {name: [] for name in args.only}
        cpu: dict[str, list[float]] = {name: [] for name in args.only}
        costs: dict[str, list] = {name: [] for name in args.only}
        limited = dict.fromkeys(args.only, 0)
        for d in demos:                 # interleaved, so that a load change hits all alike
            for name in args.only:
                t0, c0 = time.perf_counter(), time.process_time()
                res = repair(spec, d, ways[name], method=method, time_limit=args.time_limit)
                times[name].append(time.perf_counter() - t0)
                cpu[name].append(time.process_time() - c0)
                costs[name].append(round(res.cost, 6) if res.ok else res.status)
                limited[name] += res.solver_stats.get("status_solver") == "feasible" or \
                    res.status == "time limit"
        ref = np.median(times[args.only[0]])
        print(f"\nmethod={method}")
        print(f"{'way':<8}{'ratio':>8}{'median s':>10}{'p95 s':>9}{'CPU med s':>11}"
              f"{'CPU p95 s':>11}{'limit':>7}")
        for name in args.only:
            t, c = np.array(times[name]), np.array(cpu[name])
            print(f"{name:<8}{np.median(t) / ref:>8.1f}{np.median(t):>10.4f}"
                  f"{np.percentile(t, 95):>9.4f}{np.median(c):>11.4f}"
                  f"{np.percentile(c, 95):>11.4f}{limited[name]:>7}")
        first = costs[args.only[0]]
        if method == "milp" and not any(limited.values()):
            for name in args.only[1:]:
                bad = [i for i, (a, b) in enumerate(zip(first, costs[name])) if a != b]
                print(f"costs {name} == {args.only[0]}: " + ("yes" if not bad else
                                                           f"NO at demos {bad}"))
        print("costs:", first)
    print("\nlimit: repairs stopped by --time-limit (a feasible, unproven trace, or none)")


if __name__ == "__main__":
    main()
