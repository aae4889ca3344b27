"""Generated code (tbtc.codegen) against the reference evaluator (LANGUAGE.md §6)."""
from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from budget import IN_CI, examples
from outcome import outcome
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc import ir, limits
from tbtc.check import check_text
from tbtc.codegen import TARGETS, generate_gym, generate_json, generate_python, spec_from_json
from tbtc.dag import children, walk
from tbtc.deep import call_deep
from tbtc.errors import TbtCheckError
from tbtc.eval.reference import robustness as reference
from tbtc.testing import spec_and_trace

GRID = "specs/gridworld.tbt"


def _module(source: str) -> dict:
    """Exec generated source in a fresh namespace, with tbtc made unimportable."""
    ns: dict = {"__name__": "generated"}
    saved = {k: v for k, v in sys.modules.items() if k == "tbtc" or k.startswith("tbtc.")}
    for k in saved:
        sys.modules[k] = None  # type: ignore[assignment]
    try:
        exec(compile(source, "<generated>", "exec"), ns)
    finally:
        sys.modules.update(saved)
    return ns


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@settings(max_examples=examples(90, 30), deadline=None)
@given(st.one_of(spec_and_trace(), spec_and_trace(nan_prone=True)))
def test_generated_robustness_equals_reference(case):
    """Values, or the NaN rule's error with tbtc's own message."""
    spec, columns = case
    ns = _module(generate_python(spec))
    n = len(next(iter(columns.values())))
    got = outcome(lambda: ns["robustness"](columns))
    assert got == outcome(lambda: reference(spec.tree("main"), columns, n))


@settings(max_examples=examples(90, 30), deadline=None)
@given(st.one_of(spec_and_trace(max_len=8), spec_and_trace(max_len=8, nan_prone=True)))
def test_generated_monitor_equals_reference_on_every_prefix(case):
    spec, columns = case
    ns = _module(generate_python(spec))
    mon = ns["Monitor"]()
    tree = spec.tree("main")
    n = len(next(iter(columns.values())))
    assert _same(mon.value, reference(tree, {k: v[:0] for k, v in columns.items()}, 0))
    for k in range(n):
        got = outcome(lambda: mon.update({name: col[k] for name, col in columns.items()}))
        want = outcome(lambda: reference(tree, {name: col[: k + 1]
                                                for name, col in columns.items()}, k + 1))
        assert got == want, k
        if got[0] == "nan":
            assert mon.length == k                  # refused
            break
        assert _same(mon.value, want[1])
    mon.reset()
    assert mon.length == 0


@settings(max_examples=examples(100, 20), deadline=None)
@given(spec_and_trace(max_trees=2, labels=True))
def test_json_round_trips_with_one_row_per_distinct_node(case):
    spec, _ = case
    text = generate_json(spec)
    doc = json.loads(text)
    assert spec_from_json(text) == spec
    order = _table_order(spec)
    assert len(doc["nodes"]) == len(order)
    for i, (node, row) in enumerate(zip(order, doc["nodes"])):
        assert row["node"] == type(node).__name__
        assert all(0 <= c < i for c in row["children"])      # children first
        assert [id(order[c]) for c in row["children"]] == [id(c) for c in children(node)]
    assert [order[t["root"]] for t in doc["trees"]] == [d.tree for d in spec.tbts]
    assert [t["name"] for t in doc["trees"]] == spec.trees
    assert [s["name"] for s in doc["signals"]] == spec.signal_names
    assert spec_from_json(json.dumps(_version_1(doc))) == spec


def _table_order(spec: ir.Spec) -> list[ir.Node]:
    """Every distinct node of every tree once, children first (the writer's order)."""
    seen: set[int] = set()
    out = []
    for d in spec.tbts:
        for n in walk(d.tree):
            if id(n) not in seen:
                seen.add(id(n))
                out.append(n)
    return out


def _version_1(doc: dict) -> dict:
    """The same document in version 1: each node holds its children's nodes."""
    nested: list[dict] = []
    for row in doc["nodes"]:
        nested.append(dict(row, children=[nested[c] for c in row["children"]]))
    return dict(doc, version=1, nodes=None,
                trees=[{"name": t["name"], "root": nested[t["root"]]} for t in doc["trees"]])


def test_generated_module_on_the_grid_spec():
    spec = tbtc.load(GRID)
    ns = _module(generate_python(spec))
    assert ns["SIGNALS"] == ("x", "y")
    good = {"x": np.array([0, 1, 1, 1, 5, 9, 9.0]), "y": np.array([0, 0, 1, 3, 9, 9, 9.0])}
    bad = {"x": np.array([0, 2, 2.0]), "y": np.array([0, 2, 2.0])}
    for trace in (good, bad):
        assert ns["robustness"](trace) == spec.robustness(trace)
    mon = ns["Monitor"]()
    for k in range(7):
        assert mon.update({"x": good["x"][k], "y": good["y"][k]}) == \
            spec.robustness({n: c[: k + 1] for n, c in good.items()})
    mon.reset()
    assert mon.value == reference(spec.tree(), {"x": good["x"][:0], "y": good["y"][:0]}, 0)
    assert mon.update(np.array([0.0, 0.0])) == spec.robustness({"x": [0.0], "y": [0.0]})


