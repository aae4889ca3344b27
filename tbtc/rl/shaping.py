"""``PotentialShaping``: potential-based reward shaping around any gymnasium env.

For a step s_t → s_{t+1} with reward r_t (the env's, or an inner wrapper's)::

    r'_t = r_t + γ F(s_{t+1}) − F(s_t),     F(s_{t+1}) = 0 when s_{t+1} is terminal

(Ng, Harada and Russell 1999: the optimal policy is unchanged; a truncated
episode's last state keeps its potential).  F is read at the sample the signal
map returns: a :class:`~tbtc.rl.potentials.Potential` at the sample's pose, or
any callable ``sample -> float``.  The term is :func:`tbtc.reward_modes.shaping`.

>>> import gymnasium as gym
>>> from tbtc.rl.signals import xy_signals
>>> env = PotentialShaping(gym.make("MountainCarContinuous-v0"), lambda s: 10 * s["x"],
...                        xy_signals(0, 1), gamma=1.0)
>>> obs, _ = env.reset(seed=0)
>>> nxt, r, *_, info = env.step([1.0])
>>> round(info["shaping_reward"], 9) == round(10 * float(nxt[0] - obs[0]), 9)
True
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, SupportsFloat

import gymnasium as gym

from tbtc.errors import UsageError
from tbtc.reward_modes import SHAPING_REWARD, shaping
from tbtc.rl.potentials import Potential
from tbtc.rl.reward import SamplePotential, checked_gamma, checked_signal_map
from tbtc.rl.signals import SignalMap

__all__ = ["PotentialShaping"]


class PotentialShaping(gym.Wrapper):
    """r' = r + γ F(s') − F(s), F(terminal) = 0 (see the module).

    ``info`` of every step gets ``shaping_reward`` = γ F(s') − F(s).  ``reset()``
    reads F at the reset state.
    """

    def __init__(self, env: gym.Env,
                 potential: Potential | Callable[[Mapping[str, Any]], float],
                 signal_map: SignalMap, gamma: float = 0.99) -> None:
        super().__init__(env)
        self.potential = SamplePotential(potential)
        self.signal_map = checked_signal_map(signal_map)
        self.gamma = checked_gamma(gamma)
        self._f: float | None = None             # None: no reset yet
        self._steps = 0

    def _where(self) -> str:
        return f"episode step {self._steps}"

    def _phi(self, obs: Any, info: dict[str, Any]) -> float:
        return self.potential(self.signal_map(obs, info, self.env), self._where)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._steps = 0
        self._f = self._phi(obs, info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._f is None:
            raise UsageError("call reset() before step(): shaping reads F at the reset state")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        f_next = 0.0 if terminated else self._phi(obs, info)
        term = shaping(self.gamma, self._f, f_next, terminated)
        self._f = f_next
        info = dict(info, **{SHAPING_REWARD: term})
        return obs, float(reward) + term, terminated, truncated, info
