"""Safety-Gymnasium Racecar (issue #14): reset time, env steps/s, PPO time per env step.

Run: ``./run sg-bench [--level SafetyRacecarGoal1] [--ppo-steps 20000]`` (in .venv-sg).
Times are CPU seconds of this process (``time.process_time``) with one torch thread, so the
load of this shared machine inflates them less than wall time (printed too).  Figures:

- reset: ``make_env(...).reset()`` with Safety-Gymnasium's six PNG skybox images and with the
  built-in gradient (``light_assets``), the first reset (which also places the layout) apart;
- steps/s on uniform random actions (episodes end on goal, vase, map edge or 1000 steps; reset
  time excluded): the bare builder, ``make_env``'s wrappers, and those under
  ``TBTRewardWrapper`` with specs/racecar.tbt (robustness mode, no potential);
- PPO (SB3, the paper's settings: n_steps 8192, batch 256, 10 epochs, lr 3e-4, γ 0.99,
  target_kl 0.2, [256, 256] ReLU) on ``make_env``: CPU time per env step, resets included.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import torch  # noqa: E402

import tbtc  # noqa: E402
from examples.safety_gym.env import make_env  # noqa: E402
from examples.safety_gym.spec import SPEC_PATH, signal_map  # noqa: E402
from tbtc.rl import TBTRewardWrapper  # noqa: E402

PPO_SETTINGS = dict(n_steps=8192, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                    target_kl=0.2)


def _timed(fn: Callable[[], Any]) -> tuple[float, float]:
    cpu, wall = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - cpu, time.perf_counter() - wall


def resets(level: str, light: bool, n: int) -> tuple[float, float, float]:
    """(first reset CPU s, median later reset CPU s, median wall s)."""
    env = make_env(level, light_assets=light)
    first, _ = _timed(lambda: env.reset(seed=0))
    later = [_timed(lambda s=s: env.reset(seed=s)) for s in range(1, n + 1)]
    return (first, statistics.median(c for c, _ in later), statistics.median(w for _, w in later))


def steps_per_s(env: Any, n: int, five_tuple: bool = True) -> tuple[float, int]:
    """CPU steps/s over n random steps (reset time excluded) and the episodes ended."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env.action_space.seed(0)
    spent, episodes = 0.0, 0
    for _ in range(n):
        action = env.action_space.sample()
        t = time.process_time()
        out = env.step(action)
        spent += time.process_time() - t
        terminated, truncated = (out[2], out[3]) if five_tuple else (out[3], out[4])
        if terminated or truncated:
            episodes += 1
            env.reset(seed=int(rng.integers(1 << 30)))
    return n / spent, episodes


def ppo(level: str, steps: int) -> tuple[float, float, int, int]:
    """(CPU ms per env step, wall ms per env step, env steps, episodes) of one PPO run."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(make_env(level))
    model = PPO("MlpPolicy", env, seed=0, verbose=0, device="cpu",
                policy_kwargs=dict(net_arch=[256, 256], activation_fn=torch.nn.ReLU),
                **PPO_SETTINGS)
    cpu, wall = _timed(lambda: model.learn(total_timesteps=steps))
    done = model.num_timesteps
    return 1e3 * cpu / done, 1e3 * wall / done, done, len(env.get_episode_rewards())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level", default="SafetyRacecarGoal1")
    parser.add_argument("--steps", type=int, default=3000, help="random env steps per figure")
    parser.add_argument("--resets", type=int, default=8)
    parser.add_argument("--ppo-steps", type=int, default=20000, help="0: skip PPO")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{args.level}, 20 hazards; CPU time, 1 torch thread; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for light in (False, True):
        first, later, wall = resets(args.level, light, args.resets if light else 2)
        name = "built-in gradient skybox" if light else "six PNG skybox images "
        print(f"  reset, {name}: first {first:.3f} s, then {1e3 * later:.0f} ms CPU "
              f"({1e3 * wall:.0f} ms wall)")
    builder = make_env(args.level).unwrapped
    raw, eps = steps_per_s(builder, args.steps, five_tuple=False)
    print(f"  env.step, bare Safety-Gymnasium builder: {raw:.0f} steps/s ({eps} episodes)")
    wrapped, eps = steps_per_s(make_env(args.level), args.steps)
    print(f"  env.step, make_env's wrappers:           {wrapped:.0f} steps/s ({eps} episodes)")
    spec = tbtc.load(SPEC_PATH)
    monitored, eps = steps_per_s(TBTRewardWrapper(make_env(args.level), spec, signal_map),
                                 args.steps)
    print(f"  env.step, + TBTRewardWrapper (racecar.tbt): {monitored:.0f} steps/s ({eps} "
          f"episodes); wrapper overhead {100 * (wrapped / monitored - 1):.1f}% of env.step")
    if args.ppo_steps:
        cpu_ms, wall_ms, done, eps = ppo(args.level, args.ppo_steps)
        print(f"  PPO ({done} env steps, {eps} episodes): {cpu_ms:.2f} ms CPU per env step "
              f"({wall_ms:.2f} ms wall); 2.5e5 steps ≈ {cpu_ms * 250:.0f} CPU s")


if __name__ == "__main__":
    main()
