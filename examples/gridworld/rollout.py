"""Batched episodes of a policy on a world: visited cells, env return, bumps, spec verdict."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from examples.gridworld.env import World, episode_trace, make_env

__all__ = ["Episode", "run_episodes", "summarize"]


@dataclass
class Episode:
    cells: list[tuple[int, int]]     # (row, col), the reset cell first
    env_return: float                # undiscounted gym-simplegrid reward
    bumps: int                       # moves into an obstacle or off the grid
    reached: bool                    # terminated at the goal
    robustness: float                # ρ of the spec on the episode's trace
    observations: list[int] = field(default_factory=list)   # the env's, the reset one first
    actions: list[int] = field(default_factory=list)        # one per step
    rewards: list[float] = field(default_factory=list)      # one per step

    @property
    def success(self) -> bool:
        """Reached the goal and satisfied the spec."""
        return self.reached and self.robustness > 0

    def trace(self) -> dict[str, np.ndarray]:
        return episode_trace(self.cells)


def run_episodes(policy, world: World, n: int, seed: int, deterministic: bool,
                 horizon: int = 300, epsilon: float = 0.0) -> list[Episode]:
    """``n`` episodes in lockstep (one batched forward pass per step) of an SB3 policy.

    ``epsilon`` > 0: each action is replaced by a uniformly random one with that
    probability (an ε-greedy demonstrator when ``deterministic``).
    """
    rng = np.random.default_rng(seed)
    envs = [make_env(world, horizon) for _ in range(n)]
    obs = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    for i, e in enumerate(envs):
        e.action_space.seed(seed + i)
    cells = [[world.start] for _ in range(n)]
    seen = [[int(o)] for o in obs]
    acts: list[list[int]] = [[] for _ in range(n)]
    rews: list[list[float]] = [[] for _ in range(n)]
    ret, bumps = np.zeros(n), np.zeros(n, dtype=int)
    reached, live = np.zeros(n, dtype=bool), np.ones(n, dtype=bool)
    while live.any():
        actions, _ = policy.predict(obs, deterministic=deterministic)
        if epsilon > 0:
            flip = rng.random(n) < epsilon
            actions = np.where(flip, rng.integers(0, 4, n), actions)
        for i in np.flatnonzero(live):
            o, r, term, trunc, info = envs[i].step(int(actions[i]))
            obs[i] = o
            ret[i] += r
            seen[i].append(int(o))
            acts[i].append(int(actions[i]))
            rews[i].append(float(r))
            bumps[i] += r <= -1.0
            cells[i].append(tuple(int(v) for v in info["agent_xy"]))
            if term or trunc:
                live[i] = False
                reached[i] = bool(term)
    for e in envs:
        e.close()
    return [Episode(c, float(ret[i]), int(bumps[i]), bool(reached[i]),
                    float(world.spec.robustness({k: v for k, v in episode_trace(c).items()
                                                 if k != "t"})), seen[i], acts[i], rews[i])
            for i, c in enumerate(cells)]


def summarize(episodes: list[Episode]) -> dict[str, float]:
    return {"success": float(np.mean([e.success for e in episodes])),
            "reached": float(np.mean([e.reached for e in episodes])),
            "env_return": float(np.mean([e.env_return for e in episodes])),
            "length": float(np.mean([len(e.cells) - 1 for e in episodes])),
            "bumps": float(np.mean([e.bumps for e in episodes]))}
