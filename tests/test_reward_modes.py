"""The reward modes (tbtc.reward_modes): each mode's formula, and the generated gym module's copy
is printed from the same functions."""
from __future__ import annotations

import math

import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.codegen.gym import generate_gym
from tbtc.reward_modes import MODES, shaping, source
from tbtc.rl.reward import clipper

values = st.one_of(st.floats(-20, 20), st.sampled_from([math.inf, -math.inf]))


@settings(max_examples=examples(300, 40), deadline=None)
@given(values, values, st.booleans(), st.floats(-5, 5), st.floats(-10, -0.5), st.floats(0.5, 10))
def test_each_mode_is_its_formula_and_an_increment_telescopes(rho, prev, done, r, lo, hi):
    bound = clipper(lo, hi)
    clip = min(max(rho, lo), hi)
    assert MODES["robustness"](rho, prev, done, r, bound) == clip
    assert MODES["increment"](rho, prev, done, r, bound) == clip - min(max(prev, lo), hi)
    assert MODES["sparse"](rho, prev, done, r, bound) == (float(rho > 0) if done else 0.0)
    assert MODES["env"](rho, prev, done, r, bound) == r
    # a sum of increments is bound(last) − bound(first), finite even from ρ = −∞
    steps = [-math.inf, prev, rho]
    total = sum(MODES["increment"](b, a, False, 0.0, bound) for a, b in zip(steps, steps[1:]))
    assert total == pytest.approx(clip - lo)


def test_shaping_is_gamma_f_next_minus_f_and_zero_potential_at_a_terminal_state():
    assert shaping(0.5, 1.0, 4.0, False) == 1.0
    assert shaping(0.5, 1.0, 4.0, True) == -1.0


def test_the_generated_module_prints_the_same_functions():
    spec = tbtc.loads("signal x : real\ntbt main = F x > 2")
    src = generate_gym(spec)
    assert source() in src and "import tbtc" not in src
    ns: dict = {}
    exec(compile(src, "<gym>", "exec"), ns)              # noqa: S102 - our own output
    bound = clipper(-1.0, 1.0)
    for name, fn in MODES.items():
        for args in [(0.5, -math.inf, True, 2.0), (-3.0, 0.25, False, -1.0)]:
            assert ns["MODES"][name](*args, bound) == fn(*args, bound)
    assert ns["shaping"](0.9, 1.0, 2.0, False) == shaping(0.9, 1.0, 2.0, False)


@pytest.mark.parametrize("mode", list(MODES))
def test_the_generated_gym_wrapper_equals_tbt_reward_wrapper_with_the_same_info_keys(mode):
    pytest.importorskip("gymnasium", reason="the gym target needs gymnasium")
    from rl_walk import SPEC, Walk, F

    from tbtc.rl import TBTRewardWrapper, xy_signals

    ns: dict = {}
    exec(compile(generate_gym(SPEC), "<gym>", "exec"), ns)       # noqa: S102 - our own output
    signal_map, potential = xy_signals(0, 1), (lambda s: F([s["x"], s["y"]]))
    ours = ns["TBTReward"](Walk(5), signal_map, mode=mode, potential=potential, gamma=0.9,
                           clip=(-2.0, 2.0))
    theirs = TBTRewardWrapper(Walk(5), SPEC, signal_map, potential=potential, gamma=0.9,
                              mode=mode, clip=(-2.0, 2.0))
    assert ours.reset()[1]["tbt_robustness"] == theirs.reset()[1]["tbt_robustness"]
    keys = ("tbt_robustness", "tbt_reward", "env_reward", "shaping_reward")
    for action in [0, 2, 0, 3, 0, 0, 1]:
        got, want = ours.step(action), theirs.step(action)
        assert got[1] == pytest.approx(want[1], abs=1e-12) and got[2:4] == want[2:4]
        assert {k: got[4][k] for k in keys} == pytest.approx({k: want[4][k] for k in keys})
        assert not {"reward_env", "reward_shaping", "reward_original"} & set(got[4])
        if got[2] or got[3]:
            break
