"""PotentialShaping (tbtc.rl.shaping) and F of a sample (tbtc.rl.reward.SamplePotential)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from rl_walk import POT, F, Walk, episode

from tbtc.errors import TraceError, UsageError
from tbtc.rl import Potential, xy_signals
from tbtc.rl.reward import SamplePotential
from tbtc.rl.shaping import PotentialShaping


@pytest.mark.parametrize("gamma", [0.0, 0.9, 1.0])
def test_shaping_is_gamma_f_next_minus_f_and_f_of_a_terminal_state_is_zero(gamma):
    env = PotentialShaping(Walk(), POT, xy_signals(0, 1), gamma=gamma)
    steps = episode(env, [0, 2, 3, 0, 0, 1])      # ends at the goal (3, 0): terminated
    assert steps[-1][2]
    for k, ((p, *_), (q, r, term, _, info)) in enumerate(zip(steps, steps[1:]), start=1):
        want = gamma * (0.0 if term else F(q)) - F(p)
        assert info["shaping_reward"] == pytest.approx(want, abs=1e-12)
        assert r == pytest.approx(-0.25 * k + want, abs=1e-12)      # on top of the env's


def test_truncated_last_state_keeps_its_potential():
    env = PotentialShaping(Walk(max_steps=2), POT, xy_signals(0, 1), gamma=0.5)
    steps = episode(env, [2, 2])
    (p, *_), (q, _, term, trunc, info) = steps[-2], steps[-1]
    assert trunc and not term
    assert info["shaping_reward"] == pytest.approx(0.5 * F(q) - F(p))


def test_reset_reads_f_at_the_reset_state():
    env = PotentialShaping(Walk(), lambda s: s["x"], xy_signals(0, 1), gamma=1.0)
    episode(env, [0, 0])                           # at x = 2
    env.reset()                                    # back at x = 0
    *_, info = env.step(0)
    assert info["shaping_reward"] == 1.0


@pytest.mark.parametrize("kwargs, match", [
    ({"gamma": 1.5}, r"must be in \[0, 1\]"),
    ({"gamma": "a"}, "gamma must be a number"),
    ({"potential": 3}, "potential must be"),
    ({"signal_map": None}, "signal_map must be a callable"),
])
def test_bad_arguments_say_why(kwargs, match):
    args = dict(potential=POT, signal_map=xy_signals(0, 1)) | kwargs
    with pytest.raises(UsageError, match=match):
        PotentialShaping(Walk(), **args)


def test_step_before_reset_is_an_error():
    with pytest.raises(UsageError, match="call reset"):
        PotentialShaping(Walk(), POT, xy_signals(0, 1)).step(0)


@pytest.mark.parametrize("sample, match", [
    ({"x": 1.0}, "pose .x, y. needs 'y'"),
    ({"x": "a", "y": 0.0}, "must be numbers"),
    ({"x": math.inf, "y": 0.0}, "must be finite"),
    ([1.0, 2.0], "must return a mapping"),
])
def test_a_bad_pose_is_a_trace_error(sample, match):
    env = PotentialShaping(Walk(), POT, lambda obs, info, env: sample)
    with pytest.raises(TraceError, match=match):
        env.reset()


poses = st.lists(st.tuples(*[st.integers(-20, 20).map(lambda k: k / 4)] * 2), min_size=1,
                 max_size=30)
cells = st.tuples(st.integers(-6, 6), st.integers(-6, 6))


@settings(max_examples=examples(200, 25), deadline=None)
@given(poses, st.lists(cells, min_size=1, max_size=40), st.sampled_from(["euclidean", "manhattan"]),
       st.booleans())
def test_cached_potential_equals_the_kdtree_query_exactly(demo, walk, metric, as_floats):
    """The per-pose cache of F (a lookup table on a grid) returns the KD-tree query's own
    values: equal, not approximately, on first and repeated visits, whether the pose
    comes as ints or floats."""
    pot = Potential(np.array(demo), metric=metric, eps=0.75, alpha=0.3, beta=0.7)
    f = SamplePotential(pot)
    for x, y in walk + walk[::-1]:                    # every pose is visited again
        sample = {"x": float(x), "y": float(y)} if as_floats else {"x": x, "y": y}
        assert f(sample, lambda: "step") == pot(np.array([x, y], float))
    assert len(f._cache) == len(set(walk))
