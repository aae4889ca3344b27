"""Landmark repair of a Dubins demo against K circular hazards: time per repair.

    python benchmarks/repair_disks.py [--steps 1000] [--hazards 5 20] [--data] [--profile]

The spec asks ``G (hypot(x - hz{i}_x, y - hz{i}_y) > 0.3)`` for each hazard i (Safety
Gymnasium's circular hazards) and ``F (y >= 1)``.  Hazard centres are constants, or with
``--data`` per-trace data signals (the recorded columns, as the experiment has them).  The
demo drives a quarter circle through some hazards and stops short of y = 1;
``Dubins(v=1, w=1.5, dt=0.02)`` reads its ``heading`` column.  Printed per K: the wall time
of ``tbtc.repair(..., method="landmark")``, its status, ρ after, the cost and the model size.
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tbtc  # noqa: E402
from tbtc.milp.dynamics import Dubins  # noqa: E402

DT = 0.02
CENTRE, RADIUS = np.array([-2.5, 0.5]), 3.0      # the demo's arc: east, turning north


def hazards(k: int) -> np.ndarray:
    """k centres along the arc: every third 0.2 inside it (the demo passes through the
    hazard), the others 0.8 outside."""
    phi = np.linspace(0.5, 1.3, k)
    r = RADIUS + np.where(np.arange(k) % 3 == 0, -0.2, 0.8)
    return CENTRE + r[:, None] * np.stack([np.sin(phi), -np.cos(phi)], axis=1)


def spec_text(centres: np.ndarray, data: bool) -> str:
    lines = ["signal x, y : real in [-3, 3]"]
    for i, (cx, cy) in enumerate(centres):
        if data:
            lines.append(f"signal hz{i}_x, hz{i}_y : real")
        else:
            lines.append(f"const hz{i}_x = {cx:.6f}\nconst hz{i}_y = {cy:.6f}")
    safe = " and ".join(f"hypot(x - hz{i}_x, y - hz{i}_y) > 0.3" for i in range(len(centres)))
    lines.append(f"tbt main = par[2](F (y >= 1), G ({safe}))")
    return "\n".join(lines)


def demo(steps: int, centres: np.ndarray, data: bool) -> dict[str, np.ndarray]:
    """A quarter circle at constant speed from (−2.5, −2.5) heading east to (0.5, 0.5)
    heading north (turn rate 0.08 rad/s, under w)."""
    phi = np.linspace(0.0, np.pi / 2, steps)
    out = {"x": CENTRE[0] + RADIUS * np.sin(phi), "y": CENTRE[1] - RADIUS * np.cos(phi),
           "heading": phi + 0.5 * (phi[1] - phi[0])}
    if data:
        for i, (cx, cy) in enumerate(centres):
            out[f"hz{i}_x"], out[f"hz{i}_y"] = np.full(steps, cx), np.full(steps, cy)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--hazards", type=int, nargs="+", default=[5, 20])
    ap.add_argument("--data", action="store_true")
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    for k in a.hazards:
        centres = hazards(k)
        spec = tbtc.loads(spec_text(centres, a.data))
        d = demo(a.steps, centres, a.data)
        model = Dubins(v=1.0, w=1.5, dt=DT)
        prof = cProfile.Profile() if a.profile else None
        t0 = time.perf_counter()
        if prof:
            prof.enable()
        res = tbtc.repair(spec, d, model, method="landmark", time_limit=a.time_limit)
        if prof:
            prof.disable()
        dt = time.perf_counter() - t0
        s = res.solver_stats
        print(f"K={k:3d} n={a.steps}: {dt:7.3f} s  {res.status}  ρ {res.robustness_before:+.3f} → "
              f"{res.robustness_after:+.3f}  cost {res.cost:.4f}  vars {s.get('num_vars')} rows "
              f"{s.get('num_rows')} ints {s.get('num_integer')}")
        if prof:
            pstats.Stats(prof).sort_stats("cumulative").print_stats(18)


if __name__ == "__main__":
    main()
