"""Long, deep and exponentially shared specs: every layer finishes, in bounded time and memory.

The law of each case: the command finishes within its deadline under a 3 GiB address
space, with exit 0 or a ``spec too large`` message and never a traceback; where it
evaluates, the value equals the same spec's value computed another way (the reference
evaluator, the monitor on every prefix, a closed form).
"""
from __future__ import annotations

import gc
import json
import math
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from budget import IN_CI
from tbtc import ir
from tbtc.check import check_text
from tbtc.deep import call_deep
from tbtc.eval.offline import robustness
from tbtc.eval.reference import robustness as reference
from tbtc.online import make_monitor

LONG = 100_000 if IN_CI else 5_000       # terms of a chain
DEEP = 10_000 if IN_CI else 2_000        # levels of nesting
ROOT = Path(__file__).resolve().parents[1]
HEAD = "signal x, y : real\n"


def chain(op: str, n: int) -> str:
    if op == "+":
        return HEAD + "tbt main = " + " + ".join("x" for _ in range(n)) + " > 0\n"
    return HEAD + "tbt main = " + f" {op} ".join(f"x > {i % 7}" for i in range(n)) + "\n"


def nest(prefix: str, n: int, suffix: str = "") -> str:
    return HEAD + "tbt main = " + prefix * n + "x > 0" + suffix * n + "\n"


def doubling_lets(n: int) -> str:
    return HEAD + "let a0 = x > 0\n" + "".join(
        f"let a{i} = a{i - 1} and a{i - 1}\n" for i in range(1, n)) + f"tbt main = a{n - 1}\n"


def doubling_macros(n: int) -> str:
    return HEAD + "let m0(a) = x > a\n" + "".join(
        f"let m{i}(a) = m{i - 1}(a) and m{i - 1}(a + 1)\n" for i in range(1, n)) + \
        f"tbt main = m{n - 1}(0)\n"


def doubling_exprs(n: int) -> str:
    return HEAD + "let e0 = x\n" + "".join(
        f"let e{i} = e{i - 1} + e{i - 1}\n" for i in range(1, n)) + f"tbt main = e{n - 1} > 0\n"


def doubling_trees(n: int) -> str:
    return HEAD + "tbt t0 = x > 0\n" + "".join(
        f"tbt t{i} = seq(t{i - 1}, t{i - 1})\n" for i in range(1, n))


def chained_lets(n: int) -> str:
    return HEAD + "let a0 = x > 0\n" + "".join(
        f"let a{i} = a{i - 1} and y > {i % 5}\n" for i in range(1, n)) + f"tbt main = a{n - 1}\n"


TRACE = {"x": np.array([0.5, 3.0, -1.0, 2.0, 7.0, 0.25]),
         "y": np.array([4.0, 1.0, 6.0, 2.0, 3.0, 5.0])}

