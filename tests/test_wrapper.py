"""TBTRewardWrapper (tbtc.rl.wrapper): MonitorReward, gymnasium's ClipReward and PotentialShaping
composed give the reward of the one combined wrapper tbtc had before."""
from __future__ import annotations

import math

import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from rl_walk import POT, SPEC, Walk, combined_reward, episode, gym

import tbtc.rl
from tbtc.errors import UsageError
from tbtc.rl import MODES, xy_signals
from tbtc.rl.monitor_reward import MonitorReward
from tbtc.rl.shaping import PotentialShaping
from tbtc.rl.wrapper import ClipReward, TBTRewardWrapper

actions = st.lists(st.integers(0, 3), max_size=12)


def _by_hand(mode: str, gamma: float, clip: tuple[float, float], shaped: bool) -> gym.Env:
    env: gym.Env = MonitorReward(Walk(8), SPEC, xy_signals(0, 1), mode, rho_range=clip)
    if mode == "robustness":
        env = ClipReward(env, *clip)
    return PotentialShaping(env, POT, xy_signals(0, 1), gamma) if shaped else env


@settings(max_examples=examples(100, 20), deadline=None)
@given(actions, st.sampled_from(list(MODES)), st.booleans(), st.sampled_from([0.5, 0.9, 1.0]),
       st.sampled_from([(-2.0, 2.0), (-10.0, 10.0), (-0.5, 3.0)]))
def test_monitor_reward_then_shaping_equals_the_combined_wrapper_on_every_episode(
        acts, mode, shaped, gamma, clip):
    want = None
    for env in (TBTRewardWrapper(Walk(8), SPEC, xy_signals(0, 1), POT if shaped else None,
                                 gamma, mode, clip=clip), _by_hand(mode, gamma, clip, shaped)):
        steps = episode(env, acts)
        want = want or combined_reward(mode, steps, gamma, clip, shaped)
        got = [float(s[1]) for s in steps[1:]]
        assert got == pytest.approx(want, abs=1e-12)


def test_info_names_what_it_holds():
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), POT, mode="robustness",
                           clip=(-1.0, 1.0))
    _, info = env.reset()
    assert info["tbt_robustness"] == -math.inf and info["tbt_verdict"] == "undecided"
    _, r, *_, info = env.step(0)                    # ρ = −1.5, clipped to −1
    assert info["tbt_reward"] == info["tbt_robustness"] == -1.5 and info["env_reward"] == -0.25
    assert r == pytest.approx(-1.0 + info["shaping_reward"])
    plain = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), mode="env")
    plain.reset()
    _, r, *_, info = plain.step(0)
    assert "shaping_reward" not in info and r == info["tbt_reward"] == -0.25
    assert plain.shaping is None and plain.monitor is plain.monitor_reward.monitor


def test_clip_reward_is_gymnasiums_own():
    assert tbtc.rl.ClipReward is ClipReward
    assert ClipReward.__module__.startswith("gymnasium.")


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "dense"}, "mode must be one of"),
    ({"gamma": 1.5}, r"must be in \[0, 1\]"),
    ({"clip": (1.0, -1.0)}, "lo < hi"),
    ({"clip": (-math.inf, 1.0)}, "finite range"),
    ({"potential": 3}, "potential must be"),
    ({"tree": "nope"}, "no tree called `nope`"),
    ({"verdicts": "always"}, "verdicts must be one of"),
])
def test_bad_arguments_say_why(kwargs, match):
    with pytest.raises(UsageError, match=match):
        TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), **kwargs)


def test_step_before_reset_is_an_error():
    with pytest.raises(UsageError, match="call reset"):
        TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), POT).step(0)


def test_callable_potential_and_env_mode():
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), potential=lambda s: s["x"],
                           gamma=1.0, mode="env")
    env.reset()
    _, r, *_, info = env.step(0)
    assert info["shaping_reward"] == 1.0 and r == -0.25 + 1.0
