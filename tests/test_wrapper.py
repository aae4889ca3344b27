"""The TBT reward wrappers (tbtc.rl.wrapper, tbtc.rl.vec_wrapper) on toy environments."""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

gym = pytest.importorskip("gymnasium", reason="the reward wrappers need gymnasium (tbtc[rl])")

import tbtc  # noqa: E402
from tbtc.errors import TraceError, UsageError  # noqa: E402
from tbtc.eval.reference import robustness as reference  # noqa: E402
from tbtc.rl import MODES, Potential, simplegrid_signals, xy_signals  # noqa: E402
from tbtc.rl.wrapper import TBTRewardWrapper  # noqa: E402

SPEC = tbtc.loads("signal x, y : real in [-5, 5]\n"
                  "tbt main = seq(G y <= 0.5, F x > 2.5)")
MOVES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
DEMO = [{"x": np.array([0.0, 1.0, 2.0, 3.0]), "y": np.array([0.0, 0.0, 0.0, 0.0])}]
POT = Potential.from_demos(DEMO, eps=0.5, alpha=0.7, beta=0.3)


class Walk(gym.Env):
    """A walk on the integer plane from (0, 0); the goal (3, 0) terminates, max_steps truncates."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (2,), np.float64)
    action_space = gym.spaces.Discrete(4)

    def __init__(self, max_steps: int = 6) -> None:
        self.max_steps = max_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.p, self.t = np.zeros(2), 0
        return self.p.copy(), {"pos": self.p.copy()}

    def step(self, action):
        self.p = np.clip(self.p + MOVES[int(action)], -5.0, 5.0)
        self.t += 1
        terminated = bool((self.p == [3.0, 0.0]).all())
        truncated = self.t >= self.max_steps and not terminated
        return self.p.copy(), -0.25 * self.t, terminated, truncated, {"pos": self.p.copy()}


def F(p) -> float:
    """α exp(−d) − β 1[d > ε] with d by brute force, independent of the KD-tree."""
    demo = np.stack([DEMO[0]["x"], DEMO[0]["y"]], axis=1)
    d = float(np.sqrt(((demo - np.asarray(p)) ** 2).sum(axis=1)).min())
    return 0.7 * math.exp(-d) - 0.3 * (d > 0.5)


def _rho(xs: list) -> float:
    arr = np.array(xs)
    return reference(SPEC.tree(), {"x": arr[:, 0], "y": arr[:, 1]})


def _episode(env, actions):
    obs, info = env.reset(seed=0)
    out = [(obs, None, False, False, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("mode", MODES)
def test_shaping_is_gamma_f_next_minus_f_and_f_of_a_terminal_state_is_zero(mode):
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), potential=POT, gamma=0.9, mode=mode)
    steps = _episode(env, [0, 2, 3, 0, 0, 1])      # ends at the goal (3, 0): terminated
    assert steps[-1][2]
    for (p, *_), (q, r, term, _, info) in zip(steps, steps[1:]):
        want = 0.9 * (0.0 if term else F(q)) - F(p)
        assert info["reward_shaping"] == pytest.approx(want, abs=1e-12)
        assert r - info["reward_env"] == pytest.approx(want, abs=1e-12)


def test_truncated_last_state_keeps_its_potential():
    env = TBTRewardWrapper(Walk(max_steps=2), SPEC, xy_signals(0, 1), potential=POT, gamma=0.5)
    steps = _episode(env, [2, 2])
    (p, *_), (q, _, term, trunc, info) = steps[-2], steps[-1]
    assert trunc and not term
    assert info["reward_shaping"] == pytest.approx(0.5 * F(q) - F(p))


@pytest.mark.parametrize("mode", MODES)
def test_each_mode_follows_its_formula(mode):
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals("pos"), mode=mode, clip=(-2.0, 2.0))
    steps = _episode(env, [0, 0, 2, 3, 0, 0])
    poses = [steps[0][0]]
    assert steps[0][4]["tbt_robustness"] == _rho(poses)
    for k, (obs, r, term, trunc, info) in enumerate(steps[1:], start=1):
        poses.append(obs)
        rho, before = _rho(poses), _rho(poses[:-1])
        assert info["tbt_robustness"] == rho and info["reward_shaping"] == 0.0
        want = {"robustness": np.clip(rho, -2, 2),
                "increment": np.clip(rho, -2, 2) - np.clip(before, -2, 2),
                "sparse": float(rho > 0) if (term or trunc) else 0.0,
                "env": -0.25 * k}[mode]
        assert r == info["reward_env"] == pytest.approx(want)
        assert info["reward_original"] == -0.25 * k
        assert ("tbt_verdict" in info) == (term or trunc)


def test_verdicts_option():
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), verdicts="step")
    _, info = env.reset()
    assert info["tbt_verdict"] == "undecided"
    steps = _episode(env, [0, 0, 0])
    assert all(s[4]["tbt_verdict"] in ("undecided", "satisfied", "violated") for s in steps[1:])
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), verdicts="never")
    assert all("tbt_verdict" not in s[4] for s in _episode(env, [0, 0, 0]))


def test_reset_restarts_the_monitor_at_the_reset_state():
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), potential=POT)
    _episode(env, [2, 2, 2])
    assert env.monitor.length == 4                   # the reset sample counts
    obs, info = env.reset()
    assert env.monitor.length == 1
    assert info["tbt_robustness"] == _rho([obs])
    _, r, *_ , info = env.step(0)
    assert info["tbt_robustness"] == _rho([obs, obs + MOVES[0]])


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
    ([1.0, 2.0], "must return a mapping"),
])
def test_signal_map_errors_name_the_signal(sample, match):
    env = TBTRewardWrapper(Walk(), SPEC, _Map(sample))
    with pytest.raises(TraceError, match=match):
        env.reset()


def test_xy_signal_map_errors_name_the_key():
    env = TBTRewardWrapper(Walk(), SPEC, xy_signals("where"))
    with pytest.raises(TraceError, match="'where' is in neither"):
        env.reset()
    with pytest.raises(TraceError, match="outside the observation"):
        TBTRewardWrapper(Walk(), SPEC, xy_signals(5, 6)).reset()


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "dense"}, "mode must be one of"),
    ({"gamma": 1.5}, r"must be in \[0, 1\]"),
    ({"clip": (1.0, -1.0)}, "lo < hi"),
    ({"clip": (-math.inf, 1.0)}, "finite range"),
    ({"alpha": 0.5}, "weight the terms of a tbtc.rl.Potential"),
    ({"potential": 3}, "potential must be"),
    ({"tree": "nope"}, "no tree called `nope`"),
    ({"verdicts": "always"}, "verdicts must be one of"),
])
def test_bad_arguments_say_why(kwargs, match):
    with pytest.raises(UsageError, match=match):
        TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1), **kwargs)


def test_step_before_reset_is_an_error():
    with pytest.raises(UsageError, match="call reset"):
        TBTRewardWrapper(Walk(), SPEC, xy_signals(0, 1)).step(0)


def test_callable_potential_and_spec_path(tmp_path):
    path = tmp_path / "walk.tbt"
    path.write_text("signal x, y : real in [-5, 5]\ntbt main = F x > 2.5\n")
    env = TBTRewardWrapper(Walk(), path, xy_signals(0, 1), potential=lambda s: s["x"],
                           gamma=1.0, mode="env")
    env.reset()
    _, r, *_, info = env.step(0)
    assert info["reward_shaping"] == 1.0 and r == -0.25 + 1.0


def test_simplegrid_signals_decode_column_and_row():
    pytest.importorskip("gym_simplegrid", reason="needs gym-simplegrid")
    spec = tbtc.loads("signal x, y : int in [0, 3]\ntbt main = F (x == 3 and y == 0)")
    env = TBTRewardWrapper(gym.make("SimpleGrid-4x4-v0"), spec, simplegrid_signals,
                           mode="robustness")
    obs, info = env.reset(seed=1, options={"start_loc": (0, 1), "goal_loc": (2, 2)})
    assert obs == 0 * 4 + 1
    assert info["tbt_robustness"] == -2.0 and env.monitor.length == 1
    obs, r, term, trunc, info = env.step(3)          # RIGHT: (row 0, col 2)
    assert obs == 2 and info["tbt_robustness"] == -1.0
    assert simplegrid_signals(obs, info, env) == {"x": 2.0, "y": 0.0}
    assert simplegrid_signals(obs, info, None) == {"x": 2.0, "y": 0.0}   # from info
    assert simplegrid_signals(np.array([1, 3]), {}, None) == {"x": 3.0, "y": 1.0}
    for index in (np.int64(obs), np.array(obs), np.array([obs])):   # the fast path and not
        assert simplegrid_signals(index, info, env) == {"x": 2.0, "y": 0.0}
    assert simplegrid_signals(6, {}, None, ncol=4) == {"x": 2.0, "y": 1.0}


# --------------------------------------------------------------------- the per-step fast path
SPEC_B = tbtc.loads("signal x, y : real in [-5, 5]\nsignal b : bool\n"
                    "tbt main = seq(G y <= 0.5, F (b and x > 2.5))")


class _Frozen(Mapping):
    """A mapping that is not a dict: the wrapper validates it through RewardConfig.row."""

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
@given(st.lists(st.integers(0, 3), max_size=16), st.sampled_from(MODES), st.booleans())
def test_fast_path_and_validated_samples_give_identical_steps(actions, mode, shaped):
    kwargs = dict(potential=POT if shaped else None, mode=mode, gamma=0.9, clip=(-2.0, 2.0),
                  verdicts="step")
    fast = TBTRewardWrapper(Walk(8), SPEC_B, _plain_sample, **kwargs)
    slow = TBTRewardWrapper(Walk(8), SPEC_B, _numpy_sample, **kwargs)
    obs = fast.reset()[0]
    assert fast.config.fast_values(_plain_sample(obs, {}, None)) is not None
    assert slow.config.fast_values(_numpy_sample(obs, {}, None)) is None
    for a, b in zip(_episode(fast, actions), _episode(slow, actions)):
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        assert a[4].keys() == b[4].keys()
        assert all(a[4][k] == b[4][k] for k in a[4] if k != "pos")
    assert fast.monitor.length == slow.monitor.length


def test_fast_path_rejects_what_row_rejects():
    for sample, match in [({"x": 1.0, "y": 0.0, "b": 2}, "column 'b': 2.0 is not a bool"),
                          ({"x": math.inf, "y": 0.0, "b": 0}, "column 'x': inf is not allowed"),
                          ({"x": 1.0, "b": 0}, "no value for signal 'y'")]:
        env = TBTRewardWrapper(Walk(), SPEC_B, _Map(sample))
        with pytest.raises(TraceError, match=match):
            env.reset()


# --------------------------------------------------------------------- the VecEnv wrapper
@pytest.mark.parametrize("mode", MODES)
def test_vec_wrapper_equals_one_wrapper_per_env(mode):
    pytest.importorskip("stable_baselines3", reason="TBTVecRewardWrapper needs SB3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tbtc.rl.vec_wrapper import TBTVecRewardWrapper

    lengths = [3, 5, 7]
    kwargs = dict(potential=POT, gamma=0.9, mode=mode, clip=(-3.0, 3.0))
    kwargs["verdicts"] = "step" if mode == "sparse" else "end"
    venv = TBTVecRewardWrapper(DummyVecEnv([lambda n=n: Walk(n) for n in lengths]), SPEC,
                               xy_signals(0, 1), **kwargs)
    singles = [TBTRewardWrapper(Walk(n), SPEC, xy_signals(0, 1), **kwargs) for n in lengths]
    rng = np.random.default_rng(7)
    venv.reset()
    for env in singles:
        env.reset()
    ends = 0
    for _ in range(40):
        actions = rng.integers(0, 4, size=len(lengths))
        _, rewards, dones, infos = venv.step(actions)
        for i, env in enumerate(singles):
            _, r, term, trunc, info = env.step(actions[i])
            assert dones[i] == (term or trunc)
            assert rewards[i] == pytest.approx(r, rel=1e-6, abs=1e-6)
            for key in ("tbt_robustness", "reward_env", "reward_shaping"):
                assert infos[i][key] == pytest.approx(info[key])
            assert infos[i].get("tbt_verdict") == info.get("tbt_verdict")
            if term or trunc:
                ends += 1
                _, info = env.reset()
        assert venv.monitor.value.tolist() == [e.monitor.value for e in singles]
    assert ends >= 6


def test_vec_wrapper_reads_the_terminal_observation():
    pytest.importorskip("stable_baselines3", reason="TBTVecRewardWrapper needs SB3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tbtc.rl.vec_wrapper import TBTVecRewardWrapper

    venv = TBTVecRewardWrapper(DummyVecEnv([lambda: Walk(10)]), SPEC, xy_signals(0, 1),
                               potential=POT, mode="sparse")
    venv.reset()
    for a in (0, 0):
        venv.step(np.array([a]))
    obs, rewards, dones, infos = venv.step(np.array([0]))     # reaches (3, 0): terminated
    assert dones[0] and obs[0].tolist() == [0.0, 0.0]
    assert infos[0]["tbt_robustness"] == _rho([[0, 0], [1, 0], [2, 0], [3, 0]]) > 0
    assert infos[0]["reward_env"] == 1.0
    assert infos[0]["reward_shaping"] == pytest.approx(0.0 - F([2, 0]))
    assert venv.monitor.lengths.tolist() == [1]           # restarted at the reset state
    with pytest.raises(UsageError, match="call reset"):
        TBTVecRewardWrapper(DummyVecEnv([lambda: Walk(10)]), SPEC, xy_signals(0, 1)).step(
            np.array([0]))
