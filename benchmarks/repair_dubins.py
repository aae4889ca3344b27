"""Continuous reach-avoid repair under the linearized Dubins car: time per landmark repair.

    python benchmarks/repair_dubins.py [--demos 10] [--steps 300 1000] [--method landmark]
                                       [--solver highs] [--time-limit 20] [--profile]

Bad demonstrations come from a small Dubins simulation (deterministic seed): a car starts at
(1, 2), drives at 0.6 of its top speed towards a way-point near the lower-right corner of the
obstacle of specs/reach_avoid.tbt, then turns (turn rate w) towards the goal.  Way-points left
of the corner make the turn cut through the obstacle; a random "give up" height makes the
car stop short of the goal; a demonstration that satisfies the spec is drawn again.  Each is
repaired under ``Dubins(v=1, w=1.5, dt=20/steps)`` with the l1 distance: headings are the
demonstration's (estimated from its positions), the speeds are decided, so the landmark
program is an LP.

Printed per length: median and p95 wall time of ``tbtc.repair`` (the paper's figure is
< 3 s, the issue's target < 0.3 s), the split of the median repair into its phases
(offline evaluation — ρ before/after, landmark segmentations, the verification —, the
witness walk and its atom rows (:mod:`tbtc.milp.witness`: the first landmark, without
encoding the formulas), the full encoding, landmark witnesses and fixings (only when
the first landmark fails), the dynamics rows, model translation, HiGHS, the rest),
statuses, costs next to the proven lower bound (:mod:`tbtc.milp.bound`: the repair without
dynamics), ρ before/after and the model size.  The peer, in the same run and on
the same demos: the same first landmark solved through the full encoding (every
formula encoded, its binaries fixed by the landmark — how ``repair`` solved it before the
witness walk, and still does when that landmark fails); the script checks both costs
agree and prints the time ratio.  ``--profile`` prints the cProfile top functions of
one repair per length.  ``--vs-milp`` instead prints, per demo, the default method's time,
cost and proven bound next to the MILP's optimum (``--steps 120 --demos 6`` for the README's
figures).
"""
from __future__ import annotations

import argparse
import copy
import cProfile
import functools
import math
import pstats
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import tbtc  # noqa: E402
import tbtc.milp.problem as problem_module  # noqa: E402
import tbtc.milp.repair as repair_module  # noqa: E402
import tbtc.milp.convexify as convexify_module  # noqa: E402
import tbtc.milp.strategies as strategies_module  # noqa: E402
from tbtc.eval.offline import evaluate  # noqa: E402
from tbtc.milp.dynamics import Dubins  # noqa: E402
from tbtc.milp.encode import DEFAULT_MARGIN, encode, solve_exact  # noqa: E402
from tbtc.milp.encode_landmark import fixings, witnesses  # noqa: E402

SPEC = ROOT / "specs" / "reach_avoid.tbt"
START = np.array([1.0, 2.0])
GOAL = np.array([7.5, 8.5])
V_MAX, TURN_RATE, HORIZON = 1.0, 1.5, 20.0


