"""The TBT reward modes and potential-based shaping: one definition, read by every wrapper.

A mode turns the monitor's robustness into a step's reward.  With ρ_t the
robustness of the episode's prefix σ_0 … σ_t (σ_0 the reset sample), a step
s_t → s_{t+1} with the environment's reward r_t and ``bound`` a map of ρ into a
finite range (ρ may be ±∞ on a short prefix)::

    robustness   bound(ρ_{t+1})
    increment    bound(ρ_{t+1}) − bound(ρ_t)       an episode's sum is bound(ρ_T) − bound(ρ_0)
    sparse       1[ρ_T > 0] on the episode's last step (terminated or truncated), else 0
    env          r_t, the environment's own reward

The increment bounds ρ before the difference: ρ_0 is often −∞, and bounding the
difference afterwards would make the episode's return hi + ρ_T − ρ_1, a reward
for a bad first step.  Potential-based shaping (Ng, Harada and Russell 1999:
the optimal policy is unchanged) adds γ F(s_{t+1}) − F(s_t), F(s_{t+1}) = 0
when s_{t+1} is terminal; a truncated episode's last state keeps its potential.

The functions are plain Python on floats: :mod:`tbtc.rl`'s wrappers call them
once per stream and step, and :mod:`tbtc.codegen.gym` prints their source into
the generated module (:func:`source`), so the modes are written once.  So are the
``info`` keys a step reports (:data:`INFO_KEYS`, :func:`step_info`): ρ of the prefix,
the monitor's reward, the env's own reward and the shaping term.

>>> MODES["increment"](-1.0, -float("inf"), False, 0.0, lambda r: min(max(r, -10.0), 10.0))
9.0
>>> shaping(0.9, 1.0, 2.0, False), shaping(0.9, 1.0, 2.0, True)
(0.8, -1.0)
"""
from __future__ import annotations

import inspect
from collections.abc import Callable

__all__ = ["MODES", "robustness_reward", "increment_reward", "sparse_reward", "env_reward",
           "shaping", "step_info", "INFO_KEYS", "TBT_ROBUSTNESS", "TBT_REWARD", "ENV_REWARD",
           "SHAPING_REWARD", "source"]

TBT_ROBUSTNESS = "tbt_robustness"   # ρ of the episode's prefix (at reset and every step)
TBT_REWARD = "tbt_reward"           # the monitor's reward, MODES[mode](...), before any clip
ENV_REWARD = "env_reward"           # the environment's own reward r_t
SHAPING_REWARD = "shaping_reward"   # γ F(s_{t+1}) − F(s_t)
INFO_KEYS = {"TBT_ROBUSTNESS": TBT_ROBUSTNESS, "TBT_REWARD": TBT_REWARD,
             "ENV_REWARD": ENV_REWARD, "SHAPING_REWARD": SHAPING_REWARD}


def robustness_reward(rho: float, prev: float, done: bool, reward: float,
               bound: Callable[[float], float]) -> float:
    """bound(ρ_{t+1})."""
    return bound(rho)


def increment_reward(rho: float, prev: float, done: bool, reward: float,
              bound: Callable[[float], float]) -> float:
    """bound(ρ_{t+1}) − bound(ρ_t)."""
    return bound(rho) - bound(prev)


def sparse_reward(rho: float, prev: float, done: bool, reward: float,
           bound: Callable[[float], float]) -> float:
    """1 on the episode's last step if ρ_T > 0, else 0."""
    return (1.0 if rho > 0 else 0.0) if done else 0.0


def env_reward(rho: float, prev: float, done: bool, reward: float,
        bound: Callable[[float], float]) -> float:
    """The environment's own reward r_t."""
    return float(reward)


MODES = {"robustness": robustness_reward, "increment": increment_reward, "sparse": sparse_reward,
         "env": env_reward}


def shaping(gamma: float, f: float, f_next: float, terminated: bool) -> float:
    """γ F(s_{t+1}) − F(s_t), with F(s_{t+1}) = 0 when s_{t+1} is terminal."""
    return gamma * (0.0 if terminated else f_next) - f


def step_info(rho: float, tbt_reward: float, env_reward: float) -> dict:
    """The ``info`` entries of a monitor-reward step."""
    return {TBT_ROBUSTNESS: rho, TBT_REWARD: tbt_reward, ENV_REWARD: env_reward}


def source() -> str:
    """The info keys, the mode functions, ``MODES``, ``shaping`` and ``step_info`` as Python
    source without type hints (the generated gym module prints it: its modes are these)."""
    parts = ["# the reward modes: the source of tbtc.reward_modes",
             "\n".join(f"{name} = {key!r}" for name, key in INFO_KEYS.items())]
    for fn in (*MODES.values(), shaping, step_info):
        body = inspect.getsource(fn).split(":\n", 1)[1]      # after the annotated signature
        parts.append(f"def {fn.__name__}({', '.join(inspect.signature(fn).parameters)}):\n"
                     f"{body.rstrip()}")
    table = ", ".join(f"{name!r}: {fn.__name__}" for name, fn in MODES.items())
    parts.append(f"MODES = {{{table}}}")
    return "\n\n\n".join(parts) + "\n"
