"""The TBT reward wrappers on a stable-baselines3 VecEnv: one stream per sub-env.

``VecMonitorReward``, ``VecClipReward`` and ``VecPotentialShaping`` are the vector
twins of :class:`~tbtc.rl.monitor_reward.MonitorReward`, gymnasium's
``ClipReward`` and :class:`~tbtc.rl.shaping.PotentialShaping`: each stream's
reward is the same function of :mod:`tbtc.reward_modes` the scalar wrapper
calls, and ``TBTVecRewardWrapper`` composes them as
:class:`~tbtc.rl.wrapper.TBTRewardWrapper` does, so its rewards equal those of a
``TBTRewardWrapper`` around each sub-env.  The monitors are one batched
:class:`~tbtc.online.BatchMonitor`.

SB3 vector envs reset a sub-env as soon as its episode ends: the observation
returned for it is the next episode's first one, and the last one of the
finished episode is ``infos[i]["terminal_observation"]``.  So at a step where
``dones[i]``, each wrapper reads the terminal observation for the step's reward
(F = 0 when the episode terminated, not when it was truncated:
``infos[i]["TimeLimit.truncated"]``), then restarts stream i at the new
episode's reset observation, as the scalar wrappers do on ``reset()``.
"""
from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tbtc.errors import TraceError, UsageError
from tbtc.reward_modes import MODES, SHAPING_REWARD, shaping, step_info
from tbtc.rl.potentials import Potential
from tbtc.rl.reward import (Parts, SamplePotential, checked_gamma, checked_mode, checked_range,
                            checked_signal_map, checked_verdicts, clipper, compose, load_spec,
                            unbounded)
from tbtc.rl.signals import SignalMap
from tbtc.samples import SampleReader

__all__ = ["VecMonitorReward", "VecClipReward", "VecPotentialShaping", "TBTVecRewardWrapper"]


def _take(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i] for k, v in obs.items()}
    if isinstance(obs, tuple):
        return tuple(v[i] for v in obs)
    return obs[i]


