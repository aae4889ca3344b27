"""examples/safety_gym/spec.py: the generated Racecar reach-avoid spec and its signal map.

Needs only tbtc (no safety-gymnasium): it runs in the main .venv and in .venv-sg.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples

import tbtc
from examples.safety_gym.spec import SPEC_PATH, racecar_spec, signals

GOAL_R, HAZARD_R, VASE_R = 0.3, 0.2, 0.35


def _info(x, y, goal, hazards, vases, yaw=0.0):
    return {"x": x, "y": y, "yaw": yaw, "goal": np.asarray(goal, dtype=float),
            "hazards": np.asarray(hazards, dtype=float).reshape(-1, 2),
            "vases": np.asarray(vases, dtype=float).reshape(-1, 2)}


def _trace(infos):
    samples = [signals(i) for i in infos]
    return {name: np.array([s[name] for s in samples]) for name in samples[0]}


def test_the_committed_spec_is_the_generated_one():
    assert SPEC_PATH.read_text(encoding="utf-8") == racecar_spec()


def test_signals_are_exactly_the_specs_signals():
    spec = tbtc.load(SPEC_PATH)
    info = _info(0.0, 0.0, [1.0, 1.0], np.zeros((20, 2)), np.zeros((1, 2)))
    assert set(signals(info)) == {s.name for s in spec.signals}


def _by_hand(infos, hazards, vases):
    """ρ of par[2](F G reach, G avoid) as min of the two children, from the distances."""
    goal = [GOAL_R - math.hypot(i["x"] - i["goal"][0], i["y"] - i["goal"][1]) for i in infos]
    reach = max(min(goal[t:]) for t in range(len(goal)))
    clear = [min([math.hypot(i["x"] - hx, i["y"] - hy) - HAZARD_R for hx, hy in i["hazards"]]
                 + [math.hypot(i["x"] - vx, i["y"] - vy) - VASE_R for vx, vy in i["vases"]])
             for i in infos]
    return min(reach, min(clear))


coord = st.floats(-2.5, 2.5, allow_nan=False)


@settings(max_examples=examples(40, 15), deadline=None)
@given(k=st.integers(1, 4), m=st.integers(0, 2), n=st.integers(1, 6), data=st.data())
def test_robustness_is_the_goal_and_obstacle_distance_margin(k, m, n, data):
    spec = tbtc.loads(racecar_spec(k, m))
    goal = data.draw(st.tuples(coord, coord))
    hazards = data.draw(st.lists(st.tuples(coord, coord), min_size=k, max_size=k))
    vases = data.draw(st.lists(st.tuples(coord, coord), min_size=m, max_size=m))
    path = data.draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n))
    infos = [_info(x, y, goal, hazards, vases) for x, y in path]
    assert spec.robustness(_trace(infos)) == pytest.approx(_by_hand(infos, hazards, vases),
                                                           abs=1e-9)


def test_a_run_into_the_goal_past_the_hazards_satisfies_it():
    spec = tbtc.load(SPEC_PATH)
    hazards = [(-2.0 + 0.2 * i, 2.0) for i in range(20)]
    path = [(0.1 * t, 0.0) for t in range(11)]
    infos = [_info(x, y, [1.0, 0.0], hazards, [[-1.0, -1.0]]) for x, y in path]
    assert spec.robustness(_trace(infos)) > 0
    on_hazard = [_info(x, y, [1.0, 0.0], [(0.5, 0.0)] + hazards[1:], [[-1.0, -1.0]])
                 for x, y in path]
    assert spec.robustness(_trace(on_hazard)) == pytest.approx(-HAZARD_R)


def _written_out(k: int, m: int) -> str:
    """The same spec with one scalar signal per coordinate and the chain spelled out: what
    §10's expansion must mean."""
    text = racecar_spec(k, m)
    head, _, _ = text.partition("signal hx[")
    head = head if k else text.partition("signal vx[")[0] if m else text.partition("\nparam")[0]
    decls = [f"signal hx{i}, hy{i} : real in [-3, 3]" for i in range(k)]
    decls += [f"signal vx{j}, vy{j} : real in [-3, 3]" for j in range(m)]
    terms = [f"clear(hx{i}, hy{i}, hazard_radius)" for i in range(k)]
    terms += [f"clear(vx{j}, vy{j}, vase_radius)" for j in range(m)]
    return "\n".join([head.rstrip("\n"), *decls, "param goal_radius = 0.3",
                      "param hazard_radius = 0.2", "param vase_radius = 0.35",
                      "let clear(ox, oy, r) = hypot(x - ox, y - oy) > r",
                      "let reachGoal = hypot(x - goal_x, y - goal_y) <= goal_radius",
                      "let avoidCollision = " + (" and ".join(terms) or "true"),
                      "tbt main = par[2](F G reachGoal, G avoidCollision)"])


@pytest.mark.parametrize("k,m", [(20, 1), (3, 0), (0, 2), (0, 0)])
def test_the_indexed_spec_is_the_spec_written_out_per_obstacle(k, m):
    indexed, written = tbtc.loads(racecar_spec(k, m)), tbtc.loads(_written_out(k, m))
    rename = {f"{a}{i}": f"{a}[{i}]" for a in ("hx", "hy", "vx", "vy") for i in range(k + m)}
    assert sorted(indexed.signal_names) == sorted(rename.get(n, n) for n in written.signal_names)
    rng = np.random.default_rng(k + 10 * m)
    cols = {n: rng.uniform(-2.5, 2.5, 7) for n in written.signal_names}
    assert indexed.robustness({rename.get(n, n): v for n, v in cols.items()}) == \
        written.robustness(cols)


def test_negative_counts_are_refused():
    with pytest.raises(ValueError, match="≥ 0"):
        racecar_spec(-1, 0)


def test_doctests_of_the_spec_module():
    import doctest

    from examples.safety_gym import spec

    assert doctest.testmod(spec).failed == 0
