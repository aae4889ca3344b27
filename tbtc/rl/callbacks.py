"""``TBTLoggingCallback``: episode robustness and satisfaction rate in the SB3 logger.

At every episode end (``dones[i]``) the callback reads ``infos[i]["tbt_robustness"]``,
which the TBT wrappers put there (ρ of the finished episode's whole trace), and
at the end of each rollout records over the last ``window`` episodes::

    tbt/ep_robustness    = mean_e clip(ρ_e)        (ρ may be ±inf; clip keeps it finite)
    tbt/satisfaction_rate = mean_e 1[ρ_e > 0]
    tbt/episodes         = the number of episodes seen so far
"""
from __future__ import annotations

from collections import deque

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from tbtc.errors import UsageError

__all__ = ["TBTLoggingCallback"]


class TBTLoggingCallback(BaseCallback):
    """Log the TBT wrappers' episode robustness and satisfaction rate (see the module)."""

    def __init__(self, window: int = 100, clip: tuple[float, float] = (-10.0, 10.0),
                 verbose: int = 0) -> None:
        super().__init__(verbose)
        if window < 1:
            raise UsageError(f"window counts episodes and must be ≥ 1, got {window}")
        lo, hi = (float(c) for c in clip)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise UsageError(f"clip must be a finite range with lo < hi, got {clip!r}")
        self.window, self.clip = int(window), (lo, hi)
        self.episode_robustness: deque[float] = deque(maxlen=self.window)
        self.episodes = 0
        self._warned = False

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        infos = self.locals.get("infos") or []
        if dones is None:
            return True
        for done, info in zip(np.atleast_1d(dones), infos):
            if not done:
                continue
            if "tbt_robustness" not in info:
                if not self._warned and self.verbose:
                    print("TBTLoggingCallback: no tbt_robustness in info; wrap the env with "
                          "MonitorReward or VecMonitorReward (or TBT[Vec]RewardWrapper)")
                self._warned = True
                continue
            self.episode_robustness.append(float(info["tbt_robustness"]))
            self.episodes += 1
        return True

    def _on_rollout_end(self) -> None:
        if not self.episode_robustness:
            return
        rho = np.array(self.episode_robustness)
        self.logger.record("tbt/ep_robustness", float(np.mean(np.clip(rho, *self.clip))))
        self.logger.record("tbt/satisfaction_rate", float(np.mean(rho > 0)))
        self.logger.record("tbt/episodes", self.episodes)
