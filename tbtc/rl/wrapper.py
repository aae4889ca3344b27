"""``TBTRewardWrapper``: the monitor's reward, gymnasium's ClipReward and shaping in one call.

A convenience that composes three small wrappers, innermost first::

    MonitorReward(env, spec, signal_map, mode)     r = MODES[mode](ρ_{t+1}, ρ_t, ...)
    ClipReward(·, lo, hi)                          robustness mode only: clip(ρ_{t+1})
    PotentialShaping(·, potential, signal_map)     only with a potential: + γF(s') − F(s)

so that r'_t = r_env,t + γ F(s_{t+1}) − F(s_t), F(terminal) = 0, with r_env,t
clip(ρ_{t+1}) (``robustness``), clip(ρ_{t+1}) − clip(ρ_t) (``increment``, ``clip``
is the monitor's ``rho_range``), 1[ρ_T > 0] at the episode's end (``sparse``)
or the env's reward (``env``).  Compose them yourself for anything else (e.g.
ClipReward outermost, to clip the shaped reward).

``ClipReward`` is gymnasium's (``gymnasium.wrappers.ClipReward`` from 1.0,
``gymnasium.experimental.wrappers.ClipRewardV0`` in 0.27–0.29, the same wrapper).

>>> import gymnasium as gym, tbtc
>>> from tbtc.rl.signals import xy_signals
>>> spec = tbtc.loads("signal x, y : real\\ntbt main = F x > 0.5")
>>> env = TBTRewardWrapper(gym.make("MountainCarContinuous-v0"), spec, xy_signals(0, 1))
>>> obs, info = env.reset(seed=0)
>>> round(info["tbt_robustness"], 4) == round(float(obs[0]) - 0.5, 4)
True
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from tbtc.online import Monitor
from tbtc.rl.monitor_reward import MonitorReward
from tbtc.rl.potentials import Potential
from tbtc.rl.reward import Parts, compose
from tbtc.rl.shaping import PotentialShaping
from tbtc.rl.signals import SignalMap

try:
    from gymnasium.wrappers import ClipReward
except ImportError:                 # gymnasium < 1.0 (0.28 in Safety-Gymnasium): experimental
    from gymnasium.experimental.wrappers import ClipRewardV0 as ClipReward

__all__ = ["TBTRewardWrapper", "ClipReward", "PARTS"]

PARTS = Parts(MonitorReward, ClipReward, PotentialShaping)


class TBTRewardWrapper(gym.Wrapper):
    """MonitorReward, then ClipReward (robustness mode), then PotentialShaping (see the module).

    ``info`` gets ``tbt_robustness`` and ``tbt_verdict`` (at reset and steps),
    ``tbt_reward`` (the monitor's reward before clipping) and ``env_reward`` (the
    env's own) from :class:`~tbtc.rl.monitor_reward.MonitorReward`, and with a
    potential ``shaping_reward`` from :class:`~tbtc.rl.shaping.PotentialShaping`.
    ``monitor_reward`` and ``shaping`` (``None`` without a potential) are the parts.
    """

    def __init__(self, env: gym.Env, spec: Any, signal_map: SignalMap,
                 potential: Potential | Callable[[Any], float] | None = None,
                 gamma: float = 0.99, mode: str = "robustness", tree: str | None = None,
                 clip: tuple[float, float] = (-10.0, 10.0), verdicts: str = "end",
                 allow_out_of_bounds: bool = False) -> None:
        self.monitor_reward, self.shaping, outer = compose(
            PARTS, env, spec, signal_map, potential, gamma, mode, tree, clip, verdicts,
            allow_out_of_bounds)
        super().__init__(outer)

    @property
    def monitor(self) -> Monitor:
        """The online monitor of the episode's trace."""
        return self.monitor_reward.monitor
