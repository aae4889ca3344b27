"""``TBTVecRewardWrapper``: the TBT reward of :mod:`tbtc.rl.reward` on a stable-baselines3 VecEnv.

Batched monitors follow the sub-environments.  SB3 vector envs reset a
sub-env as soon as its episode ends: the observation returned for it is the
next episode's first one, and the last one of the finished episode is in
``infos[i]["terminal_observation"]``.  So at a step where ``dones[i]``:

1. the terminal observation's sample is fed to stream i and gives the step's
   reward (F = 0 when the episode terminated, not when it was truncated:
   ``infos[i]["TimeLimit.truncated"]``);
2. stream i is restarted and fed the new episode's reset sample, as :class:`~tbtc.rl.wrapper.TBTRewardWrapper` does on ``reset()``.

The rewards equal those of a ``TBTRewardWrapper`` around each sub-env.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tbtc.errors import UsageError
from tbtc.rl.potentials import Potential
from tbtc.rl.reward import RewardConfig, checked_signal_map
from tbtc.rl.signals import SignalMap

__all__ = ["TBTVecRewardWrapper"]


def _take(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i] for k, v in obs.items()}
    if isinstance(obs, tuple):
        return tuple(v[i] for v in obs)
    return obs[i]


class _Streams:
    """N monitored streams whose episodes start at different steps: one
    :class:`~tbtc.online.BatchMonitor`, restarted with ``reset(mask)`` and fed the
    restarted streams' first samples with ``update(rows, mask)``."""

    def __init__(self, spec: Any, tree: str | None, n: int, allow_out_of_bounds: bool) -> None:
        self.n = n
        self.mon = spec.monitor(tree, batch=n, allow_out_of_bounds=allow_out_of_bounds)
        self.value = self.mon.value
        self.lengths = self.mon.lengths

    def start(self, idx: np.ndarray, rows: np.ndarray) -> None:
        """Restart the streams ``idx`` with their first samples ``rows`` (one row each)."""
        mask = np.zeros(self.n, dtype=bool)
        mask[idx] = True
        full = np.zeros((self.n, rows.shape[1]))
        full[idx] = rows
        self.mon.reset(mask)
        self.mon.update(full, mask)
        self.value, self.lengths = self.mon.value, self.mon.lengths

    def step(self, rows: np.ndarray) -> None:
        """One sample per stream (rows in stream order)."""
        self.mon.update(rows)
        self.value, self.lengths = self.mon.value, self.mon.lengths

    def verdicts(self, want: np.ndarray) -> np.ndarray:
        """The monitor's verdicts of the streams where ``want`` (others: None)."""
        out = np.full(self.n, None, dtype=object)
        if want.any():
            out[want] = self.mon.verdict[want]
        return out


class TBTVecRewardWrapper(VecEnvWrapper):
    """The vector-env form of :class:`~tbtc.rl.wrapper.TBTRewardWrapper` (same arguments).

    ``signal_map(obs_i, info_i, env_i)`` gets sub-env i's observation, info and,
    for a ``DummyVecEnv``, the sub-env itself (else ``None``).  Rewards are
    float32, as SB3 vector envs return them; ``infos[i]`` gets the same keys as
    the single-env wrapper, for the step that was taken (the finished episode's
    values at an episode end).
    """

    def __init__(self, venv: VecEnv, spec: Any, signal_map: SignalMap,
                 potential: Potential | Callable[[Any], float] | None = None,
                 alpha: float | None = None, beta: float | None = None, gamma: float = 0.99,
                 mode: str = "robustness", tree: str | None = None,
                 clip: tuple[float, float] = (-10.0, 10.0), verdicts: str = "end",
                 allow_out_of_bounds: bool = False) -> None:
        super().__init__(venv)
        self.signal_map = checked_signal_map(signal_map)
        self.config = RewardConfig(spec, potential, alpha, beta, gamma, mode, tree, clip,
                                   verdicts, allow_out_of_bounds)
        n = self.num_envs
        self.monitor = _Streams(self.config.spec, tree, n, allow_out_of_bounds)
        self._prev = np.zeros(n)
        self._f = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._started = False

    def _env(self, i: int) -> Any:
        envs = getattr(self.venv, "envs", None)
        return envs[i] if envs is not None else None

    def _rows(self, items: list[tuple[int, Any, dict]]) -> tuple[np.ndarray, list]:
        rows, samples = [], []
        for i, obs, info in items:
            sample = self.signal_map(obs, info, self._env(i))
            rows.append(self.config.row(sample, f"env {i}, episode step {self._steps[i]}"))
            samples.append(sample)
        return np.array(rows).reshape(len(items), len(self.config.names)), samples

    def _reset_infos(self) -> list[dict]:
        infos = getattr(self.venv, "reset_infos", None)
        return list(infos) if infos is not None else [{} for _ in range(self.num_envs)]

    def reset(self) -> Any:
        obs = self.venv.reset()
        infos = self._reset_infos()
        self._steps[:] = 0
        rows, samples = self._rows([(i, _take(obs, i), infos[i]) for i in range(self.num_envs)])
        self.monitor.start(np.arange(self.num_envs), self.config.spec_columns(rows))
        rho = self.monitor.value.copy()
        self._prev = self.config.clipped(rho)
        self._f = self.config.phi(rows, samples)
        self._started = True
        return obs

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        if not self._started:
            raise UsageError("call reset() before step(): the monitored traces start at the "
                             "reset states")
        obs, rewards, dones, infos = self.venv.step_wait()
        dones = np.asarray(dones, dtype=bool)
        self._steps += 1
        cfg, n = self.config, self.num_envs
        last = [infos[i]["terminal_observation"] if dones[i] and "terminal_observation" in infos[i]
                else _take(obs, i) for i in range(n)]
        rows, samples = self._rows([(i, last[i], infos[i]) for i in range(n)])
        self.monitor.step(cfg.spec_columns(rows))
        rho = self.monitor.value.copy()
        mode = cfg.verdicts
        verdict = self.monitor.verdicts(np.full(n, mode == "step") | (dones & (mode == "end")))
        terminated = dones & ~np.array([bool(info.get("TimeLimit.truncated", False))
                                        for info in infos])
        r_env = cfg.env_reward(rho, self._prev, dones, np.asarray(rewards, dtype=np.float64))
        f_next = np.where(terminated, 0.0, cfg.phi(rows, samples))
        shaping = cfg.gamma * f_next - self._f
        self._prev, self._f = cfg.clipped(rho), f_next
        for i, info in enumerate(infos):
            if verdict[i] is not None:
                info["tbt_verdict"] = str(verdict[i])
            info.update(tbt_robustness=float(rho[i]), reward_env=float(r_env[i]), reward_shaping=float(shaping[i]),
                        reward_original=float(rewards[i]))
        if dones.any():
            self._restart(obs, dones)
        return obs, (r_env + shaping).astype(np.float32), dones, infos

    def _restart(self, obs: Any, dones: np.ndarray) -> None:
        """Start the monitored traces of the auto-reset sub-envs at their reset states."""
        idx = np.flatnonzero(dones)
        self._steps[idx] = 0
        reset_infos = self._reset_infos()
        part, samples = self._rows([(int(i), _take(obs, int(i)), reset_infos[i]) for i in idx])
        self.monitor.start(idx, self.config.spec_columns(part))
        rho = self.monitor.value
        self._prev[idx] = self.config.clipped(rho[idx])
        self._f[idx] = self.config.phi(part, samples)
