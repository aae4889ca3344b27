"""The README's main command (for now): check and format the bundled specs, score recorded
trajectories with their witness segmentation, repair one and monitor the repair online.

Run it with ``./run demo``.  Each step prints the ``tbtc`` command it stands for.
"""
from __future__ import annotations

import shlex
import sys
import tempfile
from pathlib import Path

from tbtc.cli import main as tbtc

ROOT = Path(__file__).resolve().parents[1]


def step(title: str, *argv: str) -> int:
    print(f"\n== {title}\n$ tbtc {' '.join(shlex.quote(a) for a in argv)}", flush=True)
    code = tbtc(list(argv))
    sys.stdout.flush()
    print(f"(exit {code})")
    return code


def main() -> int:
    specs = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "specs").rglob("*.tbt"))
    failures = 0
    failures += step("check every bundled spec", "check", *specs) != 0
    failures += step("every spec is in canonical form", "fmt", "--check", *specs) != 0
    grid = "specs/gridworld.tbt"
    for trace, expect in (("examples/traces/gridworld_demo.csv", 0),
                          ("examples/traces/gridworld_bad.csv", 0)):
        failures += step(f"score {Path(trace).name} against the grid-world spec",
                         "eval", grid, trace, "--segments") != expect
    failures += step("a ship-deck landing: which approach, where each phase starts and ends",
                     "eval", "specs/shipdeck.tbt", "examples/traces/shipdeck_demo.csv",
                     "--segments") != 0
    failures += step("the same as JSON, for scripts", "eval", grid,
                     "examples/traces/gridworld_bad.csv", "--json") != 0
    out = Path(tempfile.mkdtemp(prefix="tbtc-demo-")) / "repaired.csv"
    failures += step("repair a demonstration that walks through an obstacle (grid MILP)",
                     "repair", grid, "examples/traces/gridworld_obstacle.csv",
                     "--model", "grid:examples/maps/grid10.txt", "--out", str(out)) != 0
    failures += step("the repaired trace satisfies the spec (--check: exit 3 if not)", "eval",
                     grid, str(out), "--segments", "--check") != 0
    failures += step("watch it online, one sample at a time", "monitor", grid, str(out),
                     "--verdict") != 0
    print(f"\nsummary: {len(specs)} specs checked and formatted; 3 trajectories scored, "
          f"one repaired and monitored; "
          f"{'all steps ok' if not failures else f'{failures} step(s) failed'}")
    return 1 if failures else 0


if __name__ == "__main__":
    import os

    os.chdir(ROOT)
    sys.exit(main())
