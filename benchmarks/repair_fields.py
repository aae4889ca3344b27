"""Landmark repair across random disk fields: how many stall, and what becomes of them.

    python benchmarks/repair_fields.py [--fields 60] [--seed 7] [--time-limit 10] [--tbtc DIR]
                                       [--no-peer]

The fields are those of ``tests/test_repair_convexify.py`` (its ``_field`` spec and straight
``_columns`` recording, 1 to 8 disks of radius 0.2 with centres in [-1, 1] × [-0.4, 0.4],
30 to 90 samples, the recording at a height in [-0.2, 0.2]), drawn here with numpy from
``--seed``, under the single integrator, the Dubins car (steer 0.5), the reversing Dubins car
on a recording that backs up, and a product of two cars, in turn.  Each is repaired with
``method="landmark"`` and the time limit; printed: statuses, wall and CPU time (median / p90 /
max) over all fields and over the repaired ones, and how the landmark ended (its
``solver_stats``: stalled, flipped, refuted).  Every repaired trace is checked with the
reference evaluator (a failure stops the run).  The peer, in the same run on the same
fields: the same tbtc with the stall work of issue #14 off (no proof of infeasibility, no
flips, no extra rounds, the full encoding never skipped), with the ratio of the median CPU
times.  ``--tbtc DIR`` repairs with the tbtc of another checkout (before/after in one
sitting, ``--no-peer``; the fields are this checkout's).
"""
from __future__ import annotations

import argparse
import functools
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent


def _model(kind: str, dt: float):
    from tbtc.models import Dubins, Product, SingleIntegrator

    if kind == "integrator":
        return SingleIntegrator(v=3.0, dt=dt)
    if kind == "product":
        return Product(Dubins(2.0, 3.0, dt, ("x", "y"), "heading", steer=0.5),
                       Dubins(2.0, 3.0, dt, ("u", "w"), "heading2", steer=0.5))
    return Dubins(v=2.0, w=3.0, dt=dt, steer=0.5, reverse=kind == "reverse")


def _scene(rng: np.random.Generator, i: int):
    from test_repair_convexify import _columns, _field

    import tbtc

    k = int(rng.integers(1, 9))
    centres = [(float(rng.uniform(-1, 1)), float(rng.uniform(-0.4, 0.4))) for _ in range(k)]
    n, y0 = int(rng.integers(30, 91)), float(rng.uniform(-0.2, 0.2))
    kind = ("integrator", "dubins", "reverse", "product")[i % 4]
    text = _field(k)
    d = _columns(n, centres, heading=np.pi if kind == "reverse" else 0.0, y0=y0)
    if kind == "product":
        text = text.replace("signal x, y", "signal x, y, u, w").replace(
            "tbt main = par[2](", "tbt main = par[3](F (u >= 1.4), ")
        d = dict(d, u=d["x"].copy(), w=d["y"] + 1.0, heading2=d["heading"].copy())
    return tbtc.loads(text), d, _model(kind, 3.0 / n), kind


def _stats(label: str, t: np.ndarray, c: np.ndarray) -> str:
    if t.size == 0:
        return f"{label}: none"
    return (f"{label}: wall median {np.median(t):.3f} / p90 {np.percentile(t, 90):.3f} / max "
            f"{t.max():.3f} s, CPU median {np.median(c):.3f} / p90 {np.percentile(c, 90):.3f}"
            f" / max {c.max():.3f} s")


def _run(scenes, limit: float, label: str) -> list:
    from tbtc.eval.reference import robustness as reference
    from tbtc.milp.encode import DEFAULT_MARGIN
    from tbtc.milp.repair import repair

    rows = []
    for i, (spec, d, model, kind) in enumerate(scenes):
        c0, t0 = time.process_time(), time.perf_counter()
        res = repair(spec, d, model, method="landmark", time_limit=limit)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        st = res.solver_stats
        how = ("refuted" if st.get("refuted") else f"flipped {st['flips']}" if
               res.status == "repaired" and st.get("flips") else
               "stalled" if st.get("stalled") else "")
        if res.status == "repaired":
            cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
            assert reference(spec.tree(), cols) >= DEFAULT_MARGIN, (i, kind)
        rows.append((str(res.status), wall, cpu, how))
        print(f"  [{label}] field {i:02d} {kind:<10} n={len(d['x']):3d} {str(res.status):<10} "
              f"{wall:6.3f} s (CPU {cpu:6.3f} s) {how}", flush=True)
    return rows


def _summary(label: str, rows: list) -> float:
    t = np.array([r[1] for r in rows])
    c = np.array([r[2] for r in rows])
    ok = np.array([r[0] == "repaired" for r in rows])
    print(f"{label}: {dict(Counter(r[0] for r in rows))}; how: "
          f"{dict(Counter(r[3] for r in rows if r[3]))}")
    print("  " + _stats("all", t, c))
    print("  " + _stats("repaired", t[ok], c[ok]))
    print(f"  sum wall {t.sum():.1f} s, CPU {c.sum():.1f} s")
    return float(np.median(c))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=60)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--tbtc", type=Path, default=HERE, help="the checkout whose tbtc repairs")
    ap.add_argument("--no-peer", action="store_true")
    a = ap.parse_args()
    sys.path[:0] = [str(a.tbtc.resolve()), str(HERE / "tests")]
    def scenes() -> list:               # drawn afresh per run: no spec caches shared
        rng = np.random.default_rng(a.seed)
        return [_scene(rng, i) for i in range(a.fields)]
    print(f"{a.fields} fields, seed {a.seed}, time limit {a.time_limit:g} s")
    mine = _summary("tbtc", _run(scenes(), a.time_limit, "tbtc"))
    if a.no_peer:
        return
    import tbtc.milp.convexify as convexify
    import tbtc.milp.repair as repair_module
    import tbtc.milp.strategies as strategies

    saved = strategies.convexified, convexify.FAST, repair_module.ENCODE_SECONDS
    strategies.convexified = functools.partial(convexify.convexified, flips=0, refute=False)
    convexify.FAST, repair_module.ENCODE_SECONDS = 1.0, 0.0
    try:
        theirs = _summary("peer (no proof, flips, extra rounds, skip)",
                          _run(scenes(), a.time_limit, "peer"))
    finally:
        strategies.convexified, convexify.FAST, repair_module.ENCODE_SECONDS = saved
    print(f"median CPU ratio peer / tbtc = {theirs / mine:.2f}×")


if __name__ == "__main__":
    main()
