"""PPO wall time with and without the TBT reward wrapper: the paper's 10×10 grid world, or
(``--env racecar``) Safety-Gymnasium's Racecar reach-avoid task of issue #14.

Run: ``.venv/bin/python benchmarks/wrapper.py [--steps N] [--repeats R]`` (defaults
8192 steps, 3 repeats; needs tbtc[rl] and gym-simplegrid); for the Racecar, in the
experiment's environment: ``.venv-sg/bin/python benchmarks/wrapper.py --env racecar``
(see :func:`racecar` below: target ≤ 1.05).  Prints first the overhead
ratio wrapped / plain of the PPO wall time (target ≤ 1.10): the median over seeds of
each seed's wrapped run against its plain run just before it, so that both ran under
about the same load of this shared machine (CPU time too), then the raw times and
episode counts.  PPO runs alternate (plain, wrapped, plain, ...) with the same seeds
in one process, after one untimed warm-up run of each; torch uses one thread.

Two finer figures follow, as the difference of two noisy PPO runs is a coarse
measure of a few µs per step: one more wrapped run with the wrapper's own time
(its step and reset minus the env's) and the online monitor's share (``update``,
``reset``, ``verdict``) summed inside PPO; and ``env.step`` alone on random
actions, plain and wrapped, the monitor's share replayed on the same samples.

The wrapper: specs/gridworld.tbt in ``increment`` mode plus the potential of a
demonstration path (KD-tree, Manhattan, ε = 1).
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import sys

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import tbtc  # noqa: E402
from tbtc.rl import Potential, TBTRewardWrapper, simplegrid_signals  # noqa: E402

SPEC = tbtc.load(ROOT / "specs" / "gridworld.tbt")
OBSTACLES = {(2, 2), (3, 2), (4, 2), (6, 4), (6, 5), (6, 6), (1, 6), (2, 6), (3, 7), (8, 7)}
MAP = ["".join("1" if (x, y) in OBSTACLES else "0" for x in range(10)) for y in range(10)]
# a safe path (x, y) from the start (0, 0) to the goal (9, 9)
PATH = [(x, 0) for x in range(10)] + [(9, y) for y in range(1, 10)]
DEMO = {"x": np.array([p[0] for p in PATH], float), "y": np.array([p[1] for p in PATH], float)}


class FixedStart(gym.Wrapper):
    """Every episode from (0, 0) to (9, 9); counts the episodes and times the env below."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.episodes, self.env_s = 0, 0.0

    def reset(self, *, seed=None, options=None):
        self.episodes += 1
        t = time.perf_counter()
        out = self.env.reset(seed=seed, options={"start_loc": (0, 0), "goal_loc": (9, 9)})
        self.env_s += time.perf_counter() - t
        return out

    def step(self, action):
        t = time.perf_counter()
        out = self.env.step(action)
        self.env_s += time.perf_counter() - t
        return out


class TimedMonitor:
    """The wrapper's monitor, with the time of its update, reset and verdict summed."""

    def __init__(self, monitor) -> None:
        self._monitor, self.update_s, self.other_s = monitor, 0.0, 0.0

    def update(self, sample):
        t = time.perf_counter()
        out = self._monitor.update(sample)
        self.update_s += time.perf_counter() - t
        return out

    def reset(self) -> None:
        t = time.perf_counter()
        self._monitor.reset()
        self.other_s += time.perf_counter() - t

    @property
    def verdict(self) -> str:
        t = time.perf_counter()
        out = self._monitor.verdict
        self.other_s += time.perf_counter() - t
        return out

    def __getattr__(self, name):
        return getattr(self._monitor, name)


class TimedWrapper(TBTRewardWrapper):
    """TBTRewardWrapper with the time of its step and reset summed (the env's included)."""

    def __init__(self, env: FixedStart, *args, **kwargs) -> None:
        super().__init__(env, *args, **kwargs)
        self.base, self.total_s = env, 0.0
        self.monitor_reward.monitor = TimedMonitor(self.monitor_reward.monitor)

    def reset(self, **kwargs):
        t = time.perf_counter()
        out = super().reset(**kwargs)
        self.total_s += time.perf_counter() - t
        return out

    def step(self, action):
        t = time.perf_counter()
        out = super().step(action)
        self.total_s += time.perf_counter() - t
        return out


def make_env(wrapped: bool, timed: bool = False) -> tuple[gym.Env, FixedStart]:
    import gym_simplegrid  # noqa: F401  # an optional dependency: registers SimpleGrid-v0

    base = FixedStart(gym.make("SimpleGrid-v0", obstacle_map=MAP, max_episode_steps=100))
    if not wrapped:
        return base, base
    pot = Potential.from_demos([DEMO], metric="manhattan", eps=1.0)
    cls = TimedWrapper if timed else TBTRewardWrapper
    return cls(base, SPEC, simplegrid_signals, potential=pot, mode="increment"), base


