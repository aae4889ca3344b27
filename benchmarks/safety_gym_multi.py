"""Raw steps/s and reset time of the numpy two-robot goal env (issue #15), random actions.

    PYTHONPATH=. python benchmarks/safety_gym_multi.py [--steps 20000]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from examples.safety_gym.multi.env import MultiGoalEnv


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    a = ap.parse_args()
    env = MultiGoalEnv()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (a.steps, 4))
    t0 = time.perf_counter()
    episodes = 0
    for u in actions:
        *_, terminated, truncated, _ = env.step(u)
        if terminated or truncated:
            episodes += 1
            env.reset()
    took = time.perf_counter() - t0
    t1 = time.perf_counter()
    for s in range(200):
        env.reset(seed=s)
    reset_ms = (time.perf_counter() - t1) / 200 * 1e3
    print(f"MultiGoalEnv: {a.steps / took:.0f} steps/s ({took / a.steps * 1e6:.0f} µs/step, "
          f"{episodes} episodes, resets included); reset {reset_ms:.2f} ms")


if __name__ == "__main__":
    main()
