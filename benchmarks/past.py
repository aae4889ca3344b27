"""Past-time operators offline (LANGUAGE.md §11): tbtc against RTAMT's discrete-time offline
monitor, and the robustness signal against n separate evaluations.

Prints ratios first (peer CPU time / tbtc CPU time, measured in the same run), then
absolute times.  The signals are asserted equal to RTAMT's at every position (the
formulas have no Y, where the two differ at position 0).

    .venv/bin/python benchmarks/past.py            # n up to 10^5
    .venv/bin/python benchmarks/past.py --quick    # small sizes only
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tbtc  # noqa: E402
from tbtc.eval import offline, stl  # noqa: E402

FORMULAS = [  # (tbtc, RTAMT)
    ("G (x > 0.5 -> O[0, 10] y > 0.5)", "always((x > 0.5) implies (once[0,10](y > 0.5)))"),
    ("H[0, 50] x < 2", "historically[0,50](x < 2)"),
    ("(x > 0) S[0, 50] (y > 0.5)", "(x > 0) since[0,50] (y > 0.5)"),
]


def cpu(fn) -> tuple[float, object]:
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def rtamt_signal(text: str, cols: dict[str, np.ndarray]):
    import rtamt
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in (*cols, "out"):
        spec.declare_var(name, "float")
    spec.spec = "out = " + text
    spec.parse()
    data = {"time": list(range(len(cols["x"])))} | {k: v.tolist() for k, v in cols.items()}
    return lambda: np.array([v for _, v in spec.evaluate(data)], dtype=float)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    sizes = [1_000, 10_000] if ap.parse_args().quick else [1_000, 10_000, 100_000]
    rng = np.random.default_rng(0)
    try:
        import rtamt  # noqa: F401
        have_rtamt = True
    except ImportError:
        have_rtamt = False
        print("rtamt is not installed: RTAMT columns skipped")
    rows = []
    for text, theirs in FORMULAS:
        phi = tbtc.loads(f"signal x, y : real\ntbt main = {text}").tree().formula
        for n in sizes:
            cols = {"x": np.round(rng.normal(size=n), 1), "y": np.round(rng.normal(size=n), 1)}
            ours_t, ours = cpu(lambda: stl.position_signal(phi, cols))
            peer_t = float("nan")
            if have_rtamt:
                peer_t, peer = cpu(rtamt_signal(theirs, cols))
                assert np.array_equal(ours, peer), text
            rows.append((text, n, peer_t / ours_t, ours_t, peer_t))
    print("signal at every position: RTAMT / tbtc CPU time")
    for text, n, ratio, ours_t, peer_t in rows:
        print(f"  {text:36s} n={n:>7,}  {ratio:8.1f}x   tbtc {ours_t * 1e3:8.2f} ms   "
              f"RTAMT {peer_t * 1e3:9.1f} ms")
    spec = tbtc.loads("signal x, y : real\n"
                      "tbt main = seq(F[0, 5] x > 0.5, fallback(O[0, 3] y > 1, G x < 2))")
    tree = spec.tree()
    print("robustness signal of a tree: n evaluations / one backward product")
    for n in [200, 800]:
        cols = {"x": np.round(rng.normal(size=n), 1), "y": np.round(rng.normal(size=n), 1)}
        one_t, sig = cpu(lambda: offline.robustness_signal(tree, cols))
        each_t, each = cpu(lambda: [offline.robustness(
            tree, {k: v[i:] for k, v in cols.items()}) for i in range(n)])
        assert np.allclose(sig, each)
        print(f"  n={n:>5}  {each_t / one_t:8.1f}x   one pass {one_t * 1e3:8.1f} ms   "
              f"n passes {each_t * 1e3:9.1f} ms")


if __name__ == "__main__":
    main()
