"""``MonitorReward``: a gymnasium wrapper whose reward is the TBT monitor's.

The monitored trace of an episode starts at the reset state: ``reset()``
restarts the monitor and feeds it the reset observation's sample, so after t
steps the monitor has seen t + 1 samples and ρ_t is the robustness of that
prefix.  A step's reward is ``MODES[mode](ρ_{t+1}, ρ_t, done, r_t, bound)`` of
:mod:`tbtc.reward_modes` (robustness, increment, sparse or env).

ρ may be ±∞ on a short prefix.  In ``robustness`` mode the reward is ρ itself:
put gymnasium's ``ClipReward`` around the wrapper for a finite one.  An
increment bounds ρ into ``rho_range`` *before* the difference (see
:mod:`tbtc.reward_modes` for why), so that an episode's sum telescopes to
clip(ρ_T) − clip(ρ_0).

>>> import gymnasium as gym, tbtc
>>> from tbtc.rl.signals import xy_signals
>>> spec = tbtc.loads("signal x, y : real\\ntbt main = F x > 0.5")
>>> env = MonitorReward(gym.make("MountainCarContinuous-v0"), spec, xy_signals(0, 1))
>>> obs, info = env.reset(seed=0)
>>> round(info["tbt_robustness"], 4) == round(float(obs[0]) - 0.5, 4)
True
>>> obs, r, *_, info = env.step([1.0])
>>> r == info["tbt_reward"] == info["tbt_robustness"] and "env_reward" in info
True
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym

from tbtc.errors import TraceError, UsageError
from tbtc.reward_modes import MODES, TBT_ROBUSTNESS, step_info
from tbtc.rl.reward import (checked_mode, checked_range, checked_signal_map, checked_verdicts,
                            clipper, load_spec, unbounded)
from tbtc.rl.signals import SignalMap

__all__ = ["MonitorReward"]


class MonitorReward(gym.Wrapper):
    """r_t = MODES[mode](ρ_{t+1}, ρ_t, done, r_env,t, bound): the TBT monitor's reward.

    ``signal_map(obs, info, env)`` gives the sample of an observation (e.g.
    :func:`~tbtc.rl.signals.simplegrid_signals`); a sample follows the rules of
    trace files (LANGUAGE.md §7): a value outside the spec's declared bounds is
    an error unless ``allow_out_of_bounds``.  ``info`` of every reset and step
    carries ``tbt_robustness`` (ρ of the episode's prefix); every step adds
    ``tbt_reward`` (this wrapper's reward) and ``env_reward`` (the env's own).
    ``tbt_verdict`` (satisfied / violated / undecided, from bounds on every
    completion of the prefix) is added at reset and on an episode's last step
    with ``verdicts="end"``, on every step with ``"step"`` (it costs more than the
    monitor update), never with ``"never"``.  ``reset()`` restarts the monitor.
    ``tbt_spec`` is the spec and ``monitor`` its online monitor (``spec`` is gymnasium's).
    """

    def __init__(self, env: gym.Env, spec: Any, signal_map: SignalMap,
                 mode: str = "robustness", *, tree: str | None = None,
                 verdicts: str = "end", rho_range: tuple[float, float] = (-10.0, 10.0),
                 allow_out_of_bounds: bool = False) -> None:
        super().__init__(env)
        self.tbt_spec = load_spec(spec)
        self.signal_map = checked_signal_map(signal_map)
        self.mode = checked_mode(mode)
        self.verdicts = checked_verdicts(verdicts)
        self.rho_range = checked_range("rho_range", rho_range)
        self.monitor = self.tbt_spec.monitor(tree, allow_out_of_bounds=allow_out_of_bounds)
        self._reward = MODES[mode]
        self._bound = clipper(*self.rho_range) if mode == "increment" else unbounded
        self._rho: float | None = None           # None: no reset yet

    def _observe(self, obs: Any, info: dict[str, Any]) -> float:
        sample = self.signal_map(obs, info, self.env)
        if not isinstance(sample, Mapping):
            raise TraceError(f"episode step {self.monitor.length}: the signal map must return "
                             f"a mapping signal → value, got {type(sample).__name__}")
        return self.monitor.update(sample)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.monitor.reset()
        self._rho = rho = self._observe(obs, info)
        info = dict(info, **{TBT_ROBUSTNESS: rho})
        if self.verdicts != "never":
            info["tbt_verdict"] = self.monitor.verdict
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._rho is None:
            raise UsageError("call reset() before step(): the monitored trace starts at the "
                             "reset state")
        obs, reward, terminated, truncated, info = self.env.step(action)
        rho = self._observe(obs, info)
        done = bool(terminated or truncated)
        reward = float(reward)
        r = self._reward(rho, self._rho, done, reward, self._bound)
        self._rho = rho
        info = dict(info, **step_info(rho, r, reward))
        if self.verdicts == "step" or (done and self.verdicts == "end"):
            info["tbt_verdict"] = self.monitor.verdict
        return obs, r, terminated, truncated, info