SPECS = {
    "and-chain": lambda: chain("and", LONG), "or-chain": lambda: chain("or", LONG),
    "plus-chain": lambda: chain("+", LONG), "until-chain": lambda: chain("U", LONG // 5),
    "not-nest": lambda: nest("not ", DEEP), "F-nest": lambda: nest("F ", DEEP),
    "G-nest": lambda: nest("G ", DEEP), "X-nest": lambda: nest("X ", DEEP),
    "paren-nest": lambda: nest("(", DEEP, ")"),
    "seq-nest": lambda: HEAD + "tbt main = " + "seq(x > 0, " * (DEEP // 4) + "x > 1" +
    ")" * (DEEP // 4) + "\n",
    "chained-lets": lambda: chained_lets(DEEP),
    "doubling-lets": lambda: doubling_lets(40), "doubling-macros": lambda: doubling_macros(30),
    "doubling-exprs": lambda: doubling_exprs(40),
}


# 2^39 x: the generated module would hold the NaN message of `e39 > 0` written out in full
NAN_MESSAGE_TOO_LONG = {"doubling-exprs"}


def _limited() -> None:
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = 3 << 30 if hard == resource.RLIM_INFINITY else min(3 << 30, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))


def _cli(args: list[str], deadline: float) -> subprocess.CompletedProcess:
    code = "import sys; from tbtc.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=deadline, preexec_fn=_limited, cwd=ROOT,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})


def _finishes_cleanly(res: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in res.stderr, res.stderr[-2000:]
    assert res.returncode == 0 or "spec too large" in res.stderr, res.stderr[-2000:]


@pytest.mark.parametrize("name", sorted(SPECS))
def test_every_command_finishes_on_a_large_spec(name, tmp_path):
    """Each command in its own process; fmt's text checks to the same IR, and eval, the
    monitor's last row and the generated module give the reference's value."""
    text = SPECS[name]()
    spec = tmp_path / "big.tbt"
    spec.write_text(text)
    trace = tmp_path / "t.csv"
    trace.write_text("x,y\n" + "".join(f"{a},{b}\n" for a, b in zip(TRACE["x"], TRACE["y"])))
    out = tmp_path / "m.py"
    deadline = 240 if IN_CI else 60
    runs = {cmd: _cli([cmd, *flags, str(spec), *more], deadline) for cmd, flags, more in
            (("check", [], []), ("fmt", [], []), ("eval", ["--json"], [str(trace)]),
             ("monitor", [], [str(trace)]))}
    for res in runs.values():
        _finishes_cleanly(res)
    for target, path in (("json", tmp_path / "ir.json"), ("python", out)):
        res = _cli(["compile", str(spec), "--target", target, "-o", str(path)], deadline)
        if name in NAN_MESSAGE_TOO_LONG and target == "python":
            assert res.returncode == 1 and "spec too large: the python target writes the NaN " \
                "message" in res.stderr, res.stderr[-2000:]
            out = None
            break
        assert res.returncode == 0, res.stderr[-2000:]     # the generators nest no deeper
    checked = check_text(text)
    if runs["fmt"].returncode == 0:
        assert check_text(runs["fmt"].stdout) == checked    # format, then check: the same IR
    want = call_deep(reference, checked.tree(), TRACE)
    if runs["eval"].returncode == 0:
        value = json.loads(runs["eval"].stdout)["robustness"]     # ±inf as a string
        assert float(value) == pytest.approx(want, nan_ok=True)
    if runs["monitor"].returncode == 0:
        last = runs["monitor"].stdout.strip().splitlines()[-1]
        assert float(last.split(",")[1]) == pytest.approx(want, nan_ok=True)
    if out is not None:
        ns: dict = {"__name__": "generated"}
        exec(compile(out.read_text(encoding="utf-8"), str(out), "exec"), ns)  # noqa: S102
        assert ns["robustness"](TRACE) == pytest.approx(want, nan_ok=True)


@pytest.mark.parametrize("name", sorted(SPECS))
def test_fast_equals_reference_and_monitor_on_every_prefix(name):
    """The reference on every prefix; the monitor on every one of them, the fast evaluator
    on the whole trace (its prefixes are hypothesis's, on small specs: test_offline)."""
    spec = check_text(SPECS[name]())
    tree = spec.tree()
    want = [call_deep(reference, tree, {k: v[:m] for k, v in TRACE.items()}) for m in
            range(1, 7)]
    mon = make_monitor(spec)
    online = [mon.update({k: float(v[m]) for k, v in TRACE.items()}) for m in range(6)]
    assert robustness(tree, TRACE) == pytest.approx(want[-1], nan_ok=True)
    assert online == pytest.approx(want, nan_ok=True)


def test_a_doubling_formula_is_one_node_per_line():
    tree = check_text(doubling_lets(60)).tree()
    phi = tree.formula
    assert phi.left is phi.right                    # shared, not copied
    assert robustness(tree, TRACE) == 0.5           # min over copies of x > 0 at 0
    assert tree.depth == 62 and phi.depth == 61


def test_doubling_expressions_have_the_closed_form():
    spec = check_text(doubling_exprs(60))
    # e59 = 2^59 x exactly in floating point
    assert robustness(spec.tree(), TRACE) == 2.0 ** 59 * 0.5


def test_a_tree_that_expands_past_the_limit_is_too_large(tmp_path):
    spec = tmp_path / "trees.tbt"
    spec.write_text(doubling_trees(24))
    res = _cli(["check", str(spec)], 60)
    assert res.returncode == 1
    assert "spec too large: tree `t16` has 131,071 nodes when expanded" in res.stderr
    assert "trees.tbt:18:5" in res.stderr          # the place of the tbt that crossed it
    assert res.stderr.count("error:") == 1         # later trees that use it stay silent


def test_nesting_past_the_limit_is_too_large_within_seconds(tmp_path):
    spec = tmp_path / "deep.tbt"
    spec.write_text(HEAD + "tbt main = " + "!" * 250_000 + "x > 0\n")
    res = _cli(["check", str(spec)], 120)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "spec too large: this statement nests 250,00" in res.stderr


def test_macros_past_the_node_budget_are_too_large(tmp_path):
    spec = tmp_path / "wide.tbt"
    # m_i(a) needs m_{i-1} at a and a + 1: i² distinct expansions, each a little body
    spec.write_text(doubling_macros(1000))
    res = _cli(["check", str(spec)], 120)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "spec too large: checking it builds more than 1,000,000 nodes" in res.stderr


def test_a_huge_repeat_bound_monitors_in_constant_memory(tmp_path):
    spec = check_text(HEAD + "tbt main = repeat[0, 1e18](F x > 0)\n")
    mon = make_monitor(spec)
    values = [mon.update({"x": float(v), "y": 0.0}) for v in TRACE["x"]]
    want = [reference(spec.tree(), {"x": TRACE["x"][:m], "y": TRACE["y"][:m]})
            for m in range(1, 7)]
    assert values == want
    path = tmp_path / "r.tbt"
    path.write_text(HEAD + "tbt main = repeat[0, 1e18](F x > 0)\n")
    trace = tmp_path / "t.csv"
    trace.write_text("x,y\n1,2\n-1,3\n")
    _finishes_cleanly(_cli(["monitor", str(path), str(trace)], 60))


def test_a_deep_monitor_runs_its_updates_on_the_deep_thread_only_when_deep():
    shallow = make_monitor(check_text(nest("not ", 3)))
    assert "update" not in vars(shallow)            # the class's method: nothing per sample
    deep = make_monitor(check_text(nest("not ", 500)))
    assert "update" in vars(deep)
    assert deep.update({"x": 2.0, "y": 0.0}) == 2.0


def test_ir_equality_of_shared_dags_is_linear():
    a = b = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    for _ in range(200):
        a, b = ir.And(a, a), ir.And(b, b)
    c = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    for _ in range(200):
        c = ir.And(c, c)
    assert a == c and hash(a) == hash(c) and not math.isnan(a.depth)


def test_the_collector_is_paused_on_the_deep_thread_and_back_after_it_even_on_an_error():
    assert gc.isenabled()
    assert call_deep(gc.isenabled) is False

    def fails():
        raise ValueError("inside")
    with pytest.raises(ValueError, match="inside"):
        call_deep(fails)
    assert gc.isenabled()
    gc.disable()                    # a caller's own choice is kept
    try:
        call_deep(gc.isenabled)
        assert not gc.isenabled()
    finally:
        gc.enable()
