"""Per-step latency of tbtc.online against RTAMT's discrete-time online monitor.

Run: ``.venv/bin/python benchmarks/online.py [steps] [repeats]`` (defaults 2000, 3);
``benchmarks/online.py memory ...`` is the memory section (:mod:`online_memory`).
Every measurement runs ``repeats`` times and keeps the run with the best median
(the machines are shared); tbtc's median over its first H + 1 steps, a separate
measurement of only H + 1 samples, keeps its own best run.  Prints ratios first
(RTAMT / tbtc of the per-step latency: median over all steps, tbtc's median over
the first H + 1 steps against RTAMT's median, p99 over all steps), then the raw
numbers, the batched per-sample cost at N = 64, past-time formulas (LANGUAGE.md §11)
against RTAMT's online monitor and, where the ``reelay`` package imports, Reelay's (values
checked equal over the whole run), past leaves after a tree's first sample against their
future twins, formulas that never settle, and the paper's trees at
horizon 1000.

What is compared: tbtc's value after k samples is ρ of the prefix at position 0
(LANGUAGE.md §6); for a bounded formula it is final once the horizon H is in, and
the monitor stops stepping the tree then, so the steady state is the input check.
RTAMT (pastified) reports a fresh sliding-window value every step.  So the table
also gives tbtc's median over the first H + 1 steps (before it settles), and the
"never settle" section gives tbtc's steady cost on formulas whose value keeps moving.
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import tbtc
from tbtc.online import make_monitor

CASES = [   # name, tbtc text, RTAMT text, horizon
    ("G[0,10](x > 0.5)", "G[0, 10] x > 0.5", "always[0:10](x > 0.5)", 10),
    ("F[0,100] G[0,20](x > 0 and y < 1)", "F[0, 100] G[0, 20] (x > 0 and y < 1)",
     "eventually[0:100] always[0:20] ((x > 0) and (y < 1))", 120),
    ("(x > 0) U[0,50] (y > 0.5)", "(x > 0) U[0, 50] (y > 0.5)",
     "(x > 0) until[0:50] (y > 0.5)", 50),
]
UNSETTLED = [
    ("G (x > 0.5 -> F[0,10] y > 0.5)", "G (x > 0.5 -> F[0, 10] y > 0.5)"),
    ("F (x > 1.9 and G[0,5] y < 0)", "F (x > 1.9 and G[0, 5] y < 0)"),
    ("seq(x > 1.9, F[0,20] y > 1.9)", "seq(x > 1.9, F[0, 20] y > 1.9)"),
    ("G F[0,20] x > 0.5", "G F[0, 20] x > 0.5"),
    ("G F[0,200] x > 0.5", "G F[0, 200] x > 0.5"),
    ("F (x > 1.9 and G[0,200] y < 0)", "F (x > 1.9 and G[0, 200] y < 0)"),
    ("G ((x > 0) U[0,20] (y > 0.5))", "G ((x > 0) U[0, 20] (y > 0.5))"),
    ("G ((x > 0) U[0,200] (y > 0.5))", "G ((x > 0) U[0, 200] (y > 0.5))"),
]
HEADER = "signal x, y : real in [-1, 2]\n"
# past-time formulas (LANGUAGE.md §11): name, tbtc text, RTAMT text of the same value per step
# (G φ over a prefix is min of φ over its positions: RTAMT's `historically φ` at the newest one)
PAST = [
    ("G (x > 0.5 -> O[0,10] y > 0.5)", "G (x > 0.5 -> O[0, 10] y > 0.5)",
     "historically((x > 0.5) -> once[0:10](y > 0.5))"),
    ("G H[0,50] x < 2", "G H[0, 50] x < 2", "historically(historically[0:50](x < 2))"),
    ("G ((x > 0) S[0,50] (y > 0.5))", "G ((x > 0) S[0, 50] (y > 0.5))",
     "historically((x > 0) since[0:50] (y > 0.5))"),
]
# the bare formulas: tbtc's value is ρ at position 0 (final after one sample, then only the
# input check runs), RTAMT's the formula at the newest position — not the same value
PAST_BARE = [("H[0,50] x < 2", "H[0, 50] x < 2", "historically[0:50](x < 2)"),
             ("(x > 0) S[0,50] (y > 0.5)", "(x > 0) S[0, 50] (y > 0.5)",
              "(x > 0) since[0:50] (y > 0.5)")]


def _stats(ts: list[float]) -> tuple[float, float]:
    ts = sorted(ts)
    return statistics.median(ts) * 1e6, ts[int(0.99 * (len(ts) - 1))] * 1e6


def _best(run, repeats: int) -> list[float]:
    """The per-step times of the run (of ``repeats``) with the lowest median."""
    return min((run() for _ in range(repeats)), key=statistics.median)


def _timed_updates(mon, inputs) -> list[float]:
    out = []
    for x in inputs:
        t = time.perf_counter()
        mon.update(x)
        out.append(time.perf_counter() - t)
    return out


def tbtc_steps(spec, samples: list[dict]) -> list[float]:
    return _timed_updates(make_monitor(spec), samples)


def numpy_steps(spec, samples: list[dict]) -> list[float]:
    """Per-step times of the numpy engine on one stream (a batch of N = 1)."""
    return _timed_updates(make_monitor(spec, batch=1),
                          [np.array([[s[n] for n in ("x", "y")]]) for s in samples])


def rtamt_steps(text: str, xs: np.ndarray, ys: np.ndarray, past: bool = False,
                values: list | None = None) -> list[float] | None:
    """Per-step times of RTAMT's online monitor (``past``: the text is past-time already, not
    pastified; ``values`` collects its outputs)."""
    try:
        import rtamt
    except ImportError:
        return None
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    if not past:
        spec.pastify()          # RTAMT's online monitor needs past-time formulas
    if values is not None:
        for i, (x, y) in enumerate(zip(xs, ys)):
            values.append(spec.update(i, [("x", float(x)), ("y", float(y))]))
        return []
    out = []
    for i, (x, y) in enumerate(zip(xs, ys)):
        t = time.perf_counter()
        spec.update(i, [("x", float(x)), ("y", float(y))])
        out.append(time.perf_counter() - t)
    return out


def batched(spec, data: np.ndarray, repeats: int) -> float:
    """Best mean µs per call over the whole run, N streams per call."""
    best = np.inf
    for _ in range(repeats):
        mon = make_monitor(spec, batch=data.shape[1])
        t = time.perf_counter()
        for row in data:
            mon.update(row)
        best = min(best, (time.perf_counter() - t) / data.shape[0] * 1e6)
    return best


def shipdeck_samples(steps: int) -> list[dict]:
    """Fly to the aft gate, hold 15 samples, turn to heading 0, fly to the deck, descend."""
    out = []
    for k in range(steps):
        u = k / steps
        if u < 0.3:
            f = u / 0.3
            x, y, z, h = -60 + 40 * f, 30 - 30 * f, 30 - 20 * f, 0.8
        elif k < 0.3 * steps + 15:
            x, y, z, h = -20.0, 0.0, 10.0, 0.8
        elif u < 0.7:
            f = (u - 0.3) / 0.4
            x, y, z, h = -20 + 20 * f, 0.0, 10.0, 0.0
        else:
            f = (u - 0.7) / 0.3
            x, y, z, h = 0.0, 0.0, 10 * (1 - f), 0.0
        out.append({"x": x, "y": y, "z": max(z, 0.0), "heading": h})
    return out


def main(steps: int = 2000, repeats: int = 3) -> None:
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(-1, 2, steps), rng.uniform(-1, 2, steps)
    samples = [{"x": x, "y": y} for x, y in zip(xs, ys)]
    rows = []
    for name, ours, theirs, h in CASES:
        spec = tbtc.loads(HEADER + f"tbt main = {ours}")
        runs = [tbtc_steps(spec, samples) for _ in range(repeats)]
        a = min(runs, key=statistics.median)
        warm = min(statistics.median(run[:h + 1]) for run in runs)   # its own best of
        r = _best(lambda: rtamt_steps(theirs, xs, ys), repeats) \
            if rtamt_steps(theirs, xs[:2], ys[:2]) is not None else None
        rows.append((name, _stats(a), warm * 1e6, _stats(r) if r else None))
    print(f"ratio RTAMT/tbtc, per-step latency (steps = {steps}, best of {repeats}):")
    print(f"  {'formula':40s} {'median':>10s} {'median H+1':>11s} {'p99':>8s}")
    for name, a, pre, b in rows:
        print(f"  {name:40s} {b[0] / a[0]:9.1f}x {b[0] / pre:10.1f}x {b[1] / a[1]:7.1f}x" if b
              else f"  {name:40s} (rtamt missing)")
    print("\nper-step latency, µs (median / p99; tbtc's median over the first H+1 steps):")
    for name, a, pre, b in rows:
        theirs = f"rtamt {b[0]:7.1f} / {b[1]:7.1f}" if b else "rtamt -"
        print(f"  {name:40s} tbtc {a[0]:6.2f} / {a[1]:7.1f} (first H+1: {pre:6.1f})   {theirs}")

    print("\nbatched, N = 64, mean over the run (µs per call / µs per sample):")
    data = rng.uniform(-1, 2, (steps, 64, 2))
    for name, ours in [(c[0], c[1]) for c in CASES] + UNSETTLED[:1]:
        per = batched(tbtc.loads(HEADER + f"tbt main = {ours}"), data, repeats)
        print(f"  {name:40s} {per:8.1f} / {per / 64:6.2f}")

    past_section(xs, ys, samples, rng, steps, repeats)
    past_later_section(samples, repeats)

    print("\nnever settle (tbtc only; RTAMT cannot pastify unbounded future operators), µs; "
          "the one-stream float engine against the numpy engine at N = 1 (the plain method "
          "it replaces; > 1: the float engine is faster):")
    for name, ours in UNSETTLED:
        spec = tbtc.loads(HEADER + f"tbt main = {ours}")
        a = _stats(_best(lambda: tbtc_steps(spec, samples), repeats))
        one = _stats(_best(lambda: numpy_steps(spec, samples), repeats))
        print(f"  {name:40s} median {a[0]:6.1f}   p99 {a[1]:7.1f}   numpy N=1 median "
              f"{one[0]:6.1f}   ratio {one[0] / a[0]:5.2f}")

    grid = tbtc.loads("signal x, y : real in [0, 10]\nlet reach = abs(x - 9) + abs(y - 9) <= 0.5\n"
                      "let avoid = abs(x - 5) + abs(y - 5) >= 1\n"
                      "tbt main = par[2](F G reach, G avoid)")
    trees = [("grid world par[2](F G reach, G avoid)", grid,
              [{"x": min(9.0, k / 50), "y": min(9.0, k / 50)} for k in range(1000)]),
             ("grid world (specs/gridworld.tbt)", tbtc.load("specs/gridworld.tbt"),
              [{"x": float(min(9, k // 50)), "y": float(min(9, k // 100))} for k in range(1000)]),
             ("ship deck (specs/shipdeck.tbt)", tbtc.load("specs/shipdeck.tbt"),
              shipdeck_samples(1000))]
    print("\npaper trees, horizon 1000, µs per step (median / p99; median of steps "
          "0-99 vs 900-999):")
    for name, spec, trace in trees:
        ts = _best(lambda: tbtc_steps(spec, trace), repeats)
        (med, p99), early, late = _stats(ts), _stats(ts[:100])[0], _stats(ts[900:])[0]
        mon = make_monitor(spec)
        for s in trace:
            mon.update(s)
        print(f"  {name:40s} {med:7.1f} / {p99:7.1f}   {early:7.1f} vs {late:7.1f}   "
              f"final ρ = {mon.value:.3f} ({mon.verdict})")


def past_section(xs, ys, samples, rng, steps: int, repeats: int) -> None:
    """Past-time formulas against RTAMT's online monitor (and Reelay's, where installed:
    :mod:`benchmarks.reelay_past`), same values checked on the whole run."""
    print("\npast-time formulas, per-step latency, µs (median / p99), ratio RTAMT/tbtc of "
          "the median:")
    for name, ours, theirs in PAST + PAST_BARE:
        spec = tbtc.loads(HEADER + f"tbt main = {ours}")
        a = _stats(_best(lambda: tbtc_steps(spec, samples), repeats))
        r = None
        if rtamt_steps(theirs, xs[:2], ys[:2], past=True) is not None:
            r = _stats(_best(lambda: rtamt_steps(theirs, xs, ys, past=True), repeats))
        same = ""
        if (name, ours, theirs) in PAST and r is not None:
            mon, got = make_monitor(spec), []
            for s in samples:
                got.append(mon.update(s))
            want = []
            rtamt_steps(theirs, xs, ys, past=True, values=want)
            same = "  same values" if got == [float(v) for v in want] else "  VALUES DIFFER"
        theirs_t = f"rtamt {r[0]:7.2f} / {r[1]:7.1f}   {r[0] / a[0]:6.1f}x" if r else "rtamt -"
        print(f"  {name:40s} tbtc {a[0]:6.2f} / {a[1]:6.1f}   {theirs_t}{same}")
    if reelay_steps(REELAY[0][2], xs[:2], ys[:2]) is None:
        print("  (reelay not installed: no Reelay column)")
    for name, ours, text in REELAY:
        spec = tbtc.loads(HEADER + f"tbt main = {ours}")
        a = _stats(_best(lambda: tbtc_steps(spec, samples), repeats))
        r = _best(lambda: reelay_steps(text, xs, ys), repeats) \
            if reelay_steps(text, xs[:2], ys[:2]) is not None else None
        if r is None:
            continue
        mon, want = make_monitor(spec), []
        got = [mon.update(s) for s in samples]
        reelay_steps(text, xs, ys, values=want)
        same = "  same values" if got == want else "  VALUES DIFFER"
        b = _stats(r)
        print(f"  {name:40s} tbtc {a[0]:6.2f} / {a[1]:6.1f}   reelay {b[0]:7.2f} / "
              f"{b[1]:7.1f}   {b[0] / a[0]:6.1f}x{same}")
    print("\npast-time formulas, batched, N = 64 (µs per call / µs per sample):")
    data = rng.uniform(-1, 2, (steps, 64, 2))
    for name, ours, _ in PAST + PAST_BARE:
        per = batched(tbtc.loads(HEADER + f"tbt main = {ours}"), data, repeats)
        print(f"  {name:40s} {per:8.1f} / {per / 64:6.2f}")


# past leaves that may start later (a history per start, tbtc.online.clipped): the tree, and
# its peer, the same tree with a past-free leaf of the same shape there
PAST_LATER = [
    ("seq(x > 1.9, F[0,5] O[0,3] y > 1.9)", "seq(x > 1.9, F[0, 5] O[0, 3] y > 1.9)",
     "seq(x > 1.9, F[0, 5] F[0, 3] y > 1.9)"),
    ("fallback(x > 1.9, G[0,10] (y > .5 -> O[0,10] x > .5))",
     "fallback(x > 1.9, G[0, 10] (y > 0.5 -> O[0, 10] x > 0.5))",
     "fallback(x > 1.9, G[0, 10] (y > 0.5 -> F[0, 10] x > 0.5))"),
    ("repeat[1,inf](F[0,2] (y > .3 S x > .6))", "repeat[1, inf](F[0, 2] (y > 0.3 S x > 0.6))",
     "repeat[1, inf](F[0, 2] (y > 0.3 U[0, 2] x > 0.6))"),
    ("seq(x > 1.9, G (y > .5 -> O[0,10] x > .5))", "seq(x > 1.9, G (y > 0.5 -> O[0, 10] x > 0.5))",
     "seq(x > 1.9, G (y > 0.5 -> F[0, 10] x > 0.5))"),
]


def past_later_section(samples, repeats: int) -> None:
    print("\npast leaves after the first sample, µs per step (median), ratio to the same tree "
          "with a past-free leaf of the same shape (its future twin):")
    for name, ours, peer in PAST_LATER:
        a, b = (_stats(_best(lambda: tbtc_steps(tbtc.loads(HEADER + f"tbt main = {t}"),
                                                samples), repeats))[0] for t in (ours, peer))
        print(f"  {name:56s} {a:7.1f}   twin {b:7.1f}   {a / b:5.2f}x")


# Reelay's discrete-time robustness monitor, where the package is installed (it is not a
# dependency: e.g. ``python -m venv .venv-reelay && .venv-reelay/bin/pip install reelay``, then
# run with PYTHONPATH=.venv-reelay/lib/python3.11/site-packages); its `{x > c}` is x − c
REELAY = [(name, ours, theirs.replace("(x > 0.5)", "{x > 0.5}").replace("(y > 0.5)", "{y > 0.5}")
           .replace("(x < 2)", "{x < 2}").replace("(x > 0)", "{x > 0}"))
          for name, ours, theirs in PAST]


def reelay_steps(text: str, xs: np.ndarray, ys: np.ndarray,
                 values: list | None = None) -> list[float] | None:
    try:
        from reelay.discrete_timed_monitor import discrete_timed_monitor
    except ImportError:
        return None
    mon = discrete_timed_monitor(pattern=text, semantics="robustness", condense=False)
    out = []
    for x, y in zip(xs, ys):
        sample = {"x": float(x), "y": float(y)}
        t = time.perf_counter()
        v = mon.update(sample)
        out.append(time.perf_counter() - t)
        if values is not None:
            values.append(v["value"])
    return out


if __name__ == "__main__":
    if sys.argv[1:2] == ["memory"]:          # the memory section: benchmarks/online_memory.py
        from online_memory import main as memory
        memory(sys.argv[2:])
    else:
        main(*(int(a) for a in sys.argv[1:3]))
