"""Windowed vs full landmark repair on long synthetic demos that follow their model.

    python benchmarks/repair_window.py [--steps 1000 2000] [--hazards 20 40] [--demos 5]
                                       [--models integrator dubins] [--time-limit 10]

A demo is a smooth S-curve from (−3, 0) to (3, 0) that drives at 0.8 of the top speed and
stops a little short of the goal ``F (x >= 2.9)``; K disk hazards (radius 0.15) lie near
the curve, every fourth one on it (the demo passes through it), the others 0.3–0.6 aside.
The recording follows its model by construction (the integrator: steps under v·dt; the
steered Dubins car, ``steer=0.3, reverse=True``: its heading column is the direction of each
step), which is what a windowed repair (:mod:`tbtc.milp.window`) needs.  Each demo is
repaired with ``method="landmark"`` twice in the same run: windows on (tbtc,
``tbtc.milp.strategies.WINDOWS = True``, the default for the integrator) and off (the full
program, the peer; the default for the Dubins car).
Printed per configuration: counts by status, min / median / p95 / max time of each, the
ratio peer / tbtc of the median times, and the cost ratio tbtc / peer over the demos both repaired (≥ 1: a windowed repair is an upper bound on the full one).
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tbtc  # noqa: E402
import tbtc.milp.strategies as strategies  # noqa: E402
from tbtc.models import Dubins, SingleIntegrator  # noqa: E402

V, RADIUS = 1.0, 0.15


def demo(steps: int, k: int, seed: int) -> tuple[dict, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, steps)
    x = -3.0 + 5.85 * s
    y = 0.6 * np.sin(2 * np.pi * s * rng.uniform(0.8, 1.2))
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    dt = length / (0.8 * V * (steps - 1)) * 1.5          # the fastest step at 0.8·V or less
    heading = np.arctan2(np.diff(y), np.diff(x))
    heading = np.r_[heading, heading[-1]]
    on = rng.choice(np.arange(steps // 10, steps - steps // 10), size=k, replace=False)
    side = np.where(np.arange(k) % 4 == 0, rng.uniform(-0.05, 0.05, k),
                    rng.choice([-1.0, 1.0], k) * rng.uniform(0.3, 0.6, k))
    nx, ny = -np.sin(heading[on]), np.cos(heading[on])
    centres = np.stack([x[on] + side * nx, y[on] + side * ny], axis=1)
    return {"x": x, "y": y, "heading": heading}, centres, dt


def spec_text(centres: np.ndarray) -> str:
    lines = ["signal x, y : real in [-5, 5]", "signal heading : real"]
    safe = " and ".join(f"hypot(x - {cx:.6f}, y - {cy:.6f}) > {RADIUS}" for cx, cy in centres)
    lines.append(f"tbt main = par[2](F (x >= 2.9), G ({safe}))")
    return "\n".join(lines)


def _line(label: str, t: np.ndarray, counts: Counter) -> str:
    return (f"  {label:<5} time min {t.min():.3f} / median {np.median(t):.3f} / p95 "
            f"{np.percentile(t, 95):.3f} / max {t.max():.3f} s; {dict(counts)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[1000, 2000])
    ap.add_argument("--hazards", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--demos", type=int, default=5)
    ap.add_argument("--models", nargs="+", default=["integrator", "dubins"],
                    choices=("integrator", "dubins"))
    ap.add_argument("--time-limit", type=float, default=10.0)
    a = ap.parse_args()
    for kind in a.models:
        for n in a.steps:
            for k in a.hazards:
                runs: dict[bool, list] = {True: [], False: []}
                for seed in range(a.demos):
                    d, centres, dt = demo(n, k, seed)
                    model = SingleIntegrator(v=V, dt=dt) if kind == "integrator" else \
                        Dubins(v=V, w=3.0, dt=dt, steer=0.3, reverse=True)
                    spec = tbtc.loads(spec_text(centres))
                    for win in (True, False):
                        strategies.WINDOWS = win
                        t0 = time.perf_counter()
                        res = tbtc.repair(spec, d, model, method="landmark",
                                          time_limit=a.time_limit)
                        runs[win].append((time.perf_counter() - t0, str(res.status), res.cost,
                                          res.solver_stats.get("window_samples")))
                strategies.WINDOWS = None
                print(f"{kind} n={n} K={k}: {a.demos} demos")
                for win, label in ((True, "tbtc"), (False, "peer")):
                    t = np.array([r[0] for r in runs[win]])
                    print(_line(label, t, Counter(r[1] for r in runs[win])))
                both = [(w[2], f[2]) for w, f in zip(runs[True], runs[False])
                        if w[1] == "repaired" == f[1]]
                used = [r[3] for r in runs[True] if r[3] is not None]
                tm = np.median([r[0] for r in runs[True]])
                tp = np.median([r[0] for r in runs[False]])
                ratio = [w / max(f, 1e-12) for w, f in both]
                mid = np.median(used) if used else 0
                print(f"  windowed {len(used)} of {a.demos} (median {mid:.0f} "
                      f"samples in windows); median time peer / tbtc {tp / tm:.2f}×; cost tbtc / "
                      f"peer over {len(both)} both repaired: median "
                      f"{np.median(ratio) if ratio else float('nan'):.4f}, max "
                      f"{max(ratio) if ratio else float('nan'):.4f}", flush=True)


if __name__ == "__main__":
    main()
