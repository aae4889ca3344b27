"""A short PPO run through the TBT reward wrapper and the logging callback (stable-baselines3)."""
from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="needs gymnasium (tbtc[rl])")
pytest.importorskip("stable_baselines3", reason="needs stable-baselines3 (tbtc[rl])")
torch = pytest.importorskip("torch", reason="stable-baselines3 needs torch (tbtc[rl])")
pytest.importorskip("gym_simplegrid", reason="the grid world is gym-simplegrid")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback, CallbackList  # noqa: E402
from stable_baselines3.common.logger import KVWriter, Logger  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import tbtc  # noqa: E402
from tbtc.rl import Potential, TBTLoggingCallback, TBTRewardWrapper, simplegrid_signals  # noqa: E402
from tbtc.rl.vec_wrapper import TBTVecRewardWrapper  # noqa: E402

SPEC = tbtc.loads("""
signal x, y : int in [0, 3]
let at(cx, cy) = abs(x - cx) + abs(y - cy) < 0.5
tbt main = par[2](F G at(3, 3), G not at(0, 3))
""")
# a repaired demonstration: along the top row, down column 2, then right to the goal
DEMO = {"x": np.array([0, 1, 2, 2, 2, 2, 3.0]), "y": np.array([0, 0, 0, 1, 2, 3, 3.0])}


class FixedStart(gym.Wrapper):
    """Start at the top-left cell, goal at the bottom-right (gym-simplegrid samples them)."""

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"start_loc": 0, "goal_loc": 15})


def make_env():
    return FixedStart(gym.make("SimpleGrid-4x4-v0", max_episode_steps=24))


class Capture(KVWriter):
    def __init__(self) -> None:
        self.records: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.records.append(dict(key_values))


class CheckRewards(BaseCallback):
    """Every reward PPO sees is r_tbt + γF(p') − F(p) as the wrappers report it."""

    def __init__(self) -> None:
        super().__init__()
        self.checked = 0

    def _on_step(self) -> bool:
        for r, info in zip(self.locals["rewards"], self.locals["infos"]):
            assert r == pytest.approx(info["tbt_reward"] + info["shaping_reward"], abs=1e-5)
            self.checked += 1
        return True


@pytest.mark.parametrize("vec", [False, True], ids=["gym-wrapper", "vec-wrapper"])
def test_ppo_runs_through_the_wrapper_and_logs_tbt_keys(vec):
    torch.set_num_threads(1)
    potential = Potential.from_demos([DEMO], metric="manhattan", eps=1.0)
    kwargs = dict(potential=potential, gamma=0.99, mode="increment")
    if vec:
        env = TBTVecRewardWrapper(DummyVecEnv([make_env]), SPEC, simplegrid_signals, **kwargs)
    else:
        env = DummyVecEnv([lambda: TBTRewardWrapper(make_env(), SPEC, simplegrid_signals,
                                                    **kwargs)])
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16]}, verbose=0)
    capture = Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    check = CheckRewards()
    model.learn(total_timesteps=2048, callback=CallbackList([TBTLoggingCallback(), check]))
    assert check.checked >= 2048
    logged = [r for r in capture.records if "tbt/ep_robustness" in r]
    assert logged, "no tbt/ keys were logged"
    last = logged[-1]
    assert -10.0 <= last["tbt/ep_robustness"] <= 10.0
    assert 0.0 <= last["tbt/satisfaction_rate"] <= 1.0 and last["tbt/episodes"] > 0
