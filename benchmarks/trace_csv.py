"""Reading CSV traces: time and peak memory of ``load_trace`` against numpy's parser alone.

Run: ``.venv/bin/python benchmarks/trace_csv.py [--quick] [--peer PATH]``

Each file is read in a fresh interpreter, with tbtc imported (the CPU time of the read, and
the peak RSS of the process from ``os.wait4``): by ``tbtc.trace.load_trace`` and, as the peer, by ``np.loadtxt`` of the whole file into one
float64 array (the C parser with no checks: the floor of any reader).  The files: a clean
10⁶-row ``t,x,b`` trace, and 10⁷ − 1 rows with a bad cell in the last one (``--quick``:
10⁶ − 1), which must be an error naming that row.  ``--peer PATH`` also reads each file
with the tbtc of another checkout (e.g. main) first on ``sys.path``, and prints its ratios.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LOAD = """
import sys, time
from tbtc import ir
from tbtc.errors import TraceError
from tbtc.trace import load_trace
sigs = [ir.SignalDecl("x", ir.SigType.REAL, -10.0, 10.0)]
start = time.process_time()
try:
    out = load_trace(sys.argv[1], sigs).length
except TraceError as err:
    out = err.row
print(time.process_time() - start, out)
"""
PEER = """
import sys, time, numpy as np
import tbtc.trace
start = time.process_time()
try:
    out = len(np.loadtxt(sys.argv[1], delimiter=",", skiprows=1, comments=None, ndmin=2))
except ValueError:
    out = "error"
print(time.process_time() - start, out)
"""


def write_files(folder: Path, quick: bool) -> dict[str, tuple[Path, str]]:
    """name: (path, what the reader prints: the length, or the row of the error)."""
    rng = np.random.default_rng(0)
    n = 1_000_000
    clean = folder / "clean.csv"
    data = np.column_stack([np.arange(n) * 0.01, rng.uniform(-5, 5, n), rng.integers(0, 2, n)])
    with open(clean, "w") as f:
        f.write("t,x,b\n")
        np.savetxt(f, data, delimiter=",", fmt=["%.2f", "%.6f", "%d"])
    rows = (10 ** 6 if quick else 10 ** 7) - 1
    bad = folder / "bad_last.csv"
    with open(bad, "w") as f:
        f.write("x\n" + "1\n" * (rows - 1) + "abc\n")
    return {f"clean, {n:.0e} rows x 3": (clean, str(n)),
            f"bad last cell, {rows + 1:.0e} rows": (bad, str(rows + 1))}


def measure(code: str, path: Path, root: Path | None) -> tuple[float, int, str]:
    """CPU seconds of the read, peak RSS of the process in bytes (the interpreter, numpy and
    tbtc imported included) and what ``code`` prints of its result."""
    env = dict(os.environ, PYTHONPATH=str(root or ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE,
                            env=env, text=True, cwd=path.parent)     # not a checkout
    out = proc.stdout.read().strip()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode == 0, (code, path)
    seconds, result = out.split()
    return float(seconds), usage.ru_maxrss * 1024, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--peer", type=Path, help="another checkout, read with its tbtc too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        files = write_files(Path(d), args.quick)
        print(f"{'file':32} {'reader':14} {'CPU s':>7} {'peak MiB':>9} "
              f"{'time/numpy':>11} {'memory/numpy':>13}")
        for name, (path, want) in files.items():
            peer_s, peer_m, _ = measure(PEER, path, None)
            readers = [("tbtc", None)] + ([("peer tbtc", args.peer)] if args.peer else [])
            print(f"{name:32} {'np.loadtxt':14} {peer_s:7.2f} {peer_m / 2**20:9.0f}")
            for label, root in readers:
                s, m, out = measure(LOAD, path, root)
                assert out == want, (label, name, out, want)
                print(f"{'':32} {label:14} {s:7.2f} {m / 2**20:9.0f} {s / peer_s:10.2f}x "
                      f"{m / peer_m:12.2f}x")


if __name__ == "__main__":
    main()
