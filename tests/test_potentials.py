"""Potentials from demonstrations (tbtc.rl.potentials): KD-tree distances, Φ values, errors."""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.errors import UsageError
from tbtc.rl import Potential
from tbtc.trace import Trace

coords = st.integers(-20, 20).map(lambda k: k / 4)
poses = st.lists(st.tuples(coords, coords), min_size=1, max_size=30)


def _brute(demo: np.ndarray, q: np.ndarray, p: float) -> np.ndarray:
    diff = np.abs(q[:, None, :] - demo[None, :, :])
    dist = diff.sum(axis=2) if p == 1 else np.sqrt((diff ** 2).sum(axis=2))
    return dist.min(axis=1)


@settings(max_examples=examples(300, 30), deadline=None)
@given(poses, poses, st.sampled_from(["euclidean", "manhattan"]), st.integers(0, 8))
def test_kdtree_distance_equals_brute_force(demo, query, metric, eps4):
    demo, query = np.array(demo), np.array(query)
    half = len(demo) // 2
    traces = [{"x": demo[:half, 0], "y": demo[:half, 1]},
              {"x": demo[half:, 0], "y": demo[half:, 1]}]
    pot = Potential.from_demos(traces, metric=metric, eps=eps4 / 4, alpha=0.3, beta=0.7)
    d = _brute(demo, query, 1.0 if metric == "manhattan" else 2.0)
    np.testing.assert_allclose(pot.distance(query), d, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pot.prox(query), np.exp(-d), rtol=1e-12)
    np.testing.assert_array_equal(pot.safe(query), np.where(pot.distance(query) > eps4 / 4, -1.0, 0.0))
    np.testing.assert_allclose(pot(query), 0.3 * pot.prox(query) + 0.7 * pot.safe(query))


@settings(max_examples=examples(100, 20), deadline=None)
@given(poses, poses)
def test_batched_queries_equal_single_queries(demo, query):
    pot = Potential(np.array(demo), eps=0.5)
    query = np.array(query)
    for f in (pot, pot.prox, pot.safe, pot.distance):
        batched = f(query)
        assert isinstance(batched, np.ndarray) and batched.shape == (len(query),)
        singles = [f(q) for q in query]
        assert all(isinstance(s, float) for s in singles)
        np.testing.assert_array_equal(batched, singles)
    fast = [pot.at_pose(tuple(q)) for q in query.tolist()]      # the wrappers' path
    assert all(isinstance(v, float) for v in fast)
    np.testing.assert_array_equal(pot(query), fast)


def test_phi_values_on_a_grid_demo():
    demo = Trace.from_columns({"x": [0, 1, 2], "y": [0, 0, 1], "t": [0, 1, 2]})
    pot = Potential.from_demos([demo], eps=1.0, alpha=0.5, beta=0.5)
    assert pot.distance([1, 0]) == 0.0 and pot.prox([1, 0]) == 1.0 and pot.safe([1, 0]) == 0.0
    assert pot([1, 0]) == 0.5
    assert pot.distance([1, 2]) == pytest.approx(math.sqrt(2))
    assert pot.safe([1, 2]) == -1.0
    assert pot([1, 2]) == pytest.approx(0.5 * math.exp(-math.sqrt(2)) - 0.5)
    man = Potential.from_demos([demo], metric="manhattan", eps=2.0)
    assert man.distance([1, 2]) == 2.0 and man.safe([1, 2]) == 0.0   # d > ε is strict
    assert man.pose == ("x", "y") and man.poses.shape == (3, 2)


def test_custom_pose_columns():
    pot = Potential.from_demos([{"px": [0.0], "py": [1.0], "x": [9.0]}], pose=("px", "py"))
    assert pot.distance([0.0, 1.0]) == 0.0


@pytest.mark.parametrize("demos, kwargs, match", [
    ([], {}, "no demonstrated poses"),
    ([{"x": [], "y": []}], {}, "no demonstrated poses"),
    ([{"x": [1.0]}], {}, "no column 'y'"),
    ([{"x": [[1.0]], "y": [[1.0]]}], {}, "must be 1-D"),
    ([{"x": [1.0, 2.0], "y": [1.0]}], {}, "unequal lengths"),
    ([{"x": [1.0], "y": [math.nan]}], {}, "non-finite"),
    ([{"x": [1.0], "y": [1.0]}], {"eps": -1.0}, "must be ≥ 0"),
    ([{"x": [1.0], "y": [1.0]}], {"eps": math.inf}, "finite"),
    ([{"x": [1.0], "y": [1.0]}], {"metric": "chebyshev"}, "metric must be one of"),
    ([{"x": [1.0], "y": [1.0]}], {"pose": ("x", "x")}, "distinct"),
    ({"x": [1.0], "y": [1.0]}, {}, "wrap a single trace in a list"),
    ([[1.0, 2.0]], {}, "not a mapping"),
])
def test_bad_demos_are_usage_errors(demos, kwargs, match):
    with pytest.raises(UsageError, match=match) as err:
        Potential.from_demos(demos, **kwargs)
    assert isinstance(err.value, UsageError)


def test_bad_queries_are_usage_errors():
    pot = Potential(np.zeros((1, 2)))
    for bad in ([1.0, 2.0, 3.0], np.zeros((2, 3)), np.zeros((2, 2, 2)), 1.0):
        with pytest.raises(UsageError, match=r"shape \(2,\) or \(N, 2\)"):
            pot(bad)
    with pytest.raises(UsageError, match="not finite"):
        pot.prox([math.inf, 0.0])
