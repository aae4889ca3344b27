"""A toy gymnasium env and brute-force oracles shared by the reward-wrapper tests."""
from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the reward wrappers need gymnasium (tbtc[rl])")

import tbtc  # noqa: E402
from tbtc.eval.reference import robustness as reference  # noqa: E402
from tbtc.rl import Potential  # noqa: E402

SPEC = tbtc.loads("signal x, y : real in [-5, 5]\n"
                  "tbt main = seq(G y <= 0.5, F x > 2.5)")
MOVES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
DEMO = [{"x": np.array([0.0, 1.0, 2.0, 3.0]), "y": np.array([0.0, 0.0, 0.0, 0.0])}]
POT = Potential.from_demos(DEMO, eps=0.5, alpha=0.7, beta=0.3)


class Walk(gym.Env):
    """A walk on the integer plane from (0, 0); the goal (3, 0) terminates, max_steps truncates."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (2,), np.float64)
    action_space = gym.spaces.Discrete(4)

    def __init__(self, max_steps: int = 6) -> None:
        self.max_steps = max_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.p, self.t = np.zeros(2), 0
        return self.p.copy(), {"pos": self.p.copy()}

    def step(self, action):
        self.p = np.clip(self.p + MOVES[int(action)], -5.0, 5.0)
        self.t += 1
        terminated = bool((self.p == [3.0, 0.0]).all())
        truncated = self.t >= self.max_steps and not terminated
        return self.p.copy(), -0.25 * self.t, terminated, truncated, {"pos": self.p.copy()}


def F(p) -> float:
    """α exp(−d) − β 1[d > ε] with d by brute force, independent of the KD-tree."""
    demo = np.stack([DEMO[0]["x"], DEMO[0]["y"]], axis=1)
    d = float(np.sqrt(((demo - np.asarray(p)) ** 2).sum(axis=1)).min())
    return 0.7 * math.exp(-d) - 0.3 * (d > 0.5)


def rho(xs: list) -> float:
    """ρ of a walk's prefix by the reference evaluator."""
    arr = np.array(xs)
    return reference(SPEC.tree(), {"x": arr[:, 0], "y": arr[:, 1]})


def episode(env, actions, seed=0):
    """[(obs, reward, terminated, truncated, info)] from the reset to the episode's end."""
    obs, info = env.reset(seed=seed)
    out = [(obs, None, False, False, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


def combined_reward(mode: str, steps: list, gamma: float, clip: tuple[float, float],
                    shaped: bool) -> list[float]:
    """Each step's reward by the formula of the one combined wrapper tbtc had before the
    wrappers were split (clip(ρ) in robustness mode, clip(ρ') − clip(ρ) in increment mode,
    1[ρ_T > 0] at the end in sparse mode, the env's reward in env mode, plus γF(s') − F(s)
    with F(terminal) = 0), from the reference evaluator and the brute-force F."""
    lo, hi = clip
    poses, out = [steps[0][0]], []
    for k, (obs, r, term, trunc, _) in enumerate(steps[1:], start=1):
        before, after = rho(poses), rho(poses + [obs])
        poses.append(obs)
        r_env = {"robustness": np.clip(after, lo, hi),
                 "increment": np.clip(after, lo, hi) - np.clip(before, lo, hi),
                 "sparse": float(after > 0) if (term or trunc) else 0.0,
                 "env": -0.25 * k}[mode]
        shaping = gamma * (0.0 if term else F(obs)) - F(poses[-2]) if shaped else 0.0
        out.append(float(r_env) + shaping)
    return out
