"""Per-step latency of tbtc.online against RTAMT's discrete-time online monitor.

Run: ``.venv/bin/python benchmarks/online.py [steps]``.  Prints, per formula, the
ratio RTAMT / tbtc of median per-step latency first, then the raw numbers, the
batched per-sample cost at N = 64 and the grid-world tree at horizon 1000.
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import tbtc
from tbtc.online import make_monitor

CASES = [
    ("G[0,10](x > 0.5)", "G[0, 10] x > 0.5", "always[0:10](x > 0.5)"),
    ("F[0,100] G[0,20](x > 0 and y < 1)", "F[0, 100] G[0, 20] (x > 0 and y < 1)",
     "eventually[0:100] always[0:20] ((x > 0) and (y < 1))"),
    ("(x > 0) U[0,50] (y > 0.5)", "(x > 0) U[0, 50] (y > 0.5)",
     "(x > 0) until[0:50] (y > 0.5)"),
]
HEADER = "signal x, y : real in [-1, 2]\n"


def _stats(ts: list[float]) -> tuple[float, float]:
    ts = sorted(ts)
    return statistics.median(ts) * 1e6, ts[int(0.99 * (len(ts) - 1))] * 1e6


def tbtc_steps(text: str, xs: np.ndarray, ys: np.ndarray) -> list[float]:
    mon = make_monitor(tbtc.loads(HEADER + f"tbt main = {text}"))
    out = []
    for x, y in zip(xs, ys):
        t = time.perf_counter()
        mon.update({"x": x, "y": y})
        out.append(time.perf_counter() - t)
    return out


def rtamt_steps(text: str, xs: np.ndarray, ys: np.ndarray) -> list[float] | None:
    try:
        import rtamt
    except ImportError:
        return None
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    spec.pastify()          # RTAMT's online monitor needs past-time formulas
    out = []
    for i, (x, y) in enumerate(zip(xs, ys)):
        t = time.perf_counter()
        spec.update(i, [("x", float(x)), ("y", float(y))])
        out.append(time.perf_counter() - t)
    return out


def main(steps: int = 2000) -> None:
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(-1, 2, steps), rng.uniform(-1, 2, steps)
    rows = []
    for name, ours, theirs in CASES:
        a = _stats(tbtc_steps(ours, xs, ys))
        r = rtamt_steps(theirs, xs, ys)
        rows.append((name, a, _stats(r) if r else None))
    print("ratio RTAMT/tbtc (median per-step latency):")
    for name, a, b in rows:
        print(f"  {name:40s} {b[0] / a[0]:6.2f}x" if b else f"  {name:40s} (rtamt missing)")
    print("\nper-step latency, µs (median / p99):")
    for name, a, b in rows:
        theirs = f"rtamt {b[0]:8.1f} / {b[1]:8.1f}" if b else "rtamt -"
        print(f"  {name:40s} tbtc {a[0]:8.1f} / {a[1]:8.1f}   {theirs}")
    print("\nbatched, N = 64 (µs per step / µs per sample):")
    for name, ours, _ in CASES:
        mon = make_monitor(tbtc.loads(HEADER + f"tbt main = {ours}"), batch=64)
        data = rng.uniform(-1, 2, (steps, 64, 2))
        t = time.perf_counter()
        for row in data:
            mon.update(row)
        per = (time.perf_counter() - t) / steps * 1e6
        print(f"  {name:40s} {per:8.1f} / {per / 64:6.2f}")
    grid = tbtc.loads("signal x, y : real in [0, 10]\nlet reach = abs(x - 9) + abs(y - 9) <= 0.5\n"
                      "let avoid = abs(x - 5) + abs(y - 5) >= 1\n"
                      "tbt main = par[2](F G reach, G avoid)")
    mon = make_monitor(grid)
    ts = []
    for k in range(1000):
        t = time.perf_counter()
        mon.update({"x": min(9.0, k / 50), "y": min(9.0, k / 50)})
        ts.append(time.perf_counter() - t)
    med, p99 = _stats(ts)
    print(f"\ngrid world par[2](F G reach, G avoid), horizon 1000: median {med:.1f} µs, "
          f"p99 {p99:.1f} µs, final ρ = {mon.value:.3f} ({mon.verdict})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
