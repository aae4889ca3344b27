"""Offline robustness: tbtc against RTAMT (STL) and the naive O(|T|·n³) table algorithm (TBT).

Prints ratios first (peer CPU time / tbtc CPU time, measured in the same run),
then absolute CPU times.  Values are asserted equal to the peer's: for STL at
the positions where the formula's windows fit inside the trace (RTAMT cuts
windows at the end of the trace, LANGUAGE.md §6 does not), for TBT exactly.

    .venv/bin/python benchmarks/offline.py            # full run (several minutes)
    .venv/bin/python benchmarks/offline.py --quick    # small sizes only
"""
from __future__ import annotations

import argparse
import math
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tbtc import ir  # noqa: E402
from tbtc.eval import offline, stl  # noqa: E402
from tbtc.semantics import tree_empty as empty  # noqa: E402

INF = math.inf
V = ir.Var


def num(c: float) -> ir.Num:
    return ir.Num(float(c))


def cmp(op: str, a, b) -> ir.Compare:
    return ir.Compare(ir.Cmp(op), a, b)


def sub(a, b):
    return ir.BinOp(ir.ArithOp.SUB, a, b)


def dist(px: float, py: float):
    """sqrt((x − px)^2 + (y − py)^2)."""
    sq = [ir.BinOp(ir.ArithOp.POW, sub(V(s), num(p)), num(2)) for s, p in (("x", px), ("y", py))]
    return ir.Call(ir.Func.SQRT, (ir.BinOp(ir.ArithOp.ADD, *sq),))


def cpu(fn, *args):
    """(result, CPU seconds of one call); fast calls are repeated for at least 0.2 s."""
    runs, t0 = 0, time.process_time()
    while True:
        out = fn(*args)
        runs += 1
        spent = time.process_time() - t0
        if spent >= 0.2 or spent * (runs + 1) / runs > 5:
            return out, spent / runs


# --------------------------------------------------------------------- STL vs RTAMT
X_GT_05 = cmp(">", V("x"), num(0.5))
STL_CASES = [
    ("G[0,10](x > 0.5)", "always[0,10](x > 0.5)", ir.Always(0, 10, X_GT_05), None),
    ("F[0,100] G[0,20] (x > 0 and y < 1)",
     "eventually[0,100](always[0,20]((x > 0) and (y < 1)))",
     ir.Eventually(0, 100, ir.Always(0, 20, ir.And(cmp(">", V("x"), num(0)),
                                                   cmp("<", V("y"), num(1))))), None),
    ("(x > 0) U[0,50] (y > 0.5)", "(x > 0) until[0,50] (y > 0.5)",
     ir.Until(0, 50, cmp(">", V("x"), num(0)), cmp(">", V("y"), num(0.5))), None),
    ("G (F[0,10] x > 0 -> G[0,5] y < 1)",
     "always((eventually[0,10](x > 0)) implies (always[0,5](y < 1)))",
     ir.Always(0, None, ir.Implies(ir.Eventually(0, 10, cmp(">", V("x"), num(0))),
                                   ir.Always(0, 5, cmp("<", V("y"), num(1))))),
     # the outer G reaches the end of the trace, where RTAMT cuts the inner windows;
     # check the operand of G where its windows fit instead
     "(eventually[0,10](x > 0)) implies (always[0,5](y < 1))"),
]


def rtamt_signal(text: str, cols: dict[str, np.ndarray]) -> np.ndarray:
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in (*cols, "out"):
        spec.declare_var(name, "float")
    spec.spec = "out = " + text
    spec.parse()
    n = len(next(iter(cols.values())))
    data = {"time": list(range(n))} | {k: v.tolist() for k, v in cols.items()}
    return np.array([v for _, v in spec.evaluate(data)], dtype=float)


