"""MonitorReward (tbtc.rl.monitor_reward): the TBT monitor's reward on a toy walk."""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from rl_walk import MOVES, SPEC, Walk, episode, gym, rho

import tbtc
from tbtc.errors import TraceError, UsageError
from tbtc.rl import MODES, simplegrid_signals, xy_signals
from tbtc.rl.monitor_reward import MonitorReward


@pytest.mark.parametrize("mode", MODES)
def test_each_mode_follows_its_formula(mode):
    env = MonitorReward(Walk(), SPEC, xy_signals("pos"), mode, rho_range=(-2.0, 2.0))
    steps = episode(env, [0, 0, 2, 3, 0, 0])
    poses = [steps[0][0]]
    assert steps[0][4]["tbt_robustness"] == rho(poses) == -math.inf
    for k, (obs, r, term, trunc, info) in enumerate(steps[1:], start=1):
        poses.append(obs)
        now, before = rho(poses), rho(poses[:-1])
        assert info["tbt_robustness"] == now
        want = {"robustness": now,                              # unbounded: ClipReward's job
                "increment": np.clip(now, -2, 2) - np.clip(before, -2, 2),
                "sparse": float(now > 0) if (term or trunc) else 0.0,
                "env": -0.25 * k}[mode]
        assert r == info["tbt_reward"] == pytest.approx(want)
        assert info["env_reward"] == -0.25 * k
        assert ("tbt_verdict" in info) == (term or trunc)


def test_verdicts_option():
    env = MonitorReward(Walk(), SPEC, xy_signals(0, 1), verdicts="step")
    _, info = env.reset()
    assert info["tbt_verdict"] == "undecided"
    steps = episode(env, [0, 0, 0])
    assert all(s[4]["tbt_verdict"] in ("undecided", "satisfied", "violated") for s in steps[1:])
    env = MonitorReward(Walk(), SPEC, xy_signals(0, 1), verdicts="never")
    assert all("tbt_verdict" not in s[4] for s in episode(env, [0, 0, 0]))


def test_reset_restarts_the_monitor_at_the_reset_state():
    env = MonitorReward(Walk(), SPEC, xy_signals(0, 1))
    episode(env, [2, 2, 2])
    assert env.monitor.length == 4                   # the reset sample counts
    obs, info = env.reset()
    assert env.monitor.length == 1
    assert info["tbt_robustness"] == rho([obs])
    *_, info = env.step(0)
    assert info["tbt_robustness"] == rho([obs, obs + MOVES[0]])


class _Map:
    def __init__(self, value):
        self.value = value

    def __call__(self, obs, info, env):
        return self.value


@pytest.mark.parametrize("sample, match", [
    ({"x": 1.0}, "no value for signal 'y'"),
    ({"x": 1.0, "y": [1.0, 2.0]}, "column 'y': must be one number"),
    ({"x": math.nan, "y": 0.0}, "column 'x': NaN is not allowed"),
    ({"x": "a", "y": 0.0}, "column 'x': 'a' is not a number"),
    ({"x": 9.0, "y": 0.0}, "outside the bounds"),
    ([1.0, 2.0], "must return a mapping"),
])
def test_signal_map_errors_name_the_signal(sample, match):
    env = MonitorReward(Walk(), SPEC, _Map(sample))
    with pytest.raises(TraceError, match=match):
        env.reset()


def test_out_of_bounds_samples_are_taken_when_allowed():
    env = MonitorReward(Walk(), SPEC, _Map({"x": 9.0, "y": 0.0}), allow_out_of_bounds=True)
    assert env.reset()[1]["tbt_robustness"] == rho([[9.0, 0.0]])


def test_xy_signal_map_errors_name_the_key():
    env = MonitorReward(Walk(), SPEC, xy_signals("where"))
    with pytest.raises(TraceError, match="'where' is in neither"):
        env.reset()
    with pytest.raises(TraceError, match="outside the observation"):
        MonitorReward(Walk(), SPEC, xy_signals(5, 6)).reset()


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "dense"}, "mode must be one of"),
    ({"rho_range": (1.0, -1.0)}, "lo < hi"),
    ({"rho_range": (-math.inf, 1.0)}, "finite range"),
    ({"tree": "nope"}, "no tree called `nope`"),
    ({"verdicts": "always"}, "verdicts must be one of"),
    ({"signal_map": 3}, "signal_map must be a callable"),
    ({"spec": 3}, "spec must be a tbtc.Spec"),
])
def test_bad_arguments_say_why(kwargs, match):
    args = dict(spec=SPEC, signal_map=xy_signals(0, 1)) | kwargs
    with pytest.raises(UsageError, match=match):
        MonitorReward(Walk(), **args)


