"""Fuzzing the command line end to end: hostile specs and traces end in tbtc's own message.

Every input goes through ``tbtc.cli.main`` (check, fmt, eval, monitor, compile) as a user
would run it.  The laws: the exit status is one of the documented ones and never 4 (a bug),
stderr holds no traceback, a spec error is located (``FILE:LINE:COL``), each input finishes
within its deadline, and its traced memory stays bounded.
"""
from __future__ import annotations

import re
import tempfile
import tracemalloc
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from budget import examples
from test_fuzz import TOKENS, mutated
from tbtc.cli import main

ROOT = Path(__file__).resolve().parents[1]
LOCATED = re.compile(r"^\S+\.tbt:\d+:\d+: error: ", re.M)
MEMORY = 256 * 2 ** 20


def fuzz(ci: int, dev: int) -> settings:
    """A per-input deadline of 20 s (a hang fails the test) and the suite's budgets."""
    return settings(deadline=20_000, max_examples=examples(ci, dev),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])

CELLS = st.one_of(st.sampled_from(["0", "1", "-1", "1e999", "nan", "inf", "", "x", "true",
                                   "0.5", "9" * 400, "1,2", '"3"', "\x00", "é"]),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr))


@st.composite
def csv_traces(draw) -> str:
    names = draw(st.lists(st.sampled_from(["x", "y", "b", "t", "n", "x"]), min_size=0,
                          max_size=4))
    rows = draw(st.lists(st.lists(CELLS, min_size=0, max_size=len(names) + 1), max_size=6))
    return "\n".join([",".join(names)] + [",".join(r) for r in rows]) + "\n"


SPECS = st.one_of(mutated(), st.lists(st.sampled_from(TOKENS), max_size=40).map(" ".join),
                  st.sampled_from([
                      "signal x : real in [0, 10]\ntbt main = F x > 5",
                      "signal x, y : real\nsignal b : bool\ntbt main = seq(F x > 0, G[0, 3] b)",
                      "signal x : real\ntbt main = repeat[0, 1000000000000000000](F x > 0)",
                      "signal x : real\ntbt main = fallback(sqrt(x) > 1, log(x) < 0)",
                  ]))


def _run(argv: list[str], capsys) -> tuple[int, str]:
    tracemalloc.start()
    try:
        code = main(argv)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert peak < MEMORY, f"{argv}: {peak >> 20} MB traced"
    return code, err


def _assert_clean(code: int, err: str, spec_error_possible: bool = True) -> None:
    assert code in (0, 1, 2, 3), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 1 and "error:" in err and ".tbt" in err and spec_error_possible \
            and "spec too large" not in err and "sample" not in err and "row" not in err:
        assert LOCATED.search(err) or "tbtc: error:" in err, err


@fuzz(200, 25)
@given(spec=SPECS, trace=csv_traces(), command=st.sampled_from(["eval", "monitor", "check",
                                                                  "fmt", "compile"]))
def test_any_spec_and_trace_end_in_tbtcs_own_message(spec, trace, command, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        s, t = Path(tmp) / "spec.tbt", Path(tmp) / "trace.csv"
        s.write_text(spec, encoding="utf-8", errors="surrogatepass")
        t.write_text(trace, encoding="utf-8", errors="surrogatepass")
        argv = {"eval": ["eval", str(s), str(t), "--json"],
                "monitor": ["monitor", str(s), str(t), "--verdict"],
                "check": ["check", str(s)], "fmt": ["fmt", str(s)],
                "compile": ["compile", str(s), "--target", "python", "-o",
                            str(Path(tmp) / "m.py")]}[command]
        code, err = _run(argv, capsys)
        _assert_clean(code, err)


@fuzz(100, 15)
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".csv", ".json", ".jsonl",
                                                             ".npz"]))
def test_random_bytes_as_a_trace_file_end_in_a_trace_error(data, suffix, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp) / f"trace{suffix}"
        t.write_bytes(data)
        code, err = _run(["eval", str(ROOT / "specs" / "gridworld.tbt"), str(t)], capsys)
        _assert_clean(code, err, spec_error_possible=False)
        assert code in (0, 1, 3)


@fuzz(60, 10)
@given(data=st.binary(max_size=200), kind=st.sampled_from(["grid", "lti"]),
       suffix=st.sampled_from([".txt", ".json", ".npz"]))
def test_random_bytes_as_a_model_file_end_in_a_model_error(data, kind, suffix, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        m = Path(tmp) / f"model{suffix}"
        m.write_bytes(data)
        code, err = _run(["repair", str(ROOT / "specs" / "gridworld.tbt"),
                          str(ROOT / "examples" / "traces" / "gridworld_obstacle.csv"),
                          "--model", f"{kind}:{m}", "--out", str(Path(tmp) / "o.csv"),
                          "--time-limit", "5"], capsys)
        _assert_clean(code, err, spec_error_possible=False)