def ppo_seconds(wrapped: bool, steps: int, seed: int, timed: bool = False
                ) -> tuple[float, float, int, gym.Env]:
    """Wall and CPU time of ``PPO.learn``, the number of episodes it ran, and the env."""
    env, base = make_env(wrapped, timed)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=64, n_epochs=4,
                seed=seed, device="cpu", policy_kwargs={"net_arch": [64, 64]}, verbose=0)
    t, c = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps)
    return time.perf_counter() - t, time.process_time() - c, base.episodes, env


def _walk(env: gym.Env, actions: list[int]) -> tuple[float, list[list[int]]]:
    """Seconds per step of ``env.step`` on ``actions``, and each episode's observations."""
    obs, _ = env.reset(seed=0)
    episodes = [[obs]]
    t = time.perf_counter()
    for a in actions:
        obs, _, term, trunc, _ = env.step(a)
        episodes[-1].append(obs)
        if term or trunc:
            obs, _ = env.reset()
            episodes.append([obs])
    return (time.perf_counter() - t) / len(actions), episodes


def _monitor_seconds(episodes: list[list[int]], steps: int) -> tuple[float, float]:
    """Seconds per step of the monitor's work in the wrapper on these episodes:
    (update, reset + the verdicts at reset and at the episode's end)."""
    env, _ = make_env(True)
    samples = [[simplegrid_signals(o, {}, env) for o in ep] for ep in episodes]
    mon = SPEC.monitor()
    t_update = t_other = 0.0
    for i, (first, *rest) in enumerate(samples):
        t0 = time.perf_counter()
        mon.reset()
        mon.update(first)
        mon.verdict
        t1 = time.perf_counter()
        for sample in rest:
            mon.update(sample)
        t2 = time.perf_counter()
        if i < len(samples) - 1:             # the last episode did not end in the walk
            mon.verdict
        t3 = time.perf_counter()
        t_update += t2 - t1
        t_other += (t3 - t2) + (t1 - t0 if i > 0 else 0.0)   # the first reset is untimed
    return t_update / steps, t_other / steps


def step_costs(steps: int = 20000, repeats: int = 3) -> dict[str, float]:
    """µs per env.step on random actions: plain, wrapped, and the wrapper's cost split into
    the monitor's share and the rest (best of ``repeats``)."""
    actions = np.random.default_rng(0).integers(0, 4, size=steps).tolist()
    best: dict[str, float] = {}
    for _ in range(repeats):
        plain, episodes = _walk(make_env(False)[0], actions)
        wrapped, _ = _walk(make_env(True)[0], actions)
        update, other = _monitor_seconds(episodes, steps)
        for key, value in (("plain", plain), ("wrapped", wrapped), ("update", update),
                           ("reset+verdict", other)):
            best[key] = min(best.get(key, math.inf), value * 1e6)
    best["episodes"] = len(episodes) - 1
    return best