def test_step_before_reset_is_an_error():
    with pytest.raises(UsageError, match="call reset"):
        MonitorReward(Walk(), SPEC, xy_signals(0, 1)).step(0)


def test_spec_path_and_env_mode(tmp_path):
    path = tmp_path / "walk.tbt"
    path.write_text("signal x, y : real in [-5, 5]\ntbt main = F x > 2.5\n")
    env = MonitorReward(Walk(), path, xy_signals(0, 1), mode="env")
    env.reset()
    _, r, *_, info = env.step(0)
    assert r == -0.25 and info["tbt_robustness"] == -1.5


def test_simplegrid_signals_decode_column_and_row():
    pytest.importorskip("gym_simplegrid", reason="needs gym-simplegrid")
    spec = tbtc.loads("signal x, y : int in [0, 3]\ntbt main = F (x == 3 and y == 0)")
    env = MonitorReward(gym.make("SimpleGrid-4x4-v0"), spec, simplegrid_signals)
    obs, info = env.reset(seed=1, options={"start_loc": (0, 1), "goal_loc": (2, 2)})
    assert obs == 0 * 4 + 1
    assert info["tbt_robustness"] == -2.0 and env.monitor.length == 1
    obs, r, term, trunc, info = env.step(3)          # RIGHT: (row 0, col 2)
    assert obs == 2 and info["tbt_robustness"] == r == -1.0
    assert simplegrid_signals(obs, info, env) == {"x": 2.0, "y": 0.0}
    assert simplegrid_signals(obs, info, None) == {"x": 2.0, "y": 0.0}   # from info
    assert simplegrid_signals(np.array([1, 3]), {}, None) == {"x": 3.0, "y": 1.0}
    for index in (np.int64(obs), np.array(obs), np.array([obs])):   # the fast path and not
        assert simplegrid_signals(index, info, env) == {"x": 2.0, "y": 0.0}
    assert simplegrid_signals(6, {}, None, ncol=4) == {"x": 2.0, "y": 1.0}


# --------------------------------------------------------------------- plain and careful samples
SPEC_B = tbtc.loads("signal x, y : real in [-5, 5]\nsignal b : bool\n"
                    "tbt main = seq(G y <= 0.5, F (b and x > 2.5))")


class _Frozen(Mapping):
    """A mapping that is not a dict: the monitor reads it by the careful path."""

    def __init__(self, values):
        self._values = values

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)


def _plain_sample(obs, info, env):
    return {"x": float(obs[0]), "y": int(obs[1]), "b": int(obs[0] >= 2)}


def _numpy_sample(obs, info, env):
    return _Frozen({"x": np.float64(obs[0]), "y": np.array(obs[1]), "b": bool(obs[0] >= 2)})


@settings(max_examples=examples(100, 20), deadline=None)
@given(st.lists(st.integers(0, 3), max_size=16), st.sampled_from(list(MODES)))
def test_fast_path_and_validated_samples_give_identical_steps(actions, mode):
    fast = MonitorReward(Walk(8), SPEC_B, _plain_sample, mode, verdicts="step",
                         rho_range=(-2.0, 2.0))
    slow = MonitorReward(Walk(8), SPEC_B, _numpy_sample, mode, verdicts="step",
                         rho_range=(-2.0, 2.0))
    for a, b in zip(episode(fast, actions), episode(slow, actions)):
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        assert a[4].keys() == b[4].keys()
        assert all(a[4][k] == b[4][k] for k in a[4] if k != "pos")
    assert fast.monitor.length == slow.monitor.length


def test_fast_path_rejects_what_the_careful_path_rejects():
    for sample, match in [({"x": 1.0, "y": 0.0, "b": 2}, "column 'b': 2.0 is not a bool"),
                          ({"x": math.inf, "y": 0.0, "b": 0}, "column 'x': inf is not allowed"),
                          ({"x": 1.0, "b": 0}, "no value for signal 'y'")]:
        env = MonitorReward(Walk(), SPEC_B, _Map(sample))
        with pytest.raises(TraceError, match=match):
            env.reset()
