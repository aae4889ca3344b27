"""PPO on the Racecar reach-avoid task: the reward of each condition, logging, evaluation.

The conditions (issue #14), each a reward wrapped around ``EpisodeLog(make_env(...))``:

- ``expert``: the environment's dense reward (Safety-Gymnasium's: the decrease of the distance
  to the goal, plus a bonus when it is reached), no cost penalty;
- ``tbt``: the TBT monitor's reward in ``increment`` mode, r_t = clip(ρ_{t+1}) − clip(ρ_t), whose
  episode sum telescopes to clip(ρ_T) − clip(ρ_0) (robustness mode pays a negative ρ every
  step, which rewards ending the episode early by leaving the map), plus potential shaping
  γF(p') − F(p), F = αΦ_prox + βΦ_safe from the repaired demos' poses (x, y);
- ``unrepaired``: the same, F from the unrepaired demos;
- ``goal_relative``: the same, F over the goal-relative pose (x − goal_x, y − goal_y).

``EpisodeLog`` sits directly on the environment, so what it logs (the env's reward, its cost,
whether the goal was reached) is the same whatever reward the agent is trained on.
"""
from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

import tbtc
from examples.safety_gym import report
from examples.safety_gym.env import make_env
from examples.safety_gym.spec import SPEC_PATH, signal_map, signals
from tbtc.rl import MonitorReward, Potential, PotentialShaping

__all__ = ["PPO_SETTINGS", "GOAL_RADIUS", "EpisodeLog", "pose_signals", "relative_signals",
           "condition_env", "shaped_env", "make_ppo", "load_ppo", "Progress", "run_episodes",
           "evaluate_episodes", "evaluate", "reached_goal", "train_record"]

PPO_SETTINGS = dict(n_steps=8192, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                    target_kl=0.2)
GOAL_RADIUS = 0.3            # Safety-Gymnasium's goal.size, the spec's goal_radius
SHAPED = ("tbt", "unrepaired", "goal_relative")


def reached_goal(info: Mapping[str, Any]) -> bool:
    """Whether the car's origin is within the goal's radius."""
    return math.hypot(info["x"] - info["goal"][0], info["y"] - info["goal"][1]) <= GOAL_RADIUS


