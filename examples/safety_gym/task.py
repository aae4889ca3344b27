"""What a study's jobs need to know of their environment, so that one ``train`` job (SB3's PPO,
:mod:`examples.safety_gym.jobs`) and one ``safe_ppo`` job (OmniSafe's PPOLag,
:mod:`examples.safety_gym.safe_ppo`) serve both studies: the single-agent Racecar task
(:data:`examples.safety_gym.jobs.RACECAR`) and the two-robot goal task
(:data:`examples.safety_gym.multi.jobs.MULTI`).

A :class:`Task` is registered by name (:func:`register`) when the module defining it is
imported; OmniSafe builds its environment from that name (``Tbt<name>-v0``) and the job's
``env_cfgs``.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from examples.safety_gym.agents import EpisodeLog
from tbtc.rl import Potential

__all__ = ["Task", "register", "TASKS", "omnisafe_id"]

Predict = Callable[[Any], Any]


@dataclass(frozen=True)
class Task:
    """One environment of a study.

    - ``names``: the task names it serves (OmniSafe registers ``Tbt<name>-v0`` for each);
    - ``name(job)``: the job's task name; ``env_cfgs(job)``: the keyword arguments of
      ``build(name, **env_cfgs)``, the bare environment (no :class:`EpisodeLog`);
    - ``horizon(env)``: the steps after which ``env`` truncates an episode itself;
    - ``success(info)``: whether a terminated episode's last ``info`` is a success;
    - ``condition_env(job, potential, log_path, log_state)``: a condition's training env and
      its :class:`EpisodeLog`;
    - ``potential(job)``: the shaping potential of the job's condition, or None;
    - ``evaluate(predict, job)``: the job's test episodes of a policy.
    """
    names: tuple[str, ...]
    name: Callable[[Mapping[str, Any]], str]
    env_cfgs: Callable[[Mapping[str, Any]], dict[str, Any]]
    build: Callable[..., gym.Env]
    horizon: Callable[[gym.Env], int]
    success: Callable[[Mapping[str, Any]], bool]
    condition_env: Callable[[Mapping[str, Any], Potential | None, Path | None,
                             Mapping[str, Any] | None], tuple[gym.Env, EpisodeLog]]
    potential: Callable[[Mapping[str, Any]], Potential | None]
    evaluate: Callable[[Predict, Mapping[str, Any]], dict[str, Any]]


TASKS: dict[str, Task] = {}
PREFIX = "Tbt"


def register(task: Task) -> Task:
    for name in task.names:
        TASKS[name] = task
    return task


def omnisafe_id(name: str) -> str:
    """The id under which OmniSafe knows the task ``name``."""
    return f"{PREFIX}{name}-v0"
