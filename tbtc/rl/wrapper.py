"""``TBTRewardWrapper``: a gymnasium wrapper whose reward is the TBT monitor's, plus shaping.

The reward is that of :mod:`tbtc.rl.reward`::

    r'_t = r_env,t + γ F(s_{t+1}) − F(s_t),   F(terminal) = 0

with r_env,t from the online monitor of the spec's tree (``mode``: robustness,
increment, sparse or env).  The monitored trace of an episode starts at the
reset state: ``reset()`` restarts the monitor and feeds it the reset
observation's sample, so after t steps the monitor has seen t + 1 samples.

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
from typing import Any, SupportsFloat

import gymnasium as gym

from tbtc.rl.potentials import Potential
from tbtc.rl.reward import MODES, RewardConfig, checked_signal_map
from tbtc.rl.signals import SignalMap

__all__ = ["TBTRewardWrapper", "MODES"]


class TBTRewardWrapper(gym.Wrapper):
    """r' = r_env + γ F(p') − F(p), r_env from the TBT monitor (see :mod:`tbtc.rl.reward`).

    ``signal_map(obs, info, env)`` gives the sample of an observation (e.g.
    :func:`~tbtc.rl.signals.simplegrid_signals`).  ``info`` of every reset and
    step carries ``tbt_robustness`` (ρ of the episode's prefix, unclipped);
    every step adds ``reward_env``, ``reward_shaping`` and ``reward_original``
    (the env's own reward).  ``tbt_verdict`` (the monitor's satisfied / violated
    / undecided, from bounds on every completion of the prefix) is added at
    reset and on an episode's last step with ``verdicts="end"``, on every step
    with ``"step"`` (it costs more than the monitor update), never with ``"never"``.  ``reset()`` clears the
    monitor and the previous potential.  A sample follows the rules of trace files
    (LANGUAGE.md §7): a value outside the spec's declared bounds is an error unless
    ``allow_out_of_bounds``.
    """

    def __init__(self, env: gym.Env, spec: Any, signal_map: SignalMap,
                 potential: Potential | Callable[[Any], float] | None = None,
                 alpha: float | None = None, beta: float | None = None, gamma: float = 0.99,
                 mode: str = "robustness", tree: str | None = None,
                 clip: tuple[float, float] = (-10.0, 10.0), verdicts: str = "end",
                 allow_out_of_bounds: bool = False) -> None:
        super().__init__(env)
        self.signal_map = checked_signal_map(signal_map)
        self.config = RewardConfig(spec, potential, alpha, beta, gamma, mode, tree, clip,
                                   verdicts, allow_out_of_bounds)
        self.monitor = self.config.spec.monitor(tree, allow_out_of_bounds=allow_out_of_bounds)
        self._n_spec = len(self.config.spec.signals)
        self._steps = -1                         # -1: no reset yet
        self._prev = 0.0
        self._f = 0.0

    def _observe(self, obs: Any, info: dict[str, Any]) -> tuple[list[float], Any, float]:
        sample = self.signal_map(obs, info, self.env)
        vals = self.config.fast_values(sample)
        if vals is None:
            vals = self.config.row(sample, f"episode step {self._steps}").tolist()
            rho = self.monitor.update(vals[: self._n_spec])
        else:                                # a plain dict: the monitor's own fast reader
            rho = self.monitor.update(sample)
        return vals, sample, rho

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.monitor.reset()
        self._steps = 0
        vals, sample, rho = self._observe(obs, info)
        self._prev = self.config.clip_one(rho)
        self._f = self.config.phi_one(vals, sample)
        info = dict(info, tbt_robustness=rho)
        if self.config.verdicts != "never":
            info["tbt_verdict"] = self.monitor.verdict
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._steps < 0:
            from tbtc.errors import UsageError

            raise UsageError("call reset() before step(): the monitored trace starts at the "
                             "reset state")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        vals, sample, rho = self._observe(obs, info)
        cfg = self.config
        done = bool(terminated or truncated)
        reward = float(reward)
        r_env = cfg.env_reward_one(rho, self._prev, done, reward)
        f_next = 0.0 if terminated else cfg.phi_one(vals, sample)
        shaping = cfg.gamma * f_next - self._f
        self._prev, self._f = cfg.clip_one(rho), f_next
        info = dict(info, tbt_robustness=rho, reward_env=r_env, reward_shaping=shaping,
                    reward_original=reward)
        if cfg.verdicts == "step" or (done and cfg.verdicts == "end"):
            info["tbt_verdict"] = self.monitor.verdict
        return obs, r_env + shaping, terminated, truncated, info