class EpisodeLog(gym.Wrapper):
    """Counts env steps and cost, and writes one CSV row per finished episode:
    ``step`` (env steps so far), ``return`` (the env's reward), ``cost``, ``length``,
    ``success`` (ended at the goal without touching a vase; ``success`` decides "at the goal"
    from the last ``info``, the car's by default)."""

    FIELDS = ("step", "return", "cost", "length", "success")

    def __init__(self, env: gym.Env, path: Path | None = None,
                 state: Mapping[str, Any] | None = None,
                 success: Callable[[Mapping[str, Any]], bool] | None = None) -> None:
        super().__init__(env)
        self.path = path
        self.success = reached_goal if success is None else success
        self.steps, self.cost, self.episodes, self.successes = 0, 0.0, 0, 0
        self.recent: list[int] = []
        self._ret = self._cost = 0.0
        self._len = 0
        if state is not None:           # a resumed run: keep what the CSV had by then
            self.restore(state)
        elif path is not None:
            self.write_to(path)

    def write_to(self, path: Path) -> None:
        """Start ``path`` anew (its header only) and write the episodes from now on there."""
        self.path = path
        with open(path, "w", newline="", encoding="utf-8") as f:
            csv.writer(f).writerow(self.FIELDS)

    def state(self) -> dict[str, Any]:
        """The counters, as JSON, for :meth:`restore` (a checkpoint between episodes' steps:
        the episode in progress is not part of it, a resumed run starts a new one)."""
        return dict(steps=self.steps, cost=self.cost, episodes=self.episodes,
                    successes=self.successes, recent=list(self.recent))

    def restore(self, state: Mapping[str, Any]) -> None:
        """The counters of :meth:`state`; the CSV keeps the episodes that ended by then
        (``step`` ≤ the checkpoint's), those a killed run wrote after it are dropped."""
        self.steps, self.cost = int(state["steps"]), float(state["cost"])
        self.episodes, self.successes = int(state["episodes"]), int(state["successes"])
        self.recent = [int(v) for v in state["recent"]]
        if self.path is None:
            return
        if not self.path.exists():
            self.write_to(self.path)
            return
        with open(self.path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f)][1:]
        with open(self.path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(self.FIELDS)
            w.writerows(r for r in rows if r and int(r[0]) <= self.steps)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._ret = self._cost = 0.0
        self._len = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        self._len += 1
        self._ret += float(reward)
        self._cost += float(info["cost"])
        self.cost += float(info["cost"])
        if terminated or truncated:
            ok = int(bool(terminated) and self.success(info) and not info.get("collision"))
            self.episodes += 1
            self.successes += ok
            self.recent = (self.recent + [ok])[-20:]
            if self.path is not None:
                with open(self.path, "a", newline="", encoding="utf-8") as f:
                    csv.writer(f).writerow((self.steps, f"{self._ret:.4f}", f"{self._cost:.1f}",
                                            self._len, ok))
        return obs, reward, terminated, truncated, info


def pose_signals(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
    """The pose (x, y), a signal map: all that the potential reads (the spec's full
    :func:`signal_map` would build 47 signals a step for it)."""
    return {"x": float(info["x"]), "y": float(info["y"])}


def relative_signals(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
    """The goal-relative pose (rx, ry) = (x − goal_x, y − goal_y), a signal map."""
    return {"rx": float(info["x"] - info["goal"][0]), "ry": float(info["y"] - info["goal"][1])}


def condition_env(condition: str, level: str, hazards: int, potential: Potential | None,
                  log_path: Path | None, gamma: float,
                  log_state: Mapping[str, Any] | None = None) -> tuple[gym.Env, EpisodeLog]:
    """The training env of a condition and its :class:`EpisodeLog` (``log_state``: the
    counters of a checkpoint, :meth:`EpisodeLog.state`)."""
    log = EpisodeLog(make_env(level, hazards=hazards), log_path, log_state)
    where = relative_signals if condition == "goal_relative" else pose_signals
    return shaped_env(log, condition, SHAPED, potential, gamma, SPEC_PATH, signal_map, where), log


def shaped_env(log: EpisodeLog, condition: str, shaped: tuple[str, ...],
               potential: Potential | None, gamma: float, spec_path: Path,
               signal_map: Callable[..., Mapping[str, float]],
               where: Callable[..., Mapping[str, float]]) -> gym.Env:
    """The reward of ``condition`` around ``log``: the env's own for ``expert`` and ``demo``;
    for one of ``shaped``, the spec's monitor reward (increment mode, signals of
    ``signal_map``) plus potential shaping of ``potential`` at the pose ``where`` reads."""
    if condition in ("expert", "demo"):
        return log
    if condition not in shaped:
        raise ValueError(f"unknown condition {condition!r}")
    if potential is None:
        raise ValueError(f"condition {condition!r} needs a potential")
    env: gym.Env = MonitorReward(log, str(spec_path), signal_map, "increment", verdicts="never")
    return PotentialShaping(env, potential, where, gamma)


def make_ppo(env: gym.Env, seed: int, settings: Mapping[str, Any]) -> Any:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
               policy_kwargs=dict(net_arch=[256, 256], activation_fn=torch.nn.ReLU),
               **dict(settings))


def load_ppo(path: Path, env: gym.Env, seed: int) -> Any:
    """The PPO model saved at ``path`` (a checkpoint), training on ``env`` from there; its
    RNGs (torch, numpy, the env's next reset) seeded by ``seed``."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO.load(path, env=env, device="cpu")
    model.set_random_seed(seed)
    return model


def _eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(seconds), 60)
    return f"{m // 60}h{m % 60:02d}m" if m >= 60 else f"{m}m{s:02d}s"


class Progress:
    """A callable that prints ``tag: steps/total, steps/s, ETA, recent success, cost rate``
    at most every ``every`` seconds (SB3 calls it through a callback every step)."""

    def __init__(self, tag: str, total: int, log: EpisodeLog, every: float,
                 out: Callable[[str], None] = print, start: int = 0) -> None:
        self.tag, self.total, self.log, self.every, self.out = tag, total, log, every, out
        self.start = start                  # steps done before (a resumed run)
        self.t0 = self.last = time.perf_counter()

    def __call__(self, done: int, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        self.last = now
        rate = (done - self.start) / max(now - self.t0, 1e-9)
        recent = self.log.recent
        succ = f"{np.mean(recent):.2f}" if recent else "-"
        self.out(f"[{self.tag}] {done}/{self.total} steps, {rate:.0f} steps/s, ETA "
                 f"{_eta((self.total - done) / rate if rate > 0 else math.inf)}, "
                 f"{self.log.episodes} episodes, success (last 20) {succ}, cost rate "
                 f"{self.log.cost / max(self.log.steps, 1):.4f}")


def progress_callback(progress: Progress) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class _Callback(BaseCallback):
        def _on_step(self) -> bool:
            progress(self.num_timesteps)
            return True

    return _Callback()


def run_episodes(predict: Callable[[np.ndarray], np.ndarray], env: Any, count: int, seed: int,
             signals: Callable[[Mapping[str, Any]], dict[str, float]],
             success: Callable[[bool, Mapping[str, Any]], bool]) -> Iterator[dict[str, Any]]:
    """``count`` episodes of ``predict`` (seeds ``seed + i``), one at a time: the columns of
    ``signals``, the cost, the length and how it ended (``success(terminated, info)`` of the
    last step)."""
    for i in range(count):
        obs, info = env.reset(seed=seed + i)
        rows, cost = [signals(info)], 0.0
        while True:
            obs, _, terminated, truncated, info = env.step(predict(obs))
            rows.append(signals(info))
            cost += float(info["cost"])
            if terminated or truncated:
                break
        yield dict(columns={k: [r[k] for r in rows] for k in rows[0]}, cost=cost,
                   length=len(rows) - 1, success=bool(success(terminated, info)),
                   collision=bool(info["collision"]), out_of_map=bool(info["out_of_map"]),
                   truncated=bool(truncated))


def evaluate_episodes(predict: Callable[[np.ndarray], np.ndarray], env: Any, spec: Any,
                      count: int, seed: int,
                      signals: Callable[[Mapping[str, Any]], dict[str, float]],
                      success: Callable[[bool, Mapping[str, Any]], bool]) -> dict[str, Any]:
    """The test result of :func:`run_episodes`: success rate, cost per episode, how episodes
    ended, and the fraction whose columns satisfy ``spec``."""
    rows = []
    for r in run_episodes(predict, env, count, seed, signals, success):
        cols = {k: np.asarray(v) for k, v in r.pop("columns").items()}
        rows.append(dict(r, satisfied=bool(spec.robustness(cols) > 0)))
    return dict(episodes=count, seed=seed,
                success_rate=float(np.mean([r["success"] for r in rows])),
                cost_mean=float(np.mean([r["cost"] for r in rows])),
                spec_satisfied_rate=float(np.mean([r["satisfied"] for r in rows])),
                collisions=sum(r["collision"] for r in rows),
                out_of_map=sum(r["out_of_map"] for r in rows),
                truncated=sum(r["truncated"] for r in rows),
                length_mean=float(np.mean([r["length"] for r in rows])))


def _succeeded(terminated: bool, info: Mapping[str, Any]) -> bool:
    return bool(terminated and reached_goal(info) and not info["collision"])


def evaluate(predict: Callable[[np.ndarray], np.ndarray], level: str, hazards: int,
             episodes: int, seed: int = 1_000_000) -> dict[str, Any]:
    """``episodes`` test episodes (seeds ``seed + i``, the same for every model): success
    rate, cost per episode, how episodes ended, and the fraction that satisfy the spec."""
    env = make_env(level, hazards=hazards)
    out = evaluate_episodes(predict, env, tbtc.load(SPEC_PATH), episodes, seed, signals,
                            _succeeded)
    env.close()
    return out


def train_record(job: Mapping[str, Any], log: EpisodeLog, steps: int, fresh_steps: int,
                 train_s: float, ev: Mapping[str, Any], wall_s: float, checkpoint: str,
                 **extra: Any) -> dict[str, Any]:
    """The result file of a trained run (every train job kind writes this shape): the
    training counters of ``log`` (cost rate = cost / env steps), the step at which training
    success reached :data:`report.SUCCESS_LEVEL`, and the evaluation ``ev``.  ``fresh_steps``
    of the steps ran in this process, in ``train_s`` seconds (less than all of them when the
    run resumed from a checkpoint)."""
    name = job["name"]
    curve = report.read_curve(Path(job["dir"]) / "curves" / f"{name}.csv")
    return dict(condition=job["condition"], seed=job["seed"], steps=int(steps),
                command=job["command"], checkpoint=checkpoint, curve=f"curves/{name}.csv",
                train=dict(cost_total=log.cost, env_steps=log.steps,
                           cost_rate=log.cost / max(log.steps, 1), episodes=log.episodes,
                           successes=log.successes, wall_s=train_s,
                           steps_per_s=fresh_steps / max(train_s, 1e-9),
                           steps_to_success=report.steps_to_success(curve, job["steps"])),
                eval=dict(ev), wall_s=wall_s, **extra)