class _Streams(VecEnvWrapper):
    """What the twins share: each sub-env's sample of a step's last observation (the
    terminal one at an episode's end) and of the reset observations."""

    def __init__(self, venv: VecEnv, signal_map: SignalMap) -> None:
        super().__init__(venv)
        self.signal_map = checked_signal_map(signal_map)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._started = False

    def _sample(self, i: int, obs: Any, info: dict) -> Any:
        envs = getattr(self.venv, "envs", None)
        return self.signal_map(obs, info, envs[i] if envs is not None else None)

    def _where(self, i: int) -> str:
        return f"env {i}, episode step {self._steps[i]}"

    def _reset_samples(self, obs: Any, idx: Any) -> list:
        infos = getattr(self.venv, "reset_infos", None) or [{} for _ in range(self.num_envs)]
        self._steps[idx] = 0
        return [self._sample(int(i), _take(obs, int(i)), infos[i]) for i in idx]

    @abstractmethod
    def _restart(self, obs: Any, idx: np.ndarray) -> None:
        """Restart the streams ``idx`` at their reset observations."""

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._restart(obs, np.arange(self.num_envs))
        self._started = True
        return obs

    def _inner_step(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        if not self._started:
            raise UsageError("call reset() before step(): the wrapped episodes start at the "
                             "reset states")
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards, np.asarray(dones, dtype=bool), infos

    def _last_samples(self, obs: Any, dones: np.ndarray, infos: list[dict]) -> list:
        self._steps += 1
        return [self._sample(i, info["terminal_observation"] if done and
                             "terminal_observation" in info else _take(obs, i), info)
                for i, (done, info) in enumerate(zip(dones, infos))]


class VecMonitorReward(_Streams):
    """The vector twin of :class:`~tbtc.rl.monitor_reward.MonitorReward` (same arguments,
    same ``infos`` keys for the step taken: the finished episode's at an episode end).
    ``signal_map(obs_i, info_i, env_i)`` gets sub-env i itself for a ``DummyVecEnv``,
    else ``None``.  Rewards are float32, as SB3 vector envs return them."""

    def __init__(self, venv: VecEnv, spec: Any, signal_map: SignalMap,
                 mode: str = "robustness", *, tree: str | None = None,
                 verdicts: str = "end", rho_range: tuple[float, float] = (-10.0, 10.0),
                 allow_out_of_bounds: bool = False) -> None:
        super().__init__(venv, signal_map)
        self.tbt_spec = load_spec(spec)
        self.mode = checked_mode(mode)
        self.verdicts = checked_verdicts(verdicts)
        self.rho_range = checked_range("rho_range", rho_range)
        self.monitor = self.tbt_spec.monitor(tree, batch=self.num_envs,
                                         allow_out_of_bounds=allow_out_of_bounds)
        self._reader = SampleReader(self.tbt_spec.signals, allow_out_of_bounds)
        self._reward = MODES[mode]
        self._bound = clipper(*self.rho_range) if mode == "increment" else unbounded
        self._rho = np.zeros(self.num_envs)

    def _rows(self, samples: list, idx: Any) -> np.ndarray:
        rows = []
        for i, sample in zip(idx, samples):
            if not isinstance(sample, Mapping):
                raise TraceError(f"{self._where(i)}: the signal map must return a mapping "
                                 f"signal → value, got {type(sample).__name__}")
            rows.append(self._reader.values(sample, source=self._where(i)))
        return np.array(rows, dtype=np.float64).reshape(len(rows), len(self.tbt_spec.signals))

    def _restart(self, obs: Any, idx: np.ndarray) -> None:
        rows = self._rows(self._reset_samples(obs, idx), idx)
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[idx] = True
        full = np.zeros((self.num_envs, rows.shape[1]))
        full[idx] = rows
        self.monitor.reset(mask)
        self.monitor.update(full, mask)
        self._rho[idx] = self.monitor.value[idx]

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, dones, infos = self._inner_step()
        samples = self._last_samples(obs, dones, infos)
        self.monitor.update(self._rows(samples, range(self.num_envs)))
        rho = self.monitor.value.tolist()
        want = (dones & (self.verdicts == "end")) | (self.verdicts == "step")
        verdicts = self.monitor.verdict[want].tolist() if want.any() else []
        out = np.empty(self.num_envs)
        for i, info in enumerate(infos):
            r_env = float(rewards[i])
            out[i] = r = self._reward(rho[i], float(self._rho[i]), bool(dones[i]), r_env,
                                      self._bound)
            info.update(step_info(rho[i], r, r_env))
            if want[i]:
                info["tbt_verdict"] = str(verdicts.pop(0))
        self._rho[:] = rho
        if dones.any():
            self._restart(obs, np.flatnonzero(dones))
        return obs, out.astype(np.float32), dones, infos


class VecClipReward(VecEnvWrapper):
    """The vector twin of gymnasium's ``ClipReward``: rewards clipped into [lo, hi]."""

    def __init__(self, venv: VecEnv, min_reward: float, max_reward: float) -> None:
        super().__init__(venv)
        self.min_reward, self.max_reward = checked_range("the clip range",
                                                         (min_reward, max_reward))

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, np.clip(rewards, self.min_reward, self.max_reward), dones, infos


class VecPotentialShaping(_Streams):
    """The vector twin of :class:`~tbtc.rl.shaping.PotentialShaping` (``infos[i]`` gets
    ``shaping_reward``); rewards are float32."""

    def __init__(self, venv: VecEnv, potential: Potential | Callable[[Any], float],
                 signal_map: SignalMap, gamma: float = 0.99) -> None:
        super().__init__(venv, signal_map)
        self.potential = SamplePotential(potential)
        self.gamma = checked_gamma(gamma)
        self._f = [0.0] * self.num_envs

    def _restart(self, obs: Any, idx: Any) -> None:
        for i, sample in zip(idx, self._reset_samples(obs, idx)):
            self._f[i] = self.potential(sample, lambda i=i: self._where(i))

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, dones, infos = self._inner_step()
        samples = self._last_samples(obs, dones, infos)
        out = np.asarray(rewards, dtype=np.float64).copy()
        for i, info in enumerate(infos):
            terminated = bool(dones[i]) and not info.get("TimeLimit.truncated", False)
            f_next = 0.0 if terminated else self.potential(samples[i], lambda i=i: self._where(i))
            info[SHAPING_REWARD] = term = shaping(self.gamma, self._f[i], f_next, terminated)
            out[i] += term
            self._f[i] = f_next
        if dones.any():
            self._restart(obs, np.flatnonzero(dones).tolist())
        return obs, out.astype(np.float32), dones, infos


VEC_PARTS = Parts(VecMonitorReward, VecClipReward, VecPotentialShaping)


class TBTVecRewardWrapper(VecEnvWrapper):
    """The vector form of :class:`~tbtc.rl.wrapper.TBTRewardWrapper` (same arguments): the
    twins composed in the same order; ``monitor`` is the batched monitor."""

    def __init__(self, venv: VecEnv, spec: Any, signal_map: SignalMap,
                 potential: Potential | Callable[[Any], float] | None = None,
                 gamma: float = 0.99, mode: str = "robustness", tree: str | None = None,
                 clip: tuple[float, float] = (-10.0, 10.0), verdicts: str = "end",
                 allow_out_of_bounds: bool = False) -> None:
        self.monitor_reward, self.shaping, outer = compose(
            VEC_PARTS, venv, spec, signal_map, potential, gamma, mode, tree, clip, verdicts,
            allow_out_of_bounds)
        super().__init__(outer)

    @property
    def monitor(self) -> Any:
        """The batched online monitor, one stream per sub-env."""
        return self.monitor_reward.monitor

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        return self.venv.step_wait()
