"""Grid-world trace repair: time per repair and the grid formulations side by side.

    python benchmarks/repair.py [--demos 10] [--steps 50] [--method milp|landmark]
                                [--solver highs] [--map examples/maps/grid10.txt]
                                [--only boxes runs cells] [--time-limit 20]

Bad demonstrations are deterministic random monotone walks from (0, 0) towards the goal
(with random stays), which ignore the obstacles; each is repaired against
specs/gridworld.tbt under three exact grid formulations:

* ``boxes``   tbtc's Grid: the diamond ``-1 <= Δx ± Δy <= 1`` on integer cells (no move
              binaries) and one-hot binaries over a disjoint cover of the free cells by
              rectangles (13 for the 10×10 map);
* ``runs``    the same with one-hot binaries over maximal free row runs (17);
* ``cells``   one-hot occupancy binaries per free cell and step (90), each cell reachable
              only from a neighbour occupied at the previous step.

All three must reach the same repair cost (checked, unless one hits the time limit); times
are printed as medians, p95 and the ratio to ``boxes`` (absolute times on a shared machine
are noise, ratios less so).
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
from tbtc.milp.model import Model, VarType  # noqa: E402
from tbtc.milp.repair import repair  # noqa: E402


class RowRuns(Grid):
    def boxes(self) -> np.ndarray:
        return self._row_runs()


class CellOccupancy(Grid):
    """o[t, c] one-hot over free cells; o[t+1, c] <= Σ_{c' ∈ N(c) ∪ {c}} o[t, c']."""

    def _moves(self, m: Model, xs, ys, length: int) -> None:
        pass                                     # implied by the occupancy rows below

    def _free_cells(self, m: Model, xs, ys, length: int) -> None:
        rows, cols = self.obstacles.shape
        free = np.flatnonzero(~self.obstacles.ravel())
        f = free.size
        where = -np.ones(rows * cols, dtype=np.int64)
        where[free] = np.arange(f)
        fy, fx = np.divmod(free, cols)
        src, dst = [], []
        steps = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)) if self.stay else \
            ((1, 0), (-1, 0), (0, 1), (0, -1))
        for k, (y, x) in enumerate(zip(fy, fx)):
            for dy, dx in steps:
                y2, x2 = y + dy, x + dx
                if 0 <= y2 < rows and 0 <= x2 < cols and not self.obstacles[y2, x2]:
                    src.append(k)
                    dst.append(where[y2 * cols + x2])
        src, dst = np.array(src), np.array(dst)
        o = m.add_vars(length * f, vtype=VarType.BINARY, name="occ").reshape(length, f)
        t = np.arange(length)
        m.add_rows(np.repeat(t, f), o.ravel(), 1.0, np.ones(length), np.ones(length), "one")
        for s, coord in ((xs, fx), (ys, fy)):
            m.add_rows(np.r_[np.repeat(t, f), t], np.r_[o.ravel(), s],
                       np.r_[np.tile(coord.astype(float), length), -np.ones(length)],
                       np.zeros(length), np.zeros(length), "link")
        k, e = length - 1, src.size
        if k < 1:
            return
        r = np.repeat(np.arange(k), e) * f + np.tile(dst, k)
        prev = o[:-1][:, src].ravel()
        m.add_rows(np.r_[np.arange(k * f), r], np.r_[o[1:].ravel(), prev],
                   np.r_[np.ones(k * f), -np.ones(k * e)], np.full(k * f, -np.inf),
                   np.zeros(k * f), "reach")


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
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--method", default="milp", choices=("milp", "landmark"))
    ap.add_argument("--solver", default="highs")
    ap.add_argument("--map", default=str(ROOT / "examples" / "maps" / "grid10.txt"))
    ap.add_argument("--only", nargs="*", default=["boxes", "runs", "cells"])
    ap.add_argument("--time-limit", type=float, default=20.0)
    args = ap.parse_args()
    spec = tbtc.load(ROOT / "specs" / "gridworld.tbt")
    base = Grid.from_file(args.map)
    forms = {"boxes": base, "runs": RowRuns(base.obstacles), "cells": CellOccupancy(base.obstacles)}
    rng = np.random.default_rng(2024)
    demos = [demo(args.steps, rng, base.obstacles.shape[0]) for _ in range(args.demos)]
    times: dict[str, list[float]] = {}
    costs: dict[str, list[float]] = {}
    sizes: dict[str, str] = {}
    limited: dict[str, int] = {name: 0 for name in args.only}
    for d in demos:                     # interleaved, so that a load change hits all alike
        for name in args.only:
            t0 = time.perf_counter()
            res = repair(spec, d, forms[name], method=args.method, solver=args.solver,
                         time_limit=args.time_limit)
            times.setdefault(name, []).append(time.perf_counter() - t0)
            costs.setdefault(name, []).append(round(res.cost, 6) if res.ok else res.status)
            st = res.solver_stats
            limited[name] += st.get("status_solver") == "feasible"
            sizes[name] = f"{st.get('num_integer', '?')} int / {st.get('num_vars', '?')} vars"
    ref = np.median(times[args.only[0]])
    print(f"grid repair: {args.demos} demos × {args.steps} steps, {args.map}, "
          f"method={args.method}, solver={args.solver}")
    print(f"{'formulation':<12}{'ratio':>7}{'median s':>10}{'p95 s':>9}{'limit':>7}   model")
    for name in args.only:
        t = np.array(times[name])
        print(f"{name:<12}{np.median(t) / ref:>7.2f}{np.median(t):>10.3f}"
              f"{np.percentile(t, 95):>9.3f}{limited[name]:>7}   {sizes[name]}")
    first = costs[args.only[0]]
    for name in args.only[1:]:
        if costs[name] != first and not any(limited.values()):
            print(f"MISMATCH: {name} costs {costs[name]} != {first}")
    print("limit: repairs stopped by --time-limit with a feasible, unproven trace")
    print("costs:", first)


if __name__ == "__main__":
    main()
