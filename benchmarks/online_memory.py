"""Memory of monitors on long streams: RSS and tracemalloc, per-sample time.

Run: ``.venv/bin/python benchmarks/online.py memory [N ...] [--peer PATH] [--big]
[--spec TEXT]`` (default N: 1e5 and 1e6 for the float-engine specs, 1e4 and 1e5 for the
numpy-engine ones, whose step is ~100× slower; ``--big`` adds 1e7, resp. 1e6 — minutes;
``--spec``: only the specs whose name contains TEXT).  One-stream monitors, but for the
row of past operators in a batch of :data:`BATCH` streams (the numpy engine of
:mod:`tbtc.online.past`; one stream runs them on floats), whose µs are per step of the batch.

Each (spec, N) runs in a fresh interpreter, three times: twice timed (the faster run: µs per
sample, building the sample dict included, and RSS growth from sample 10⁴ to N, read from
/proc), once under
``tracemalloc`` (the peak of traced memory after the first 10⁴ samples, minus what was
traced then).  ``--peer PATH`` runs the same children with the tbtc of another checkout
(e.g. main, ``git worktree add /tmp/main main``) first in its sys.path, and prints the
ratio of per-sample times: the peer keeps every sample (it has no ``keep_samples``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HEADER = "signal x, y : real\n"
SPECS = {   # name: (spec text or path, float engine?)
    "G[0,10] x > 0": (HEADER + "tbt main = G[0, 10] x > 0", True),
    "F G x > 0.6": (HEADER + "tbt main = F G x > 0.6", True),
    "seq(F[0,5] x > 9, G[0,10] y < 0.99)":
        (HEADER + "tbt main = seq(F[0, 5] x > 9, G[0, 10] y < 0.99)", False),
    "specs/shipdeck.tbt": (str(ROOT / "specs" / "shipdeck.tbt"), False),
    "G (x > 0.5 -> O[0,3] y > 0.5)": (HEADER + "tbt main = G (x > 0.5 -> O[0, 3] y > 0.5)",
                                       True),
    # past leaves that may start later: a ring of open starts (tbtc.online.clipped)
    "fallback(x > .9, G[0,5] (y > .5 -> O[0,3] x > .5))": (
        HEADER + "tbt main = fallback(x > 0.9, G[0, 5] (y > 0.5 -> O[0, 3] x > 0.5))", False),
    "seq(x > .9, G (y > .5 -> O[0,3] x > .5))": (
        HEADER + "tbt main = seq(x > 0.9, G (y > 0.5 -> O[0, 3] x > 0.5))", False),
    "repeat[1,inf](F[0,2] (y > .3 S x > .6))": (
        HEADER + "tbt main = repeat[1, inf](F[0, 2] (y > 0.3 S x > 0.6))", False),
    "batch: G(x>.5 -> (y>.2) S[1,3] O[0,4] x>.9)": (
        HEADER + "tbt main = G (x > 0.5 -> (y > 0.2) S[1, 3] (O[0, 4] x > 0.9))", False),
}
BATCH = 8
WARM = 10_000


def _rss() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _feed(mon, spec, n: int, at_warm) -> None:
    from tbtc.online import Monitor
    names = spec.signal_names
    rng = np.random.default_rng(0)
    ship = None
    if "heading" in names:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from online import shipdeck_samples
        ship = shipdeck_samples(1000)
    k = 0
    while k < n:                # chunks of 1000 samples, built before the warm-up mark
        m = min(1000, n - k)
        if ship is not None:
            rows = [ship[(k + i) % 1000] for i in range(m)]
        elif not isinstance(mon, Monitor):            # a batch: one (BATCH, signals) block a step
            rows = list(rng.random((m, BATCH, len(names))))
        else:
            rows = [dict(zip(names, r)) for r in rng.random((m, len(names))).tolist()]
        if k == WARM:
            at_warm()
        for row in rows:
            mon.update(row)
        k += m


def child(name: str, n: int, traced: bool) -> dict:
    import tbtc
    from tbtc.online import make_monitor
    text, _ = SPECS[name]
    spec = tbtc.load(text) if text.endswith(".tbt") else tbtc.loads(text)
    if name.startswith("batch:"):
        mon = make_monitor(spec, batch=BATCH)
    else:
        mon = None
    try:
        mon = mon or make_monitor(spec, keep_samples=False)
    except TypeError:                        # a peer without the option keeps its samples
        mon = make_monitor(spec)
    out: dict = {"tbtc": tbtc.__file__}
    if traced:
        tracemalloc.start()
        _feed(mon, spec, n, lambda: out.__setitem__("base", tracemalloc.get_traced_memory()[0]))
        out["peak"] = tracemalloc.get_traced_memory()[1] - out.get("base", 0)
        return out
    t0 = time.perf_counter()
    _feed(mon, spec, n, lambda: out.__setitem__("rss0", _rss()))
    out["us"] = (time.perf_counter() - t0) / n * 1e6
    out["rss"], out["growth"] = _rss(), _rss() - out.get("rss0", _rss())
    out["value"] = float(np.min(mon.value))
    return out


def _run(name: str, n: int, traced: bool, path: str | None) -> dict:
    env = dict(os.environ, PYTHONPATH=path or str(ROOT))
    proc = subprocess.run([sys.executable, __file__, "--child", name, str(n), str(int(traced))],
                          capture_output=True, text=True, env=env)
    if proc.returncode:
        raise SystemExit(f"{name} n={n}: {proc.stderr.strip().splitlines()[-1]}")
    return json.loads(proc.stdout)


def main(argv: list[str]) -> None:
    peer = argv[argv.index("--peer") + 1] if "--peer" in argv else None
    big = "--big" in argv
    only = argv[argv.index("--spec") + 1] if "--spec" in argv else ""
    sizes = [int(float(a)) for a in argv if a[0].isdigit() and a not in (peer, only)]
    print(f"memory of monitors (keep_samples=False), fresh process per row; "
          f"growth = RSS at N − RSS at {WARM}, traced = tracemalloc peak after {WARM}:")
    print(f"  {'spec':44s} {'N':>9s} {'RSS MB':>7s} {'growth MB':>9s} {'traced MB':>9s} "
          f"{'µs/sample':>9s}" + ("   peer µs  peer growth MB  peer/ours" if peer else ""))
    repeats = 2                     # the machines are shared: the faster of two timed runs
    for name, (_, fast) in SPECS.items():
        if only not in name:
            continue
        ns = sizes or ([10**5, 10**6] + ([10**7] if big else []) if fast else
                       [10**4, 10**5] + ([10**6] if big else []))
        for n in ns:
            ours = min((_run(name, n, False, None) for _ in range(repeats)),
                       key=lambda r: r["us"])
            traced = _run(name, n, True, None)
            line = (f"  {name:44s} {n:9.0e} {ours['rss'] / 2**20:7.1f} "
                    f"{ours['growth'] / 2**20:9.2f} {traced['peak'] / 2**20:9.2f} "
                    f"{ours['us']:9.2f}")
            if peer:
                theirs = min((_run(name, n, False, peer) for _ in range(repeats)),
                             key=lambda r: r["us"])
                assert theirs["value"] == ours["value"] or theirs["value"] != theirs["value"], \
                    (name, n, theirs["value"], ours["value"])
                line += (f"   {theirs['us']:7.2f}  {theirs['growth'] / 2**20:14.2f}  "
                         f"{theirs['us'] / ours['us']:8.2f}x")
            print(line, flush=True)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        print(json.dumps(child(sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1")))
    else:
        main(sys.argv[1:])
