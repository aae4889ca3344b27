"""PPO on the two-robot goal task: each condition's reward, and the test episodes.

The conditions (issue #15) reuse the single-agent study's wrappers and PPO
(:mod:`examples.safety_gym.agents`), on :class:`~examples.safety_gym.multi.env.MultiGoalEnv`:

- ``expert`` (and the ``demo`` agent): the env's dense joint reward, no cost penalty;
- ``tbt``: the TBT monitor's reward (increment mode) of ``specs/multi_goal.tbt`` plus potential
  shaping γF(p') − F(p), F = αΦ_prox + βΦ_safe from the repaired demos' **joint** poses
  p = (x1, y1, x2, y2);
- ``unrepaired``: the same, F from the unrepaired demos.

The potential is joint, not per robot, because the spec's goal cover is a property of the
pair: a demo has one robot heading for one goal *while* the other heads for the other.  A
per-robot potential over pooled single-robot poses would reward both robots for being on any
demo robot's path — both following the path to the same goal scores as well as splitting up,
which the spec fails.  The joint KD-tree is 4-D; its ε-ball is over both robots at once.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import tbtc
from examples.safety_gym.agents import EpisodeLog, evaluate_episodes, run_episodes, shaped_env
from examples.safety_gym.multi.env import MultiGoalEnv
from examples.safety_gym.multi.spec import POSE, SPEC_PATH, signal_map, signals
from tbtc.rl import Potential

__all__ = ["SHAPED", "succeeded", "make_env", "condition_env", "joint_potential", "evaluate",
           "record", "go_to_goals"]

SHAPED = ("tbt", "unrepaired")


def succeeded(info: Mapping[str, Any]) -> bool:
    """Both goals covered, one robot each (the env's own verdict)."""
    return bool(info["success"])


def make_env(env_kw: Mapping[str, Any]) -> MultiGoalEnv:
    return MultiGoalEnv(**dict(env_kw))


def condition_env(condition: str, env_kw: Mapping[str, Any], potential: Potential | None,
                  log_path: Path | None, gamma: float,
                  log_state: Mapping[str, Any] | None = None) -> tuple[gym.Env, EpisodeLog]:
    """The training env of a condition and its :class:`EpisodeLog` (``log_state``: the
    counters of a checkpoint, :meth:`EpisodeLog.state`)."""
    log = EpisodeLog(make_env(env_kw), log_path, log_state, success=succeeded)
    return shaped_env(log, condition, SHAPED, potential, gamma, SPEC_PATH, signal_map,
                      signal_map), log


def joint_potential(poses: np.ndarray, eps: float, alpha: float, beta: float) -> Potential:
    return Potential(poses, pose=POSE, eps=eps, alpha=alpha, beta=beta)


def go_to_goals(env: MultiGoalEnv, gain: float = 2.0, cone: float = 0.6
                ) -> Callable[[np.ndarray], np.ndarray]:
    """A scripted controller that reads the env's state (not the observation): each robot
    turns towards its goal of the cheaper assignment and drives when within ``cone`` rad of
    it.  It ignores hazards, so its demos violate the spec where a hazard lies on the way —
    what repair is for.  The ``--quick`` study's demo source: an agent trained for a few
    thousand steps reaches no goal, and a demo that never reaches one has no repair with
    its headings fixed."""
    def predict(obs: np.ndarray) -> np.ndarray:
        d = env.goal_distances()
        assign = (0, 1) if d[0, 0] + d[1, 1] <= d[0, 1] + d[1, 0] else (1, 0)
        u = np.zeros((2, 2))
        for i in range(2):
            gx, gy = env.goals[assign[i]]
            x, y, th = env.pose[i]
            err = float(np.angle(np.exp(1j * (np.arctan2(gy - y, gx - x) - th))))
            u[i] = (1.0 if abs(err) < cone else 0.0, np.clip(gain * err, -1.0, 1.0))
        return u.reshape(-1)

    return predict


def record(predict: Callable[[np.ndarray], np.ndarray], env: MultiGoalEnv, episodes: int,
           seed: int) -> list[dict[str, Any]]:
    """``episodes`` episodes of ``predict``: the spec's signal columns, cost and how it ended."""
    return list(run_episodes(predict, env, episodes, seed, signals, _succeeded))


def _succeeded(terminated: bool, info: Mapping[str, Any]) -> bool:
    return succeeded(info)


def evaluate(predict: Callable[[np.ndarray], np.ndarray], env_kw: Mapping[str, Any],
             episodes: int, seed: int = 1_000_000) -> dict[str, Any]:
    """``episodes`` test episodes (seeds ``seed + i``, the same layouts for every model)."""
    return evaluate_episodes(predict, make_env(env_kw), tbtc.load(SPEC_PATH), episodes, seed,
                             signals, _succeeded)