def bench_stl(sizes: list[int]) -> list[tuple]:
    rows = []
    for name, text, phi, check_text in STL_CASES:
        rt_time_prev, n_prev = None, None
        check_phi = phi.arg if check_text else phi
        fit = stl.horizon(check_phi)
        for n in sizes:
            rng = np.random.default_rng(n)
            cols = {"x": rng.normal(size=n), "y": rng.normal(size=n)}
            ours, t_ours = cpu(stl.robustness_signal, phi, cols)
            projected = None if rt_time_prev is None else rt_time_prev * n / n_prev
            if projected is not None and projected > 60:
                rows.append((name, n, None, t_ours, None, f"RTAMT skipped (~{projected:.0f} s)"))
                continue
            theirs, t_rt = cpu(rtamt_signal, check_text or text, cols)
            mine = stl.robustness_signal(check_phi, cols) if check_text else ours
            ok = np.allclose(mine[: n - fit], theirs[: n - fit], rtol=1e-9, atol=1e-12)
            assert ok, f"tbtc and RTAMT disagree on {name} at n={n}"
            rows.append((name, n, t_rt / max(t_ours, 1e-9), t_ours, t_rt, "values equal"))
            rt_time_prev, n_prev = t_rt, n
    return rows


# --------------------------------------------------------------------- TBT specs
def leaf(phi, label=None):
    return ir.Leaf(phi, label=label)


def uas_spec() -> ir.Tree:
    """seq(fallback(A1..A4), F descend), Ak = seq(align_k, G[0,10] hold_k, heading_k)."""
    approaches = []
    for k, (px, py, hk) in enumerate([(-20, 0, 90), (20, 0, 270), (0, -20, 0), (0, 20, 180)]):
        align = cmp("<=", dist(px, py), num(3))
        hold = ir.And(cmp("<=", dist(px / 2, py / 2), num(4)),
                      cmp("<=", ir.Call(ir.Func.ABS, (sub(V("z"), num(10)),)), num(1)))
        heading = cmp("<=", ir.Call(ir.Func.ABS, (sub(V("heading"), num(hk)),)), num(15))
        approaches.append(ir.Sequence((leaf(align), leaf(ir.Always(0, 10, hold)), leaf(heading)),
                                      label=f"approach{k + 1}"))
    descend = ir.Eventually(0, None, ir.And(cmp("<=", V("z"), num(0.2)),
                                            cmp("<=", dist(0, 0), num(1))))
    return ir.Sequence((ir.Fallback(tuple(approaches), label="approach"),
                        leaf(descend, label="descend")))


def uas_trace(n: int) -> dict[str, np.ndarray]:
    """A landing from the west: fly in to (−20, 0), hold near (−10, 0) at z≈10, descend."""
    rng = np.random.default_rng(n)
    t = np.linspace(0.0, 1.0, n)
    x = np.interp(t, [0, 0.3, 0.6, 1], [-40, -20, -10, 0]) + rng.normal(0, 0.3, n)
    y = rng.normal(0, 0.3, n)
    z = np.interp(t, [0, 0.3, 0.7, 1], [15, 10, 10, 0]) + rng.normal(0, 0.1, n)
    heading = 90 + rng.normal(0, 3, n)
    return {"x": x, "y": y, "z": z, "heading": heading}


def grid_specs() -> list[tuple[str, ir.Tree]]:
    def reach(gx, gy):
        d = ir.BinOp(ir.ArithOp.ADD, ir.Call(ir.Func.ABS, (sub(V("x"), num(gx)),)),
                     ir.Call(ir.Func.ABS, (sub(V("y"), num(gy)),)))
        return leaf(ir.Eventually(0, None, ir.Always(0, None, cmp("<=", d, num(0.5)))))

    avoid = leaf(ir.Always(0, None, ir.Not(ir.And(
        cmp("<=", ir.Call(ir.Func.ABS, (sub(V("x"), num(5)),)), num(1)),
        cmp("<=", ir.Call(ir.Func.ABS, (sub(V("y"), num(5)),)), num(1))))))
    return [("par[2](F G reach, G avoid)", ir.Parallel(2, (reach(9, 9), avoid))),
            ("par[3](F G reach1, F G reach2, G avoid)",
             ir.Parallel(3, (reach(9, 9), reach(9, 1), avoid)))]


