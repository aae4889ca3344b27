"""Generated Python modules of long chains and deep nesting: generate, import, run.

    .venv/bin/python benchmarks/codegen_large.py            # 10⁵-term chains, 10⁴ levels
    .venv/bin/python benchmarks/codegen_large.py --quick    # a tenth of that

Each row: seconds to check the spec (tbtc), generate the module, compile and import it,
``robustness`` on a 6-sample trace and 6 ``Monitor.update`` calls; the ratio is the
module's robustness time over tbtc's offline evaluator on the same trace (asserted equal).
"""
from __future__ import annotations

import sys
import time

import numpy as np

from tbtc.check import check_text
from tbtc.codegen import generate_python
from tbtc.deep import call_deep
from tbtc.eval.offline import robustness

HEAD = "signal x, y : real\n"
TRACE = {"x": np.array([0.5, 3.0, -1.0, 2.0, 7.0, 0.25]),
         "y": np.array([4.0, 1.0, 6.0, 2.0, 3.0, 5.0])}


def cases(long: int, deep: int) -> dict[str, str]:
    main = HEAD + "tbt main = "
    return {
        f"fallback(x > 0 or … ), {long:,} terms":
            main + "fallback(" + " or ".join(f"x > {i}" for i in range(long)) + ")\n",
        f"x + x + … > 0, {long:,} terms": main + " + ".join("x" for _ in range(long)) + " > 0\n",
        f"F F … x > 0, {deep:,} levels": main + "F " * deep + "x > 0\n",
        f"not not … x > 0, {deep:,} levels": main + "not " * deep + "x > 0\n",
        f"seq(x > 0, seq(…, F x > 1)), {deep:,} levels":
            main + "seq(x > 0, " * deep + "F x > 1" + ")" * deep + "\n",
    }


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main(quick: bool) -> None:
    long, deep = (10_000, 1_000) if quick else (100_000, 10_000)
    print("| spec | check s | generate s | import s | robustness s | 6 updates s "
          "| module / offline |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, text in cases(long, deep).items():
        spec, t_check = _timed(lambda: call_deep(check_text, text))
        src, t_gen = _timed(lambda: generate_python(spec))
        ns: dict = {"__name__": "generated"}
        _, t_imp = _timed(lambda: exec(compile(src, "<generated>", "exec"), ns))  # noqa: S102
        got, t_run = _timed(lambda: ns["robustness"](TRACE))
        mon = ns["Monitor"]()
        _, t_mon = _timed(lambda: [mon.update({k: float(v[m]) for k, v in TRACE.items()})
                                   for m in range(6)])
        want, t_off = _timed(lambda: call_deep(robustness, spec.tree(), TRACE))
        assert got == want == mon.value, (name, got, want, mon.value)
        print(f"| `{name}` | {t_check:.2f} | {t_gen:.2f} | {t_imp:.2f} | {t_run:.3f} | "
              f"{t_mon:.3f} | {t_run / t_off:.2f}× |")


if __name__ == "__main__":
    main("--quick" in sys.argv)
