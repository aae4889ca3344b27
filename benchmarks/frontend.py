"""Front end: `tbtc check` and `tbtc fmt` on long chains, and how their cost scales.

For each shape and size n it prints the CPU time (``time.process_time``, the deep
thread included) of ``check_file`` (parse, elaborate, passes) or of
``format_module(parse(...))``, the cost per term, and the ratio of that cost to the
smallest size's: ~1 at every size means linear scaling.

    .venv/bin/python benchmarks/frontend.py            # n = 10³, 10⁴, 10⁵ (~1 minute)
    .venv/bin/python benchmarks/frontend.py --quick    # n = 10³, 10⁴
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tbtc.check import check_file  # noqa: E402
from tbtc.deep import call_deep  # noqa: E402
from tbtc.syntax.parser import parse  # noqa: E402
from tbtc.syntax.printer import format_module  # noqa: E402

HEAD = "signal x : real\n"


def or_chain(n: int) -> str:
    return HEAD + "tbt main = fallback(" + " or ".join(f"x > {i}" for i in range(n)) + ")\n"


def and_chain(n: int) -> str:
    return HEAD + "tbt main = fallback(" + " and ".join(f"x + {i} > 0" for i in range(n)) + ")\n"


def plus_chain(n: int) -> str:
    return HEAD + "tbt main = fallback(" + " + ".join("x" for _ in range(n)) + " > 0)\n"


def let_chain(n: int) -> str:
    lets = [f"let f{i} = f{i - 1} and x > {i}" for i in range(1, n)]
    return HEAD + "let f0 = x > 0\n" + "\n".join(lets) + f"\ntbt main = fallback(f{n - 1})\n"


def nested_seq(n: int) -> str:
    """seq(seq(...seq(x > 0, x > 1)..., x > n-1), x > n): n levels on one line."""
    return HEAD + "tbt main = " + "seq(" * n + "x > 0" + \
        "".join(f", x > {i + 1})" for i in range(n)) + "\n"


def _check(text: str, folder: Path) -> Callable[[], object]:
    path = folder / "spec.tbt"
    path.write_text(text, encoding="utf-8")
    return lambda: check_file(str(path))


def _fmt(text: str, folder: Path) -> Callable[[], object]:
    return lambda: format_module(parse(text, "spec.tbt"))


CASES = [("check", "x > i or ... (10⁵: issue #11)", or_chain, _check),
         ("check", "x + i > 0 and ...", and_chain, _check),
         ("check", "x + x + ... > 0", plus_chain, _check),
         ("check", "let f_i = f_(i-1) and x > i", let_chain, _check),
         ("fmt", "nested seq(seq(...), x > i)", nested_seq, _fmt)]


def cpu(fn: Callable[[], object]) -> float:
    start = time.process_time()
    call_deep(fn)
    return time.process_time() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="sizes 10³ and 10⁴ only")
    sizes = [1_000, 10_000] if ap.parse_args().quick else [1_000, 10_000, 100_000]
    print(f"{'command':7} {'shape':32} {'n':>8} {'CPU s':>8} {'µs/term':>8} {'vs 10³':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for command, label, make, runner in CASES:
            base = None
            for n in sizes:
                seconds = cpu(runner(make(n), Path(tmp)))
                per = seconds / n * 1e6
                base = base or per
                print(f"{command:7} {label:32} {n:>8,} {seconds:>8.2f} {per:>8.1f} "
                      f"{per / base:>6.2f}×", flush=True)


if __name__ == "__main__":
    main()
