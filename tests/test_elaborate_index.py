"""LANGUAGE.md §10: indexed signals and bounded quantifiers mean their expansion.

The conformance law: for random K, ranges and bodies, a spec written with ``all``/``any``/
``sum``/``min``/``max`` and the same spec expanded by hand (as text) give the same checked IR
and bit-identical robustness in the reference evaluator, the fast offline evaluator, the
online monitor, the generated Python module and the MILP's robustness mode.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir
from tbtc.check import check_text
from tbtc.cli import main as cli_main
from tbtc.codegen import generate_python
from tbtc.dag import walk
from tbtc.errors import TbtCheckError
from tbtc.eval.reference import robustness as reference
from tbtc.milp.encode import encode, solve_exact
from tbtc.milp.model import Status
from tbtc.syntax.parser import parse
from tbtc.syntax.printer import format_module, print_spec

HEAD = "signal hx[{K}], hy[{K}], x : real in [-2, 2]\nconst c[2] = [0.5, -1]\n"

# ---------------------------------------------------------------- random bodies
# A body is a template with {i} for the index: the quantified text binds i, the expanded
# text substitutes each number.  Every atom is linear (the MILP encodes it exactly).
_EXPR_ATOMS = ["hx[{i}]", "hy[{i}] - x", "hx[{i}] * {i}", "2 * hy[{i}] + c[0]",
               "x - {i} / 2", "hx[{i}] + hy[{i}]"]


def _exprs() -> st.SearchStrategy[str]:
    leaf = st.sampled_from(_EXPR_ATOMS)
    return st.recursive(leaf, lambda e: st.one_of(
        st.tuples(e, st.sampled_from(["+", "-"]), e).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(st.sampled_from(["min", "max"]), e, e).map(
            lambda t: f"{t[0]}({t[1]}, {t[2]})")), max_leaves=3)


def _formulas() -> st.SearchStrategy[str]:
    atom = st.tuples(_exprs(), st.sampled_from(["<", "<=", ">", ">="]),
                     st.sampled_from(["0", "0.25", "-0.75", "c[1]", "x"])).map(" ".join)
    window = st.sampled_from(["", "[0, 1]", "[1, 2]"])
    return st.recursive(atom, lambda f: st.one_of(
        f.map(lambda a: f"not ({a})"),
        f.map(lambda a: f"X ({a})"),
        st.tuples(st.sampled_from(["F", "G"]), window, f).map(lambda t: f"{t[0]}{t[1]} ({t[2]})"),
        st.tuples(f, st.sampled_from(["and", "or", "U", "U[0, 2]"]), f).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})")), max_leaves=3)


def _expand(op: str, body: str, lo: int, hi: int) -> str:
    parts = [f"({body.format(i=k)})" for k in range(lo, hi + 1)]
    if not parts:
        return {"all": "true", "any": "false", "sum": "0"}[op]
    if op in ("all", "any"):
        return "(" + f" {'and' if op == 'all' else 'or'} ".join(parts) + ")"
    if op == "sum":
        return "(" + " + ".join(parts) + ")"
    return parts[0] if len(parts) == 1 else f"{op}({', '.join(parts)})"


@st.composite
def _cases(draw):
    k = draw(st.integers(1, 4))
    lo = draw(st.integers(0, k - 1))
    hi = draw(st.integers(lo - 1, k - 1))
    op = draw(st.sampled_from(["all", "any", "sum", "min", "max"]))
    if op in ("min", "max"):
        hi = max(hi, lo)
    body = draw(_formulas() if op in ("all", "any") else _exprs())
    quantified = f"{op} i in {lo}..{hi}: {body.replace('{i}', 'i')}"
    expanded = _expand(op, body, lo, hi)
    if op not in ("all", "any"):
        cmp = draw(st.sampled_from(["> 0", "<= x"]))
        quantified, expanded = f"({quantified}) {cmp}", f"{expanded} {cmp}"
    tree = draw(st.sampled_from(["{f}", "seq(F x > 0, {f})", "par[1](G x < 1.5, {f})"]))
    n = draw(st.integers(1, 5))
    cells = draw(st.lists(st.integers(-4, 4), min_size=n * (2 * k + 1),
                          max_size=n * (2 * k + 1)))
    values = np.array(cells, dtype=float).reshape(n, 2 * k + 1) / 2
    head = HEAD.format(K=k)
    return (head + f"tbt main = {tree.format(f=quantified)}\n",
            head + f"tbt main = {tree.format(f=expanded)}\n", k, values)


def _columns(k: int, values: np.ndarray) -> dict[str, np.ndarray]:
    cols = {f"hx[{j}]": values[:, j] for j in range(k)}
    cols |= {f"hy[{j}]": values[:, k + j] for j in range(k)}
    return cols | {"x": values[:, 2 * k]}


def _generated(spec: ir.Spec, cols) -> float:
    ns: dict = {"__name__": "generated"}
    exec(compile(generate_python(spec), "<generated>", "exec"), ns)
    return ns["robustness"](cols)


def _milp(spec: ir.Spec, cols, n: int) -> float:
    enc = encode(spec.tree("main"), spec.signals, n, maximize=True)
    for name, idx in enc.states.items():
        enc.model.fix(idx, cols[name])
    sol = solve_exact(enc.model)
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE)
    return enc.value(sol.x)


def _online(spec: tbtc.Spec, k: int, values: np.ndarray, packed: bool) -> list[float]:
    mon = spec.monitor()
    out = []
    for row in values:
        if packed:      # one sequence per indexed signal
            sample = {"hx": row[:k], "hy": list(row[k:2 * k]), "x": float(row[2 * k])}
        else:
            sample = {name: float(col) for name, col in zip(spec.signal_names, row)}
        out.append(mon.update(sample))
    return out


@settings(max_examples=examples(120, 25), deadline=None)
@given(_cases())
def test_quantified_spec_equals_its_hand_expansion_in_every_backend(case):
    quantified, expanded, k, values = case
    q, e = tbtc.loads(quantified), tbtc.loads(expanded)
    assert q.signal_names == e.signal_names
    assert q.tree("main") == e.tree("main")
    cols, n = _columns(k, values), len(values)
    want = reference(e.tree("main"), cols, n)
    assert reference(q.tree("main"), cols, n) == want
    assert q.robustness({"hx": values[:, :k], "hy": values[:, k:2 * k],
                         "x": values[:, 2 * k]}) == want
    assert e.robustness(cols) == want
    assert _online(q, k, values, packed=True) == _online(e, k, values, packed=False)
    assert _generated(q, cols) == _generated(e, cols) == want
    got = _milp(q, cols, n)
    if math.isinf(want):
        assert got == want
    else:
        assert got == pytest.approx(want, abs=1e-6) and got == _milp(e, cols, n)


@settings(max_examples=examples(200, 25), deadline=None)
@given(_cases())
def test_format_keeps_the_quantified_form_and_print_spec_checks_back(case):
    quantified, _, _, _ = case
    module = parse(quantified)
    text = format_module(module)
    assert parse(text) == module and " in " in text
    spec = check_text(quantified)
    assert check_text(print_spec(spec)) == spec


# ---------------------------------------------------------------- sharing
def test_the_parts_of_a_body_that_do_not_depend_on_the_index_are_one_node():
    spec = tbtc.loads("signal hx[20], x, y : real in [-3, 3]\n"
                      "tbt main = G all i in 0..19: hypot(x - 2 * y, y) + hx[i] > 1")
    nodes = list(walk(spec.tree("main")))
    hypots = [n for n in nodes if isinstance(n, ir.Call) and n.func is ir.Func.HYPOT]
    atoms = [n for n in nodes if isinstance(n, ir.Compare)]
    assert len(hypots) == 1 and len(atoms) == 20


def test_the_index_is_a_number_in_arithmetic_and_in_index_positions():
    spec = tbtc.loads("signal hx[3] : real\ntbt main = (sum i in 0..1: hx[i + 1] * (i + 1)) > 0")
    cols = {"hx[0]": np.array([9.0]), "hx[1]": np.array([1.0]), "hx[2]": np.array([2.0])}
    assert spec.robustness(cols) == 1 * 1 + 2 * 2


def test_empty_ranges():
    base = "signal hx[2] : real\nconst lo = 1\n"
    cols = {"hx[0]": np.array([1.0]), "hx[1]": np.array([1.0])}
    assert tbtc.loads(base + "tbt main = all i in lo..0: hx[i] > 5").robustness(cols) == math.inf
    assert tbtc.loads(base + "tbt main = any i in 1..0: hx[i] > 5").robustness(cols) == -math.inf
    assert tbtc.loads(base + "tbt main = (sum i in 1..0: hx[i]) + 3 > 0").robustness(cols) == 3


def test_a_bool_indexed_signal_is_an_atom():
    spec = tbtc.loads("signal hit[2] : bool\ntbt main = G not any i in 0..1: hit[i]")
    assert spec.robustness({"hit": np.array([[0, 0], [0, 1]])}) == -1


# ---------------------------------------------------------------- checker errors
def _error(src: str):
    with pytest.raises(TbtCheckError) as info:
        check_text(src, "q.tbt")
    diag = info.value.diagnostics[0]
    return diag.message, diag.span.line, diag.span.column


@pytest.mark.parametrize("src,message,line,col", [
    ("signal hx[3] : real\ntbt main = all i in 0..3: hx[i] > 0", "index 3 is out of range", 2, 30),
    ("signal hx[3] : real\ntbt main = hx[1 + 2] > 0", "index 3 is out of range", 2, 15),
    ("signal hx[3] : real\ntbt main = hx[-1] > 0", "index -1 is out of range", 2, 15),
    ("const g[2] = [1, 2]\nsignal x : real\ntbt main = x > g[2]", "index 2 is out of range", 3, 18),
    ("signal hx[3] : real\ntbt main = hx[0.5] > 0", "must be a whole number", 2, 15),
    ("signal hx[3], x : real\ntbt main = hx[x] > 0", "cannot depend on signals", 2, 15),
    ("signal hx[3] : real\ntbt main = hx > 0", "`hx` is indexed (3 elements)", 2, 12),
    ("signal x : real\ntbt main = x[0] > 0", "`x` is not indexed", 2, 12),
    ("signal hx[0] : real\ntbt main = true", "must be at least 1", 1, 11),
    ("signal x : real\nparam K = 2.5\nsignal hx[K] : real\ntbt main = true", "whole number", 3, 11),
    ("signal hx[2] : real\ntbt main = (min i in 1..0: hx[i]) > 0", "ranges over no index", 2, 13),
    ("signal hx[2] : real\ntbt main = all i in 0..x: hx[i] > 0", "unknown name `x`", 2, 24),
    ("signal hx[2] : real\ntbt main = (sum i in 0..1: hx[i] > 0) > 1", "expected an expression",
     2, 28),
    ("signal hx[2] : real\ntbt main = all i in 0..1: hx[i]", "is a real signal, not a formula",
     2, 27),
    ("const g[2] = [1, 2, 3]\ntbt main = true", "has 2 elements but its list has 3", 1, 14),
    ("signal hx[200000] : real\ntbt main = true", "spec too large", 1, 11),
])
def test_check_errors_name_the_place(src, message, line, col):
    got, got_line, got_col = _error(src)
    assert message in got and (got_line, got_col) == (line, col), (got, got_line, got_col)


def test_cli_check_shows_the_index_with_a_caret(tmp_path, capsys):
    spec = tmp_path / "q.tbt"
    spec.write_text("signal hx[3] : real\ntbt main = G all i in 1..3: hx[i] > 0\n")
    assert cli_main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert f"{spec}:2:32: error: index 3 is out of range" in err
    shown, caret = err.splitlines()[1:3]
    assert caret.index("^") == shown.index("hx[i]") + 3       # under the `i`


# ---------------------------------------------------------------- hostile sizes
@pytest.mark.parametrize("src", [
    "signal hx[3] : real\ntbt main = all i in 0..1000000000000: hx[0] > i",
    "signal hx[3] : real\ntbt main = all i in 0..100000: all j in 0..100000: hx[0] > i + j",
    "signal hx[3] : real\nlet p(k) = all j in 0..2000: hx[0] > k + j\n"
    "tbt main = all i in 0..2000: p(i)",
    "signal hx[3] : real\nlet p(k) = hx[0] > " + " + ".join(["k"] * 3000) + "\n"
    "tbt main = all i in 0..999: p(i)",
])
def test_a_too_big_expansion_is_refused_quickly(src):
    start = time.perf_counter()
    message, _, _ = _error(src)
    assert "spec too large" in message
    print(f"refused in {time.perf_counter() - start:.2f} s", file=sys.stderr)


def test_sharing_keeps_a_negative_zero_apart_from_zero():
    spec = tbtc.loads("signal hx[2], x : real\n"
                      "tbt main = all i in 0..0: x / (-i) < 0 and x / 0 > 0")
    cols = {"hx[0]": np.zeros(1), "hx[1]": np.zeros(1), "x": np.ones(1)}
    assert spec.robustness(cols) == math.inf     # -inf < 0 and +inf > 0, both +inf


@pytest.mark.parametrize("quantified,expanded", [
    ("all i in 0..2: any j in 0..i: hx[j] > hy[i]",
     "(hx[0] > hy[0]) and (hx[0] > hy[1] or hx[1] > hy[1])"
     " and (hx[0] > hy[2] or hx[1] > hy[2] or hx[2] > hy[2])"),
    ("all i in 0..1: (any j in 0..2: hx[j] > 0) and hy[i] < (sum j in 0..i: hx[j])",
     "((hx[0] > 0 or hx[1] > 0 or hx[2] > 0) and hy[0] < hx[0])"
     " and ((hx[0] > 0 or hx[1] > 0 or hx[2] > 0) and hy[1] < hx[0] + hx[1])"),
    ("any i in 0..1: G (max j in i..2: hx[j] - hy[i]) > x",
     "G max(hx[0] - hy[0], hx[1] - hy[0], hx[2] - hy[0]) > x"
     " or G max(hx[1] - hy[1], hx[2] - hy[1]) > x"),
])
def test_nested_quantifiers_equal_their_expansion(quantified, expanded):
    head = HEAD.format(K=3)
    q = tbtc.loads(head + f"tbt main = {quantified}")
    e = tbtc.loads(head + f"tbt main = {expanded}")
    assert q.tree("main") == e.tree("main")
    rng = np.random.default_rng(7)
    cols = {n: rng.uniform(-2, 2, 6) for n in e.signal_names}
    assert q.robustness(cols) == e.robustness(cols) == reference(e.tree("main"), cols, 6)
