"""The vector twins (tbtc.rl.vec_wrapper) on SB3 vector envs: each equals one scalar wrapper
per sub-env, episode ends and auto-resets included."""
from __future__ import annotations

import numpy as np
import pytest
from rl_walk import POT, SPEC, F, Walk, rho

pytest.importorskip("stable_baselines3", reason="the vector twins need stable-baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from tbtc.errors import TraceError, UsageError  # noqa: E402
from tbtc.rl import MODES, xy_signals  # noqa: E402
from tbtc.rl.monitor_reward import MonitorReward  # noqa: E402
from tbtc.rl.shaping import PotentialShaping  # noqa: E402
from tbtc.rl.vec_wrapper import (TBTVecRewardWrapper, VecMonitorReward,  # noqa: E402
                                 VecPotentialShaping)
from tbtc.rl.wrapper import TBTRewardWrapper  # noqa: E402

LENGTHS = [3, 5, 7]
KEYS = ("tbt_robustness", "tbt_reward", "env_reward", "shaping_reward")


def _lockstep(venv, singles, monitor=None, steps: int = 40) -> int:
    """Step the vector env and the scalar envs with the same actions; compare every reward
    and info key; return the number of episode ends."""
    rng = np.random.default_rng(7)
    venv.reset()
    for env in singles:
        env.reset()
    ends = 0
    for _ in range(steps):
        actions = rng.integers(0, 4, size=len(singles))
        _, rewards, dones, infos = venv.step(actions)
        for i, env in enumerate(singles):
            _, r, term, trunc, info = env.step(actions[i])
            assert dones[i] == (term or trunc)
            assert rewards[i] == pytest.approx(float(r), rel=1e-6, abs=1e-6)
            for key in KEYS:
                assert (key in infos[i]) == (key in info)
                if key in info:
                    assert infos[i][key] == pytest.approx(info[key])
            assert infos[i].get("tbt_verdict") == info.get("tbt_verdict")
            if term or trunc:
                ends += 1
                env.reset()
        if monitor is not None:
            assert monitor.value.tolist() == [e.monitor.value for e in singles]
    return ends


def _venv():
    return DummyVecEnv([lambda n=n: Walk(n) for n in LENGTHS])


@pytest.mark.parametrize("mode", MODES)
def test_vec_monitor_reward_equals_one_monitor_reward_per_env(mode):
    verdicts = "step" if mode == "sparse" else "end"
    venv = VecMonitorReward(_venv(), SPEC, xy_signals(0, 1), mode, verdicts=verdicts,
                            rho_range=(-3.0, 3.0))
    singles = [MonitorReward(Walk(n), SPEC, xy_signals(0, 1), mode, verdicts=verdicts,
                             rho_range=(-3.0, 3.0)) for n in LENGTHS]
    assert _lockstep(venv, singles, venv.monitor) >= 6


def test_vec_shaping_equals_one_shaping_per_env():
    venv = VecPotentialShaping(_venv(), POT, xy_signals(0, 1), gamma=0.9)
    singles = [PotentialShaping(Walk(n), POT, xy_signals(0, 1), gamma=0.9) for n in LENGTHS]
    assert _lockstep(venv, singles) >= 6


@pytest.mark.parametrize("mode", MODES)
def test_vec_wrapper_equals_one_wrapper_per_env(mode):
    kwargs = dict(potential=POT, gamma=0.9, mode=mode, clip=(-3.0, 3.0))
    kwargs["verdicts"] = "step" if mode == "sparse" else "end"
    venv = TBTVecRewardWrapper(_venv(), SPEC, xy_signals(0, 1), **kwargs)
    singles = [TBTRewardWrapper(Walk(n), SPEC, xy_signals(0, 1), **kwargs) for n in LENGTHS]
    assert _lockstep(venv, singles, venv.monitor) >= 6


def test_vec_wrapper_reads_the_terminal_observation():
    venv = TBTVecRewardWrapper(DummyVecEnv([lambda: Walk(10)]), SPEC, xy_signals(0, 1),
                               potential=POT, mode="sparse")
    venv.reset()
    for a in (0, 0):
        venv.step(np.array([a]))
    obs, rewards, dones, infos = venv.step(np.array([0]))     # reaches (3, 0): terminated
    assert dones[0] and obs[0].tolist() == [0.0, 0.0]
    assert infos[0]["tbt_robustness"] == rho([[0, 0], [1, 0], [2, 0], [3, 0]]) > 0
    assert infos[0]["tbt_reward"] == 1.0
    assert infos[0]["shaping_reward"] == pytest.approx(0.0 - F([2, 0]))
    assert venv.monitor.lengths.tolist() == [1]           # restarted at the reset state


def test_errors_name_the_env():
    with pytest.raises(UsageError, match="call reset"):
        TBTVecRewardWrapper(DummyVecEnv([lambda: Walk(10)]), SPEC, xy_signals(0, 1)).step(
            np.array([0]))
    with pytest.raises(UsageError, match="call reset"):
        VecPotentialShaping(DummyVecEnv([lambda: Walk(10)]), POT, xy_signals(0, 1)).step(
            np.array([0]))
    bad = VecMonitorReward(_venv(), SPEC, lambda obs, info, env: {"x": 1.0})
    with pytest.raises(TraceError, match="env 0, episode step 0.*no value for signal 'y'"):
        bad.reset()


def test_the_vector_wrapper_is_the_scalar_composition_of_the_vector_twins():
    venv = TBTVecRewardWrapper(_venv(), SPEC, xy_signals(0, 1), potential=POT, mode="robustness")
    env = TBTRewardWrapper(Walk(3), SPEC, xy_signals(0, 1), potential=POT, mode="robustness")

    def chain(w, inner):
        names = []
        while w is not inner:
            names.append(type(w).__name__.removeprefix("Vec"))
            w = getattr(w, "venv", None) or w.env
        return names

    assert chain(venv.venv, venv.monitor_reward.venv) == \
        chain(env.env, env.monitor_reward.env)
    assert chain(env.env, env.monitor_reward.env) == ["PotentialShaping", "ClipReward",
                                                       "MonitorReward"]