def test_generated_errors_name_the_signal():
    ns = _module(generate_python(tbtc.load(GRID)))
    with pytest.raises(KeyError, match="'?y'?"):
        ns["robustness"]({"x": [1.0]})
    with pytest.raises(ValueError, match="unequal"):
        ns["robustness"]({"x": [1.0], "y": [1.0, 2.0]})
    with pytest.raises(ValueError, match="signal 'x': NaN is not allowed"):
        ns["Monitor"]().update({"x": math.nan, "y": 0.0})


def test_bounded_monitor_stops_computing_after_its_horizon():
    spec = tbtc.loads("signal x : real\ntbt main = G[0, 3] x > 0")
    ns = _module(generate_python(spec))
    assert ns["FREEZE"] == 4
    mon = ns["Monitor"]()
    for k in range(50):
        mon.update({"x": float(k % 3) + 1.0})
    assert len(mon._ev.memo) <= 30 and mon.value == 1.0


def test_generated_gym_module_is_standalone():
    gymnasium = pytest.importorskip("gymnasium", reason="the gym target needs gymnasium")
    spec = tbtc.loads("signal x : real in [0, 10]\ntbt main = F x > 2")
    ns = _module(generate_gym(spec))
    assert {"TBTReward", "MODES", "Monitor"} <= set(ns["__all__"])

    class Line(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(0.0, 10.0, (1,))
        action_space = gymnasium.spaces.Discrete(2)

        def reset(self, seed=None, options=None):
            self.x = 0.0
            return np.array([self.x]), {}

        def step(self, action):
            self.x += float(action)
            return np.array([self.x]), -1.0, self.x >= 3, False, {}

    env = ns["TBTReward"](Line(), lambda obs, info, env: {"x": float(obs[0])}, mode="increment",
                          potential=lambda s: s["x"], gamma=0.5)
    _, info = env.reset()
    assert info["tbt_robustness"] == -2.0
    rewards = [env.step(1)[1] for _ in range(3)]
    # increments of clip(ρ): -1 → -1, -1 → 0 (x = 2 not > 2: ρ = 0), 0 → 1; shaping 0.5 F' − F
    assert rewards == [1.0 + 0.5 * 1 - 0, 1.0 + 0.5 * 2 - 1, 1.0 + 0.0 - 2]
    with pytest.raises(ValueError, match="mode"):
        ns["TBTReward"](Line(), lambda *a: {}, mode="dense")


def test_targets():
    assert TARGETS == ("python", "gym", "json")


# Unbounded F/G/U and fallback are emitted as recursions over the segment start, and the
# monitor drops memo entries that cannot be read again: check them under seq/par/fallback/
# repeat/timeout on every prefix, NaN (0 / 0) included.
UNBOUNDED = [
    "seq(G[0, 1] x > 0, F x < 0)",
    "par[2](F G x > 0, G x < 3)",
    "seq(F G x > 0, seq(G F[1, inf] y > 0, x > 0 U y > 0))",
    "fallback(seq(F x > 1, G y < 0), x / y > 0 U[2, inf] y > 0, G[1, inf] x / y < 1)",
    "seq(repeat[1, inf](timeout[2](F y > 0)), par[1](F[2, inf] x / y > 0, G not x > 0))",
    "par[2](fallback(F G x > 0), seq(x > 0, fallback(G[0, inf] y > 0, F x / y > 0)),"
    " not (x > 0 U[1, inf] G y < 0))",
    "seq(x > 0, x / y > 0 U y > 0)",            # φ on the last sample is never read
    "par[1](x / y > 0 U[1, inf] y > 0, F x > 0)",
    # seq whose first children have a bounded horizon (the ship-deck shape)
    "seq(fallback(seq(x > 1, G[0, 2] y >= 0, x < 2), seq(y > 0, timeout[2](F x > 0), y < 2)),"
    " F x < 0)",
    "seq(par[2](G[0, 1] x > 0, F[0, 2] y > 0), G[1, 3] y < 2, F[2, inf] x < 1)",
]


@pytest.mark.parametrize("tree", UNBOUNDED)
@settings(max_examples=examples(120, 25), deadline=None)
@given(xs=st.lists(st.sampled_from([-2.0, -1.0, 0.0, 0.5, 1.0, 3.0]), max_size=10),
       ys=st.lists(st.sampled_from([-1.0, 0.0, 2.0]), min_size=10, max_size=10))
def test_unbounded_operators_monitor_equals_reference_on_every_prefix(tree, xs, ys):
    spec = tbtc.loads(f"signal x : real\nsignal y : real\ntbt main = {tree}")
    ns = _module(generate_python(spec))
    columns = {"x": np.array(xs), "y": np.array(ys[: len(xs)])}
    mon = ns["Monitor"]()
    for k in range(len(xs)):
        got = outcome(lambda: mon.update({"x": xs[k], "y": ys[k]}))
        want = outcome(lambda: reference(spec.tree("main"),
                                         {n: c[: k + 1] for n, c in columns.items()}, k + 1))
        assert got == want, (k, got, want)
        if got[0] == "nan":                         # x / y at 0 / 0
            break
    n = len(xs)
    assert outcome(lambda: ns["robustness"](columns)) == \
        outcome(lambda: reference(spec.tree("main"), columns, n))


@pytest.mark.parametrize("tree", UNBOUNDED[:2])
def test_unbounded_monitor_memo_stays_linear(tree):
    spec = tbtc.loads(f"signal x : real\nsignal y : real\ntbt main = {tree}")
    ns = _module(generate_python(spec))
    mon = ns["Monitor"]()
    for k in range(200):
        mon.update({"x": [1.0, 2.0, -1.0, 0.5][k % 4], "y": 0.0})
    assert len(mon._ev.memo) + len(mon._ev.keep) <= 10 * 200


def test_a_seq_of_bounded_children_keeps_linear_memory():
    """The ship-deck spec: each approach is seq(aligned, G[0, 10] holding, facing), so a
    seq's splits past its first child's horizon are one running max (``_seq_fixed``), and
    the values kept across updates grow with k·H, not k²."""
    spec = tbtc.load(GRID.replace("gridworld", "shipdeck"))
    ns = _module(generate_python(spec))
    mon = ns["Monitor"]()
    rng = np.random.default_rng(0)
    rows = [{"x": rng.uniform(-25, 25), "y": rng.uniform(-25, 25), "z": rng.uniform(0, 12),
             "heading": rng.uniform(-3, 3)} for _ in range(150)]
    for row in rows:
        mon.update(row)
    columns = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    assert _same(mon.value, reference(spec.tree("main"), columns, len(rows)))
    assert len(mon._ev.keep) <= 60 * len(rows)


# Long chains and deep nesting (issue #11): an and/or chain is one n-ary function, its atoms
# one vectorized atom; what still nests runs on the module's deep thread.  Sizes as in
# test_large_specs: the in CI, smaller here.
LONG = 100_000 if IN_CI else 3_000
DEEP = 10_000 if IN_CI else 1_000
HEAD = "signal x, y : real\n"
TRACE = {"x": np.array([0.5, 3.0, -1.0, 2.0, 7.0, 0.25]),
         "y": np.array([4.0, 1.0, 6.0, 2.0, 3.0, 5.0])}


def _nest(prefix: str, n: int, core: str = "x > 0", suffix: str = "") -> str:
    return HEAD + "tbt main = " + prefix * n + core + suffix * n + "\n"


LARGE = {
    "or-chain": lambda: HEAD + "tbt main = fallback(" +
    " or ".join(f"x > {i}" for i in range(LONG)) + ")\n",
    "and-chain": lambda: HEAD + "tbt main = " + " and ".join(
        f"F y < {i % 5}" if i % 3 == 0 else f"x > {i / 10}" for i in range(LONG)) + "\n",
    "plus-chain": lambda: HEAD + "tbt main = " + " + ".join("x" for _ in range(LONG)) + " > 0\n",
    "until-chain": lambda: HEAD + "tbt main = " + " U ".join(
        f"x > {i % 7}" for i in range(LONG // 5)) + "\n",
    "F-nest": lambda: _nest("F ", DEEP), "not-nest": lambda: _nest("not ", DEEP),
    "X-nest": lambda: _nest("X ", DEEP), "G-window-nest": lambda: _nest("G[0, 1] ", DEEP),
    "minus-nest": lambda: _nest("-", DEEP, "x < 0"),
    "iff-nest": lambda: _nest("(y > 2 <-> ", DEEP, "x > 0", ")"),
    "seq-nest": lambda: _nest("seq(x > 0, ", DEEP, "F x > 1", ")"),
}


@pytest.mark.parametrize("name", sorted(LARGE))
def test_a_long_or_deep_spec_generates_a_module_equal_to_the_reference(name):
    """The module's robustness on the first and the whole prefix is the reference's, and its
    monitor gives its robustness on every prefix (the reference on all six prefixes of a
    10^5-term chain would cost the test two thirds of its time; every prefix is compared
    with the reference on small specs: test_generated_monitor_equals_reference_on_every_prefix)."""
    spec = call_deep(check_text, LARGE[name]())
    ns = _module(generate_python(spec))
    tree = spec.tree()
    got = [ns["robustness"]({k: v[:m] for k, v in TRACE.items()}) for m in range(1, 7)]
    assert [got[0], got[-1]] == [call_deep(reference, tree, {k: v[:m] for k, v in TRACE.items()},
                                           m) for m in (1, 6)]
    mon = ns["Monitor"]()
    assert [mon.update({k: float(v[m]) for k, v in TRACE.items()}) for m in range(6)] == got
    if name.endswith("-chain") and name != "until-chain":
        assert ns["DEPTH"] <= 3                     # the chain is one function


def test_a_module_nested_past_the_limit_is_too_large(monkeypatch):
    monkeypatch.setattr(limits, "CODEGEN_DEPTH", 50)
    chain = HEAD + "tbt main = " + " or ".join(f"F x > {i}" for i in range(200)) + "\n"
    assert _module(generate_python(tbtc.loads(chain)))["DEPTH"] <= 4
    with pytest.raises(TbtCheckError, match="spec too large: the python target writes `main` "
                                            "as functions nested 61 levels deep"):
        generate_python(tbtc.loads(_nest("F ", 60)))


@st.composite
def _chains(draw) -> ir.Formula:
    """and/or chains of every grouping over atoms and temporal leaves, with a chain shared
    by two parents (folded once, kept as its own function)."""
    x, y = ir.Var("x"), ir.Var("y")
    pool = [ir.Compare(ir.Cmp.GT, x, ir.Num(0.0)), ir.Compare(ir.Cmp.LT, y, ir.Num(1.0)),
            ir.BoolVar("b"), ir.Eventually(0, None, ir.Compare(ir.Cmp.GT, y, ir.Num(0.0))),
            ir.Not(ir.Compare(ir.Cmp.GE, x, y)), ir.Always(0, 1, ir.Compare(ir.Cmp.GT, x, y))]
    leaves = st.sampled_from(pool)

    def join(sub):
        return st.builds(lambda op, a, b: op(a, b), st.sampled_from([ir.And, ir.Or]), sub, sub)
    chain = st.recursive(leaves, join, max_leaves=10)
    shared, a, b = draw(chain), draw(chain), draw(chain)
    op1, op2, op3 = (draw(st.sampled_from([ir.And, ir.Or])) for _ in range(3))
    return op1(op2(a, shared), op3(shared, ir.Next(op2(shared, b))))


@settings(max_examples=examples(180, 30), deadline=None)
@given(_chains(), st.lists(st.tuples(st.sampled_from([-1.0, 0.0, 0.5, 2.0]),
                                     st.sampled_from([-1.0, 0.0, 1.0, 3.0]), st.booleans()),
                           max_size=6))
def test_folded_chains_equal_the_reference_on_every_prefix(phi, rows):
    spec = ir.Spec((ir.SignalDecl("x", ir.SigType.REAL), ir.SignalDecl("y", ir.SigType.REAL),
                    ir.SignalDecl("b", ir.SigType.BOOL)), (ir.TreeDecl("main", ir.Leaf(phi)),))
    ns = _module(generate_python(spec))
    cols = {"x": np.array([r[0] for r in rows]), "y": np.array([r[1] for r in rows]),
            "b": np.array([float(r[2]) for r in rows])}
    mon = ns["Monitor"]()
    for m in range(len(rows)):
        want = reference(spec.tree(), {k: v[: m + 1] for k, v in cols.items()}, m + 1)
        assert mon.update({k: v[m] for k, v in cols.items()}) == want
    assert ns["robustness"](cols) == reference(spec.tree(), cols, len(rows))


@pytest.mark.parametrize("name", ["or-chain", "F-nest", "seq-nest"])
def test_the_json_of_a_long_or_deep_spec_nests_a_few_levels(name):
    spec = call_deep(check_text, LARGE[name]())
    text = generate_json(spec, indent=None)
    doc = json.loads(text)                          # the default recursion limit suffices
    assert spec_from_json(text) == spec
    old = call_deep(json.dumps, _version_1(doc))    # version 1 nests per level: still read
    with pytest.raises(RecursionError):
        json.loads(old)
    assert spec_from_json(old) == spec


def test_loads_json_gives_the_user_facing_spec_with_its_methods():
    spec = tbtc.loads("signal x : real\ntbt main = x > 0 R[0, 2] F x > 1")
    back = tbtc.loads_json(generate_json(spec))
    assert isinstance(back, tbtc.Spec) and back == spec
    trace = {"x": [0.5, 2.0, -1.0]}
    assert back.robustness(trace) == spec.robustness(trace)
    assert back.monitor().update({"x": 0.5}) == spec.monitor().update({"x": 0.5})
