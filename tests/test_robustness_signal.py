"""The robustness signal (LANGUAGE.md §11): ``spec.robustness_signal``, ``tbtc eval --signal``
and the violated stretches of ``--plot``, against the reference evaluator."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from budget import examples
import tbtc
from tbtc import ir
from tbtc.cli import main
from tbtc.eval import reference as ref
from tbtc.eval.offline import robustness_signal
from tbtc.testing import signals, traces, trees

SPEC = "signal x, y : real in [-10, 10]\ntbt main = G (x > 0.5 -> O[0, 2] y > 0.5)\n"
ROWS = "x,y\n1,1\n0,0\n1,0\n1,0\n0,1\n1,0\n"


def same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


_cases = signals().flatmap(lambda s: st.tuples(trees(s, 3, 2, past=True), traces(s, 1, 9)))


@settings(max_examples=examples(150, 100), deadline=None)
@given(_cases)
def test_the_signal_is_the_tree_on_every_suffix_and_a_leaf_at_every_position(case):
    tree, cols = case
    n = len(next(iter(cols.values())))
    got = robustness_signal(tree, cols, n)
    assert got.shape == (n,)
    for i in range(n):
        if isinstance(tree, ir.Leaf):      # ρ(φ, σ, i): past operators see samples before i
            want = ref.formula_robustness(ir.Always(i, i, tree.formula), cols, 0, n - 1)
        else:
            want = ref.tree_robustness(tree, cols, i, n - 1)
        assert same(got[i], want), (i, got[i], want)


def test_the_api_signal_of_a_past_property():
    spec = tbtc.loads(SPEC)
    trace = {"x": [1, 0, 1, 1, 0, 1], "y": [1, 0, 0, 0, 1, 0]}
    assert spec.robustness_signal(trace).tolist() == [-0.5, -0.5, -0.5, -0.5, 0.5, 0.5]
    assert spec.robustness_signal(trace)[0] == spec.robustness(trace)


@pytest.fixture
def files(tmp_path):
    (tmp_path / "s.tbt").write_text(SPEC)
    (tmp_path / "t.csv").write_text(ROWS)
    return str(tmp_path / "s.tbt"), str(tmp_path / "t.csv")


def test_eval_signal_writes_one_row_per_position(files, capsys):
    assert main(["eval", *files, "--signal"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["i,rho", "0,-0.5", "1,-0.5", "2,-0.5", "3,-0.5", "4,0.5", "5,0.5"]


def test_eval_signal_with_json_adds_the_list(files, capsys):
    import json
    assert main(["eval", *files, "--signal", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["signal"] == [-0.5, -0.5, -0.5, -0.5, 0.5, 0.5]
    assert obj["robustness"] == obj["signal"][0]


def test_violated_stretches_are_the_maximal_runs_of_nonpositive_rho():
    pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")
    from tbtc.plot import violated_stretches
    assert violated_stretches(np.array([-0.5, -0.5, -0.5, -0.5, 0.5, 0.5])) == [(0, 3)]
    assert violated_stretches(np.array([1.0, 0.0, 2.0, -np.inf])) == [(1, 1), (3, 3)]
    assert violated_stretches(np.array([1.0])) == []


def test_plot_draws_the_signal_axis(files, tmp_path):
    pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")
    out = tmp_path / "p.png"
    assert main(["eval", *files, "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
