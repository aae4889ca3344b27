"""PPO wall time on the paper's 10×10 grid world with and without the TBT reward wrapper.

Run: ``.venv/bin/python benchmarks/wrapper.py [--steps N] [--repeats R]`` (defaults
8192 steps, 3 repeats; needs tbtc[rl] and gym-simplegrid).  Prints the overhead
ratio wrapped / plain of the median PPO wall time first (target ≤ 1.10), then the
raw times and the wrapper's own per-step cost on random actions.  Runs alternate
(plain, wrapped, plain, ...) with the same seeds in one process; torch uses one
thread.  The wrapper: specs/gridworld.tbt in ``increment`` mode plus the potential
of a demonstration path (KD-tree, Manhattan, ε = 1).
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import gym_simplegrid  # noqa: F401  # pyflakes: ignore (registers SimpleGrid-v0)
import numpy as np
import torch
from stable_baselines3 import PPO

import tbtc
from tbtc.rl import Potential, TBTRewardWrapper, simplegrid_signals

SPEC = tbtc.load(Path(__file__).resolve().parent.parent / "specs" / "gridworld.tbt")
OBSTACLES = {(2, 2), (3, 2), (4, 2), (6, 4), (6, 5), (6, 6), (1, 6), (2, 6), (3, 7), (8, 7)}
MAP = ["".join("1" if (x, y) in OBSTACLES else "0" for x in range(10)) for y in range(10)]
# a safe path (x, y) from the start (0, 0) to the goal (9, 9)
PATH = [(x, 0) for x in range(10)] + [(9, y) for y in range(1, 10)]
DEMO = {"x": np.array([p[0] for p in PATH], float), "y": np.array([p[1] for p in PATH], float)}


class FixedStart(gym.Wrapper):
    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"start_loc": (0, 0), "goal_loc": (9, 9)})


def make_env(wrapped: bool) -> gym.Env:
    env = FixedStart(gym.make("SimpleGrid-v0", obstacle_map=MAP, max_episode_steps=100))
    if not wrapped:
        return env
    pot = Potential.from_demos([DEMO], metric="manhattan", eps=1.0)
    return TBTRewardWrapper(env, SPEC, simplegrid_signals, potential=pot, mode="increment")


def ppo_seconds(wrapped: bool, steps: int, seed: int) -> float:
    model = PPO("MlpPolicy", make_env(wrapped), n_steps=512, batch_size=64, n_epochs=4,
                seed=seed, device="cpu", policy_kwargs={"net_arch": [64, 64]}, verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    return time.perf_counter() - t


def env_step_us(wrapped: bool, steps: int = 5000) -> float:
    env = make_env(wrapped)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t = time.perf_counter()
    for a in rng.integers(0, 4, size=steps):
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t) / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    plain, wrapped = [], []
    for r in range(args.repeats):
        plain.append(ppo_seconds(False, args.steps, seed=r))
        wrapped.append(ppo_seconds(True, args.steps, seed=r))
    mp, mw = statistics.median(plain), statistics.median(wrapped)
    print(f"PPO overhead ratio wrapped / plain: {mw / mp:.3f}  (target ≤ 1.10; "
          f"{args.steps} steps, median of {args.repeats})")
    print(f"  plain   s: {', '.join(f'{t:.2f}' for t in plain)}")
    print(f"  wrapped s: {', '.join(f'{t:.2f}' for t in wrapped)}")
    sp, sw = env_step_us(False), env_step_us(True)
    print(f"env.step µs (random actions): plain {sp:.1f}, wrapped {sw:.1f}, "
          f"wrapper cost {sw - sp:.1f} µs/step")


if __name__ == "__main__":
    main()