class Timed(gym.Wrapper):
    """Sums the CPU seconds of the ``step`` and ``reset`` of the env below it (CPU, not wall:
    on a loaded machine a wall-clock interval also holds other processes' time slices)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.seconds = 0.0

    def reset(self, **kwargs):
        t = time.process_time()
        out = self.env.reset(**kwargs)
        self.seconds += time.process_time() - t
        return out

    def step(self, action):
        t = time.process_time()
        out = self.env.step(action)
        self.seconds += time.process_time() - t
        return out


def racecar_env(wrapped: bool) -> tuple[Timed, Timed]:
    """The Racecar task of issue #14 as the study trains on it (``examples.safety_gym``'s
    ``condition_env``): plain, the ``expert`` condition; wrapped, the ``tbt`` condition (the
    monitor reward of specs/racecar.tbt in ``increment`` mode, then potential shaping over
    10 000 poses, about what 50 demos pool).  (a timer outermost, one around the env below
    the wrappers and the episode log)."""
    from examples.safety_gym.agents import condition_env

    poses = np.random.default_rng(0).uniform(-2.0, 2.0, size=(10_000, 2))
    pot = Potential(poses, pose=("x", "y"), eps=1.0, alpha=0.4, beta=0.2)
    env, log = condition_env("tbt" if wrapped else "expert", "SafetyRacecarGoal1", 20,
                             pot if wrapped else None, None, 0.99)
    inner = log.env = Timed(log.env)
    return Timed(env), inner


def racecar_ppo(wrapped: bool, steps: int, seed: int) -> tuple[float, float, float, float]:
    """PPO with the paper's settings on :func:`racecar_env`: (wall s, CPU s of ``learn``,
    the wrapper's own CPU s = outer timer − inner timer, the env's CPU s)."""
    from examples.safety_gym.agents import make_ppo, PPO_SETTINGS

    outer, base = racecar_env(wrapped)
    model = make_ppo(outer, seed, dict(PPO_SETTINGS, n_steps=min(8192, steps)))
    t, c = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps)
    return (time.perf_counter() - t, time.process_time() - c, outer.seconds - base.seconds,
            base.seconds)


def racecar(steps: int, repeats: int) -> None:
    """Reward-wrapper overhead inside PPO on the Racecar (target ≤ 1.05): the median over
    seeds of wrapped / plain PPO time, each seed's wrapped run just after its plain run (the
    same load of this shared machine), CPU time first (a PPO run's wall time here swings by
    more than 5%), and the wrapper's own time inside the wrapped runs (its step and reset
    minus the env's), the finer figure of the two."""
    import os

    racecar_ppo(False, 1024, seed=0)              # warm-up: torch's and MuJoCo's first calls
    runs = [(racecar_ppo(False, steps, r), racecar_ppo(True, steps, r)) for r in range(repeats)]
    cpu, wall = ([w[k] / p[k] for p, w in runs] for k in (1, 0))
    # the layers between the two timers in the plain runs (the episode log, a timer) are
    # there in the wrapped runs too: the wrapper's own time is the difference
    own_s = [w[2] - p[2] for p, w in runs]
    own = [o / w[1] for o, (_, w) in zip(own_s, runs)]
    print(f"Racecar PPO overhead ratio wrapped / plain: {statistics.median(cpu):.3f} CPU time "
          f"(target ≤ 1.05), {statistics.median(wall):.3f} wall time; median over {repeats} "
          f"seeds of {steps} steps, paper's PPO settings (per seed, CPU: "
          f"{', '.join(f'{r:.3f}' for r in cpu)}); load average {os.getloadavg()[0]:.1f}")
    print(f"  the wrapper's own time inside the wrapped runs: {statistics.median(own):.1%} of "
          f"PPO's CPU time ({1e6 * statistics.median(own_s) / steps:.0f} µs CPU "
          f"per step; the env below it "
          f"{1e6 * statistics.median(w[3] for _, w in runs) / steps:.0f})")
    for name, k in (("plain  ", 0), ("wrapped", 1)):
        print(f"  {name} wall s: {', '.join(f'{r[k][0]:.1f}' for r in runs)}   CPU s: "
              f"{', '.join(f'{r[k][1]:.1f}' for r in runs)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--env", choices=("gridworld", "racecar"), default="gridworld")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.env == "racecar":
        racecar(args.steps, args.repeats)
        return
    ppo_seconds(False, 512, seed=0)                  # warm-up: torch's first-call costs
    ppo_seconds(True, 512, seed=0)
    plain, wrapped = [], []
    for r in range(args.repeats):
        plain.append(ppo_seconds(False, args.steps, seed=r))
        wrapped.append(ppo_seconds(True, args.steps, seed=r))
    # each seed's wrapped run against its plain run, just before it: the same seed and
    # about the same load on this shared machine
    wall, cpu = ([w[k] / p[k] for p, w in zip(plain, wrapped)] for k in (0, 1))
    print(f"PPO overhead ratio wrapped / plain: {statistics.median(wall):.3f} wall time "
          f"(target ≤ 1.10), {statistics.median(cpu):.3f} CPU time; median over "
          f"{args.repeats} seeds of {args.steps} steps (per seed, wall: "
          f"{', '.join(f'{r:.2f}' for r in wall)})")
    for name, runs in (("plain  ", plain), ("wrapped", wrapped)):
        print(f"  {name} wall s: {', '.join(f'{r[0]:.2f}' for r in runs)}   CPU s: "
              f"{', '.join(f'{r[1]:.2f}' for r in runs)}   episodes: "
              f"{', '.join(str(r[2]) for r in runs)}")
    t_timed, _, _, env = ppo_seconds(True, args.steps, seed=0, timed=True)
    own = env.total_s - env.base.env_s
    mon = env.monitor.update_s + env.monitor.other_s
    us = 1e6 / args.steps
    print(f"inside PPO (one more wrapped run, timed): the wrapper's own time "
          f"{own * us:.1f} µs/step = {own / t_timed:.1%} of that run; the monitor "
          f"{mon * us:.1f} (update {env.monitor.update_s * us:.1f}, reset + verdict "
          f"{env.monitor.other_s * us:.1f}), the rest {(own - mon) * us:.1f}")
    c = step_costs()
    cost = c["wrapped"] - c["plain"]
    monitor = c["update"] + c["reset+verdict"]
    print(f"env.step µs (random actions, {c['episodes']:.0f} episodes in 20000 steps): plain "
          f"{c['plain']:.1f}, wrapped {c['wrapped']:.1f}, wrapper cost {cost:.1f} µs/step")
    print(f"  of which the monitor {monitor:.1f} (update {c['update']:.1f}, reset + verdict "
          f"{c['reset+verdict']:.1f}), the rest {cost - monitor:.1f}")


if __name__ == "__main__":
    main()