def simulate(steps: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """One demonstration: pursue a way-point near the obstacle corner, then the goal."""
    dt = HORIZON / steps
    waypoint = rng.uniform([4.3, 3.0], [5.6, 3.8])
    give_up = rng.uniform(6.5, 7.9) if rng.random() < 0.6 else math.inf
    p = START.copy()
    d = waypoint - p
    th = math.atan2(d[1], d[0])
    out = [p]
    target = waypoint
    for _ in range(steps - 1):
        d = target - p
        if target is waypoint and np.hypot(*d) < 0.3:
            target = GOAL
            d = target - p
        want = math.atan2(d[1], d[0])
        th += float(np.clip((want - th + math.pi) % (2 * math.pi) - math.pi,
                            -TURN_RATE * dt, TURN_RATE * dt))
        stopped = p[1] > give_up or (target is GOAL and np.hypot(*d) < 0.2)
        speed = 0.0 if stopped else 0.6 * V_MAX
        p = p + speed * dt * np.array([math.cos(th), math.sin(th)])
        out.append(p)
    arr = np.array(out)
    return {"x": arr[:, 0], "y": arr[:, 1]}


def violation(spec: tbtc.Spec, d: dict[str, np.ndarray]) -> str:
    """What a demonstration does wrong: cuts through the obstacle, stops short, or both."""
    reach, safe = spec.tree("main").children
    wrong = []
    if evaluate(safe, d).robustness < 1e-3:
        wrong.append("enters the obstacle")
    if evaluate(reach, d).robustness < 1e-3:
        wrong.append("stops short")
    return " and ".join(wrong)


def demos(spec: tbtc.Spec, steps: int, count: int, seed: int = 2024) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        d = simulate(steps, rng)
        if tbtc.robustness(spec, d) < 1e-3:          # only demonstrations that violate
            out.append(d)
    return out


def full_encoding_landmark(spec: tbtc.Spec, d: dict, model: Dubins) -> tuple[float, float]:
    """The first landmark through the full encoding, verified: (seconds, l1 cost)."""
    t0 = time.perf_counter()
    node, n = spec.tree("main"), len(d["x"])
    enc = encode(node, spec.signals, n, margin=DEFAULT_MARGIN + repair_module.CUSHION)
    repair_module._constrain(enc, model, ("x", "y"), d, n, False, "l1")
    fix = fixings(enc.groups, evaluate(node, d, segments=True).segments,
                  witnesses(enc.groups, d))
    m = copy.copy(enc.model)
    m.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    sol = solve_exact(m)
    out = enc.trace(sol.x)
    if evaluate(node, out).robustness < DEFAULT_MARGIN:
        raise SystemExit("the full encoding's landmark did not verify")
    return time.perf_counter() - t0, float(sum(np.abs(out[k] - d[k]).sum() for k in out))


class Phases:
    """Wall time per phase of ``repair``: its module-level helpers wrapped with timers."""

    NAMES = {"evaluate": "offline ρ", "witness_atoms": "walk", "encode_atoms": "atom rows",
             "encode": "encode", "witnesses": "witnesses", "fixings": "fixings",
             "solve_exact": "solve"}

    def __init__(self) -> None:
        self.t: dict[str, float] = defaultdict(float)
        self.highs = 0.0
        for name in self.NAMES:                # wherever the repair's modules call it
            for module in (repair_module, strategies_module, convexify_module, problem_module):
                if hasattr(module, name):
                    setattr(module, name, self._wrap(name, getattr(module, name)))

    def _wrap(self, name: str, fn):
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
            finally:
                self.t[name] += time.perf_counter() - t0
            if name == "solve_exact":
                self.highs += out.runtime
            return out
        return timed

    def reset(self) -> None:
        self.t.clear()
        self.highs = 0.0

    def split(self, total: float, dynamics: float) -> dict[str, float]:
        out = {self.NAMES[k]: self.t.get(k, 0.0) for k in self.NAMES}
        out["translate"] = out.pop("solve") - self.highs
        out["highs"] = self.highs
        out["dynamics"] = dynamics
        out["rest"] = total - sum(out.values())
        return out


class TimedDubins(Dubins):
    elapsed = 0.0

    def constrain(self, *args, **kwargs) -> None:
        t0 = time.perf_counter()
        super().constrain(*args, **kwargs)
        self.elapsed += time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--steps", type=int, nargs="+", default=[300, 1000])
    ap.add_argument("--method", default="landmark", choices=("milp", "landmark"))
    ap.add_argument("--solver", default="highs")
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--vs-milp", action="store_true",
                    help="instead: the default method (auto, no time limit) against the "
                    "MILP's proven optimum, per demo")
    args = ap.parse_args()
    spec = tbtc.load(SPEC)
    if args.vs_milp:
        return vs_milp(spec, args)
    phases = Phases()
    rows, splits, details = [], {}, {}
    for steps in args.steps:
        model = TimedDubins(V_MAX, TURN_RATE, HORIZON / steps)
        batch = demos(spec, steps, args.demos)
        repair_module.repair(spec, batch[0], model, method=args.method, solver=args.solver,
                             time_limit=args.time_limit)           # warm-up: imports, HiGHS
        times, per_split, results = [], [], []
        for d in batch:
            phases.reset()
            model.elapsed = 0.0
            t0 = time.perf_counter()
            res = repair_module.repair(spec, d, model, method=args.method, solver=args.solver,
                                       time_limit=args.time_limit)
            total = time.perf_counter() - t0
            times.append(total)
            per_split.append(phases.split(total, model.elapsed))
            results.append(res)
        peer = [full_encoding_landmark(spec, d, model) for d in batch]
        for r, (_, cost) in zip(results, peer):     # the MILP may only be cheaper
            off = r.cost - cost if args.method == "milp" else abs(r.cost - cost)
            if r.ok and off > 1e-6 * max(1.0, cost):
                raise SystemExit(f"costs differ: {args.method} repair {r.cost}, the full "
                                 f"encoding's landmark {cost}")
        peer_t = np.array([p[0] for p in peer])
        t = np.array(times)
        mid = int(np.argsort(t)[len(t) // 2])
        splits[steps] = per_split[mid]
        st = next((r.solver_stats for r in results if r.solver_stats), {})
        statuses = defaultdict(int)
        for r in results:
            statuses[r.status] += 1
        rows.append((steps, np.median(t), np.percentile(t, 95), dict(statuses),
                     st.get("num_vars"), st.get("num_rows"), st.get("num_integer"),
                     np.median(peer_t), np.median(peer_t / t)))
        details[steps] = [(r, violation(spec, d)) for r, d in zip(results, batch)]
        if args.profile:
            pr = cProfile.Profile()
            pr.enable()
            repair_module.repair(spec, batch[mid], model, method=args.method,
                                 solver=args.solver, time_limit=args.time_limit)
            pr.disable()
            print(f"--- cProfile, one repair of {steps} steps (cumulative, top 25)")
            pstats.Stats(pr).sort_stats("cumulative").print_stats(25)

    print(f"Dubins reach-avoid repair: {args.demos} demos per length, method={args.method}, "
          f"solver={args.solver}, metric=l1, {SPEC.relative_to(ROOT)}")
    print(f"{'steps':>6}{'median s':>10}{'p95 s':>8}{'target':>8}{'full enc. s':>13}"
          f"{'ratio':>7}   statuses   model (vars / rows / integer)")
    for steps, med, p95, statuses, nv, nr, ni, peer_med, ratio in rows:
        ok = "met" if p95 < 0.3 else "missed"
        print(f"{steps:>6}{med:>10.3f}{p95:>8.3f}{ok:>8}{peer_med:>13.3f}{ratio:>6.1f}×   "
              f"{', '.join(f'{k} {v}' for k, v in statuses.items())}   {nv} / {nr} / {ni}")
    print("(full enc.: the same landmark through the full encoding, same demos, same costs; "
          "ratio: median of its time / the repair's)")
    names = list(next(iter(splits.values())))
    print("\nsplit of the median repair, seconds:")
    print(f"{'steps':>6}" + "".join(f"{n:>11}" for n in names))
    for steps, sp in splits.items():
        print(f"{steps:>6}" + "".join(f"{sp[n]:>11.4f}" for n in names))
    for steps, results in details.items():
        print(f"\n{steps} steps: cost (l1) and ρ before → after per demo")
        for r, wrong in results:
            bound = "" if r.bound is None else f"   bound {r.bound:7.3f}"
            print(f"  {r.status:<10} cost {r.cost:8.3f}{bound}   ρ {r.robustness_before:+.3f} "
                  f"→ {r.robustness_after:+.4f}   landmarks {r.landmarks_tried}   ({wrong})")


def vs_milp(spec: tbtc.Spec, args) -> None:
    """The default repair (``method="auto"``, no time limit) next to the MILP optimum."""
    print(f"Dubins reach-avoid: method=auto (no time limit) vs method=milp "
          f"(time limit {args.time_limit:g} s), {args.demos} demos per length")
    print(f"{'steps':>6}{'auto s':>8}{'auto cost':>11}{'bound':>9}{'milp s':>8}"
          f"{'milp cost':>11}{'auto/opt':>10}")
    for steps in args.steps:
        model = Dubins(V_MAX, TURN_RATE, HORIZON / steps)
        for d in demos(spec, steps, args.demos):
            t0 = time.perf_counter()
            auto = repair_module.repair(spec, d, model, solver=args.solver)
            ta = time.perf_counter() - t0
            t0 = time.perf_counter()
            best = repair_module.repair(spec, d, model, method="milp", solver=args.solver,
                                        time_limit=args.time_limit)
            tm = time.perf_counter() - t0
            tag = "" if best.optimal else " (not proven)"
            print(f"{steps:>6}{ta:>8.3f}{auto.cost:>11.3f}{auto.bound or 0:>9.3f}{tm:>8.2f}"
                  f"{best.cost:>11.3f}{auto.cost / max(best.cost, 1e-12):>10.4f}{tag}")


if __name__ == "__main__":
    main()
