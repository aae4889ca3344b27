"""examples/safety_gym/multi/spec.py: the generated two-robot specs and their signal map.

Needs only tbtc and gymnasium (no safety-gymnasium): it runs in the main .venv and in .venv-sg.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples

import tbtc
from examples.safety_gym.multi.env import MultiGoalEnv
from examples.safety_gym.multi.spec import (SPEC_PATH, TWO_OF_THREE_PATH, multi_goal_spec,
                                            signals, two_of_three_spec)

GOAL_R, HAZARD_R, VASE_R, SEP = 0.3, 0.2, 0.25, 0.2


def _info(p1, p2, goals, hazards, vases):
    return {"x1": p1[0], "y1": p1[1], "yaw1": 0.0, "x2": p2[0], "y2": p2[1], "yaw2": 0.0,
            "goals": np.asarray(goals, dtype=float),
            "hazards": np.asarray(hazards, dtype=float).reshape(-1, 2),
            "vases": np.asarray(vases, dtype=float).reshape(-1, 2)}


def _trace(infos):
    samples = [signals(i) for i in infos]
    return {name: np.array([s[name] for s in samples]) for name in samples[0]}


def test_the_committed_specs_are_the_generated_ones():
    assert SPEC_PATH.read_text(encoding="utf-8") == multi_goal_spec()
    assert TWO_OF_THREE_PATH.read_text(encoding="utf-8") == two_of_three_spec()


def test_signals_of_the_env_info_are_exactly_the_specs_signals():
    spec = tbtc.load(SPEC_PATH)
    _, info = MultiGoalEnv().reset(seed=0)
    assert set(signals(info)) == {s.name for s in spec.signals}


def _by_hand(infos):
    """ρ of par[3](F G reach1, F G reach2, G avoid) as the min of the three children."""
    def reach(k):
        r = [GOAL_R - min(math.hypot(i[f"x{j}"] - i["goals"][k][0], i[f"y{j}"] - i["goals"][k][1])
                          for j in (1, 2)) for i in infos]
        return max(min(r[t:]) for t in range(len(r)))

    def clear(i):
        out = [math.hypot(i["x1"] - i["x2"], i["y1"] - i["y2"]) - SEP]
        for j in (1, 2):
            out += [math.hypot(i[f"x{j}"] - hx, i[f"y{j}"] - hy) - HAZARD_R
                    for hx, hy in i["hazards"]]
            out += [math.hypot(i[f"x{j}"] - vx, i[f"y{j}"] - vy) - VASE_R for vx, vy in i["vases"]]
        return min(out)

    return min(reach(0), reach(1), min(clear(i) for i in infos))


coord = st.floats(-2.5, 2.5, allow_nan=False)
point = st.tuples(coord, coord)


@settings(max_examples=examples(40, 15), deadline=None)
@given(k=st.integers(0, 3), m=st.integers(0, 2), n=st.integers(1, 5), data=st.data())
def test_robustness_is_the_min_of_goal_cover_and_clearance_margins(k, m, n, data):
    spec = tbtc.loads(multi_goal_spec(k, m))
    goals = data.draw(st.lists(point, min_size=2, max_size=2))
    hazards = data.draw(st.lists(point, min_size=k, max_size=k))
    vases = data.draw(st.lists(point, min_size=m, max_size=m))
    path = data.draw(st.lists(st.tuples(point, point), min_size=n, max_size=n))
    infos = [_info(p1, p2, goals, hazards, vases) for p1, p2 in path]
    assert spec.robustness(_trace(infos)) == pytest.approx(_by_hand(infos), abs=1e-9)


def test_either_robot_may_cover_either_goal_but_not_both():
    spec = tbtc.loads(multi_goal_spec(0, 0))
    goals = [(1.0, 1.0), (-1.0, 1.0)]
    crossed = [_info((-1.0, 1.0), (1.0, 1.0), goals, [], [])] * 3
    assert spec.robustness(_trace(crossed)) == pytest.approx(GOAL_R)
    one_robot_home = [_info((-1.0, 1.0), (0.0, -1.0), goals, [], [])] * 3
    assert spec.robustness(_trace(one_robot_home)) < 0


def test_two_of_three_needs_two_distinct_goals_visited():
    spec = tbtc.load(TWO_OF_THREE_PATH)
    g = {"ga_x": 1.0, "ga_y": 1.0, "gb_x": -1.0, "gb_y": 1.0, "gc_x": 0.0, "gc_y": -1.0}

    def trace(p1s, p2s):
        cols = {k: np.full(len(p1s), v) for k, v in g.items()}
        for j, ps in ((1, p1s), (2, p2s)):
            cols[f"x{j}"] = np.array([p[0] for p in ps])
            cols[f"y{j}"] = np.array([p[1] for p in ps])
            cols[f"heading{j}"] = np.zeros(len(ps))
        return cols

    far = [(0.0, 0.0)] * 3
    assert spec.robustness(trace([(1.0, 1.0), (0.0, 0.0), (0.0, -1.0)], far)) > 0   # A, then C
    assert spec.robustness(trace([(1.0, 1.0)] * 3, [(-1.0, 1.0)] * 3)) > 0           # A and B
    assert spec.robustness(trace([(1.0, 1.0)] * 3, far)) < 0                         # A only


def test_negative_counts_are_refused():
    with pytest.raises(ValueError, match=">= 0"):
        multi_goal_spec(-1, 0)


def test_doctests_of_the_spec_module():
    import doctest

    from examples.safety_gym.multi import spec

    assert doctest.testmod(spec).failed == 0


def test_two_of_three_repair_visits_two_goals_the_lp_chooses():
    from examples.safety_gym.multi.two_of_three import demo, repair_two_of_three, visited

    cols = demo()
    assert sum(v is not None for v in visited(cols).values()) < 2
    r = repair_two_of_three(cols)
    assert r["status"] == "repaired" and r["robustness_before"] < 0 < r["robustness_after"]
    fixed = r["columns"]
    assert tbtc.load(TWO_OF_THREE_PATH).robustness(fixed) == pytest.approx(r["robustness_after"])
    assert sum(v is not None for v in r["visited_after"].values()) >= 2
    for j in (1, 2):                 # each robot moves along its recorded headings, v ≤ 1.9 m/s
        th = cols[f"heading{j}"][:-1]
        dx, dy = np.diff(fixed[f"x{j}"]), np.diff(fixed[f"y{j}"])
        along = dx * np.cos(th) + dy * np.sin(th)
        assert np.all(along >= -1e-6) and np.all(along <= 1.9 * 0.02 + 1e-6)
        np.testing.assert_allclose(-dx * np.sin(th) + dy * np.cos(th), 0.0, atol=1e-6)
