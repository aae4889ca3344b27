"""Landmark repair of recorded Safety-Gymnasium demos under linearized Dubins models.

    python benchmarks/repair_racecar.py [--case single multi] [--time-limit 3] [--steer 0.3]
                                        [--no-reverse] [--no-peer] [--demos N]

The demos are committed fixtures (benchmarks/data, recorded by benchmarks/record_demos.py):
``single``: 50 episodes of the committed Racecar demo agent (issue #14), repaired under
``Dubins(v, w, dt, heading="heading", steer=STEER, reverse=REVERSE)``; ``multi``: 50 episodes
of the scripted two-robot controller (issue #15), one LP over both robots under
``Product(Dubins(...), Dubins(...))``.  ``v``, ``w`` from the demos
(:func:`examples.safety_gym.demos.dubins_limits`).  Each violating demo is repaired as the
studies do (``repair_demo``: the spec pruned to the obstacles near the path,
``repair(method="landmark")``, checked against the full spec), with ``--time-limit`` seconds.

Printed per case: per-demo status, wall time and process CPU time (HiGHS's threads included:
on a shared machine the wall time is mostly other processes' load), the time distribution
(min/median/p90/p95/max, CPU median/p90/max, and over the repaired demos alone) and
counts by status, for tbtc's landmark (sequential convexification,
:mod:`tbtc.milp.convexify`) and, in the same run on the same demos and model, the peer: the
one LP linearized at the recording that the witness landmark solved before (then, as both
do when their landmark stalls, the full encoding's landmarks for a quarter of the time limit,
``tbtc.milp.repair.FALLBACK``).  The ratio
is peer / tbtc of the median time over the demos.
"""
from __future__ import annotations

import argparse
import functools
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import tbtc.milp.strategies as strategies  # noqa: E402
from demo_fixture import load  # noqa: E402
from tbtc.milp.convexify import convexified  # noqa: E402
from tbtc.models import Dubins, Product  # noqa: E402

DATA = ROOT / "benchmarks" / "data"


def _single(steer: float | None, reverse: bool, exact: bool = False):
    from examples.safety_gym import demos as md

    demos, meta = load(DATA / "racecar_demos.npz")
    v, w = md.dubins_limits(demos, meta["dt"])
    model = Dubins(v=v, w=w, dt=meta["dt"], heading="heading", steer=steer, reverse=reverse,
                   exact=exact)
    return demos, model, md.repair_demo


def _multi(steer: float | None, reverse: bool, exact: bool = False):
    from examples.safety_gym.multi import demos as md

    demos, meta = load(DATA / "multi_demos.npz")
    base = md.joint_dubins(demos, meta["dt"])
    model = Product(*(Dubins(m.v, m.w, m.dt, m.signals, m.heading, steer=steer, reverse=reverse,
                             exact=exact)
                      for m in base.models))
    return demos, model, md.repair_demo


def _run(demos, model, repair_demo, limit: float, label: str) -> dict[int, dict]:
    out = {}
    for i, d in enumerate(demos):
        c0 = time.process_time()
        r = repair_demo(d, model, limit)
        if r["status"] == "unchanged":
            continue
        out[i] = dict(r, cpu_s=time.process_time() - c0)
        print(f"  [{label}] demo {i:02d} n={r['length']:4d} {r['status']:<10} "
              f"{r['time_s']:6.3f} s (CPU {out[i]['cpu_s']:6.3f} s)"
              + (f"  cost {r['cost']:.3f}" if r["cost"] is not None else ""), flush=True)
    return out


def _summary(label: str, runs: dict[int, dict]) -> float:
    t = np.array([r["time_s"] for r in runs.values()])
    counts = Counter(r["status"] for r in runs.values())
    if t.size == 0:
        print(f"{label}: no violating demo")
        return float("nan")
    cpu = np.array([r["cpu_s"] for r in runs.values()])
    fixed = np.array([r["time_s"] for r in runs.values() if r["status"] == "repaired"])
    print(f"{label}: {t.size} violating demos; time min {t.min():.3f} / median "
          f"{np.median(t):.3f} / p90 {np.percentile(t, 90):.3f} / p95 "
          f"{np.percentile(t, 95):.3f} / max {t.max():.3f} s (CPU median "
          f"{np.median(cpu):.3f} / p90 {np.percentile(cpu, 90):.3f} / max {cpu.max():.3f} s); "
          f"{dict(counts)}; repaired ≤ 0.3 s: {int((fixed <= 0.3).sum())}"
          + (f"; repaired only: median {np.median(fixed):.3f} / p90 "
             f"{np.percentile(fixed, 90):.3f} / max {fixed.max():.3f} s" if fixed.size else ""))
    return float(np.median(t))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", nargs="+", default=["single", "multi"], choices=("single", "multi"))
    ap.add_argument("--time-limit", type=float, default=3.0)
    ap.add_argument("--steer", type=float, default=0.3, help="radians; 0: fixed headings")
    ap.add_argument("--no-reverse", action="store_true", help="speeds >= 0 only")
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--exact", action="store_true",
                    help="Dubins(exact=True): repair under the car, not its linearization")
    ap.add_argument("--demos", type=int, default=None, help="only the first N demos")
    a = ap.parse_args()
    steer = a.steer or None
    for case in a.case:
        demos, model, repair_demo = (_single if case == "single" else _multi)(
            steer, not a.no_reverse, a.exact)
        demos = demos[: a.demos]
        print(f"== {case}: {len(demos)} demos, steer {steer}, reverse {not a.no_reverse}, "
              f"exact {a.exact}, "
              f"time limit {a.time_limit} s")
        t0 = time.perf_counter()
        ours = _run(demos, model, repair_demo, a.time_limit, "tbtc")
        mine = _summary(f"{case} tbtc (convexified)", ours)
        print(f"  wall {time.perf_counter() - t0:.1f} s")
        if a.no_peer:
            continue
        saved = strategies.convexified
        strategies.convexified = functools.partial(convexified, rounds=1, clusters=False,
                                                   near=False)
        try:
            peer = _run(demos, model, repair_demo, a.time_limit, "peer")
        finally:
            strategies.convexified = saved
        theirs = _summary(f"{case} peer (one LP at the recording)", peer)
        both = [i for i in ours if i in peer and ours[i]["status"] == "repaired" ==
                peer[i]["status"]]
        if both:
            worse = [i for i in both if ours[i]["cost"] > peer[i]["cost"] * (1 + 1e-6) + 1e-9]
            ratio = np.median([ours[i]["cost"] / max(peer[i]["cost"], 1e-12) for i in both])
            print(f"  both repaired: {len(both)}; cost tbtc / peer median {ratio:.4f}, "
                  f"tbtc costlier on {len(worse)}")
        print(f"{case}: median time ratio peer / tbtc = {theirs / mine:.2f}×; repaired "
              f"{sum(r['status'] == 'repaired' for r in ours.values())} vs "
              f"{sum(r['status'] == 'repaired' for r in peer.values())}")


if __name__ == "__main__":
    main()