def grid_trace(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(n)
    t = np.linspace(0, 1, n)
    x = np.round(np.interp(t, [0, 0.5, 1], [0, 9, 9]) + rng.normal(0, 0.2, n), 1)
    y = np.round(np.interp(t, [0, 0.5, 1], [0, 1, 9]) + rng.normal(0, 0.2, n), 1)
    return {"x": x, "y": y}


# --------------------------------------------------------------------- the naive baseline
def naive_table(node: ir.Tree, sig: stl.Signals) -> np.ndarray:
    """M[b1, b2] = ρ(node, [b1, b2 − 1]) for every b1 ≤ b2, the TBT tool's way.

    A full table per node; a seq entry scans its O(n) split points (vectorized
    over the segment's end), so a seq costs O(n³) and the tree O(|T|·n³).
    """
    n = sig.n
    match node:
        case ir.Leaf(formula=phi):
            M = np.full((n + 1, n + 1), -INF)
            for b2 in range(1, n + 1):
                M[:b2, b2] = stl.suffix_robustness(phi, sig, b2 - 1)
        case ir.Sequence(children=kids):
            M = naive_table(kids[-1], sig)
            for child in reversed(kids[:-1]):
                M = _naive_seq(naive_table(child, sig), M, n)
            return M
        case ir.Fallback(children=kids):
            best = np.maximum.reduce([naive_table(c, sig) for c in kids])
            np.fill_diagonal(best, -INF)
            M = np.maximum.accumulate(best[::-1], axis=0)[::-1]
        case ir.Parallel(m=m, children=kids):
            M = -np.sort(-np.stack([naive_table(c, sig) for c in kids]), axis=0)[m - 1]
        case ir.Timeout(t=t, child=child):
            C = naive_table(child, sig)
            b = np.arange(n + 1)
            M = C[b[:, None], np.minimum(b[None, :], b[:, None] + t)]
        case _:
            raise NotImplementedError(type(node).__name__)
    np.fill_diagonal(M, empty(node))
    return M


def _naive_seq(A: np.ndarray, B: np.ndarray, n: int) -> np.ndarray:
    """seq[b1, b3] = max_{b1 < b2 ≤ b3} min(A[b1, b2], B[b2, b3]): O(n) per entry."""
    M = np.full((n + 1, n + 1), -INF)
    upper = np.triu(np.ones((n + 1, n + 1), dtype=bool))          # b2 ≤ b3
    for b1 in range(n):
        cand = np.minimum(A[b1, b1 + 1:, None], np.where(upper[b1 + 1:], B[b1 + 1:], -INF))
        M[b1] = cand.max(axis=0)
    return M


def naive_robustness(tree: ir.Tree, cols) -> float:
    sig = stl.Signals(cols, len(next(iter(cols.values()))))
    return float(naive_table(tree, sig)[0, sig.n])


def tbtc_robustness(tree: ir.Tree, cols) -> float:
    return offline.robustness(tree, cols)


def bench_tbt(sizes: list[int], large: list[int]) -> tuple[list[tuple], list[tuple]]:
    specs = [("UAS landing seq(fallback(A1..A4), F descend)", uas_spec(), uas_trace)]
    specs += [(name, tree, grid_trace) for name, tree in grid_specs()]
    rows, big = [], []
    for name, tree, make in specs:
        prev = None
        for n in sizes:
            cols = make(n)
            ours, t_ours = cpu(tbtc_robustness, tree, cols)
            projected = None if prev is None else prev[1] * (n / prev[0]) ** 3
            if projected is not None and projected > 120:
                rows.append((name, n, None, t_ours, None, f"baseline skipped (~{projected:.0f} s)"))
                continue
            theirs, t_naive = cpu(naive_robustness, tree, cols)
            assert ours == theirs or math.isclose(ours, theirs, rel_tol=1e-9), (name, n)
            rows.append((name, n, t_naive / max(t_ours, 1e-9), t_ours, t_naive,
                         f"ρ = {ours:.4g} (equal)"))
            prev = (n, t_naive)
        for n in large:
            cols = make(n)
            tracemalloc.start()
            value, t_ours = cpu(tbtc_robustness, tree, cols)
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            segs, t_seg = cpu(lambda: offline.evaluate(tree, cols, segments=True))
            big.append((name, n, t_ours, peak / 2**20, t_seg, value))
    return rows, big


# --------------------------------------------------------------------- timeouts on long traces
def timeout_specs() -> list[tuple[str, ir.Tree]]:
    x = V("x")
    gt = lambda c: leaf(cmp(">", x, num(c)))          # noqa: E731
    lt = lambda c: leaf(cmp("<", x, num(c)))          # noqa: E731
    return [("fallback(x > 2, timeout[3](x > 0))", ir.Fallback((gt(2), ir.Timeout(3, gt(0))))),
            ("fallback(x > 2, timeout[5](seq(x > 0, x < 1)))",
             ir.Fallback((gt(2), ir.Timeout(5, ir.Sequence((gt(0), lt(1))))))),
            ("seq(x > −1, par[2](timeout[4](x > 0), timeout[6](x < 2), x < 3))",
             ir.Sequence((gt(-1), ir.Parallel(2, (ir.Timeout(4, gt(0)), ir.Timeout(6, lt(2)),
                                                  lt(3))))))]


def bench_timeout(sizes: list[int]) -> list[tuple]:
    """ρ + segmentation per sample; a timeout[t] costs O(n·t), so the ratio stays near 1."""
    rows = []
    for name, tree in timeout_specs():
        first = None
        for n in sizes:
            cols = {"x": np.sin(np.arange(n) / 50.0) * 3}
            res, t = cpu(lambda: offline.evaluate(tree, cols, segments=True))
            per = t / n
            first = first or per
            rows.append((name, n, t, per * 1e6, per / first, res.robustness))
    return rows


# --------------------------------------------------------------------- output
def fmt(v, spec=".3f"):
    return "—" if v is None else format(v, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    args = ap.parse_args()
    stl_sizes = [1000, 10000] if args.quick else [1000, 10000, 100000, 1000000]
    tbt_sizes = [100, 250] if args.quick else [250, 500, 1000, 2000]
    tbt_large = [2000] if args.quick else [10000, 100000]
    timeout_sizes = [1000, 10000] if args.quick else [1000, 10000, 100000]

    print("## STL: tbtc robustness signal vs RTAMT offline discrete-time (CPU time)\n")
    print("| formula | n | RTAMT / tbtc | tbtc s | RTAMT s | check |")
    print("|---|---:|---:|---:|---:|---|")
    for name, n, ratio, t_ours, t_rt, note in bench_stl(stl_sizes):
        print(f"| `{name}` | {n:.0e} | {fmt(ratio, '.0f')}× | {fmt(t_ours, '.4f')} | "
              f"{fmt(t_rt, '.2f')} | {note} |", flush=True)

    rows, big = bench_tbt(tbt_sizes, tbt_large)
    print("\n## TBT: tbtc vs the naive O(|T|·n³) table algorithm (CPU time)\n")
    print("| spec | n | naive / tbtc | tbtc s | naive s | check |")
    print("|---|---:|---:|---:|---:|---|")
    for name, n, ratio, t_ours, t_naive, note in rows:
        print(f"| {name} | {n} | {fmt(ratio, '.0f')}× | {fmt(t_ours, '.4f')} | "
              f"{fmt(t_naive, '.2f')} | {note} |")
    print("\n## TBT: tbtc alone on long traces\n")
    print("| spec | n | ρ s | peak traced MiB | ρ + segmentation s | ρ |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, t_ours, peak, t_seg, value in big:
        print(f"| {name} | {n:.0e} | {t_ours:.3f} | {peak:.1f} | {t_seg:.3f} | {value:.4g} |")
    print("\n## TBT: timeouts on long traces (ρ + segmentation, CPU time)\n")
    print("| spec | n | s | µs / sample | per-sample cost / at the first n | ρ |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, t, per, ratio, value in bench_timeout(timeout_sizes):
        print(f"| `{name}` | {n:.0e} | {t:.4f} | {per:.2f} | {ratio:.2f} | {value:.4g} |")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nprocess max RSS: {rss:.0f} MiB")


if __name__ == "__main__":
    main()
