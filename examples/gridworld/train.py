"""Steps 2 and 5: the expert that records demonstrations, and PPO sparse vs shaped.

PPO hyperparameters are the seed paper's: lr 1e-3, γ 0.95, batch 64, 4 epochs,
1024 steps per update, MLP [64, 64] Tanh.  Training runs in chunks of one
update; after each chunk (and before the first) the policy is evaluated on
fresh episodes: ``success_greedy`` from the deterministic policy (the grid and
start are deterministic, so one episode decides it) and ``success`` /
``env_return`` / ``length`` from ``eval_episodes`` sampled episodes.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from examples.gridworld.env import load_world, make_env
from examples.gridworld.rollout import Episode, run_episodes, summarize

__all__ = ["PPO_KWARGS", "make_ppo", "train_expert", "train_condition"]

PPO_KWARGS = dict(learning_rate=1e-3, gamma=0.95, batch_size=64, n_epochs=4, n_steps=1024)


def _torch():
    import torch

    torch.set_num_threads(1)
    return torch


def make_ppo(env: Any, seed: int, **overrides: Any) -> Any:
    torch = _torch()
    from stable_baselines3 import PPO

    kwargs = dict(PPO_KWARGS, **overrides)
    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
               policy_kwargs=dict(net_arch=[64, 64], activation_fn=torch.nn.Tanh), **kwargs)


def _evaluate(model: Any, world: Any, episodes: int, seed: int, horizon: int) -> dict:
    greedy = run_episodes(model, world, 1, seed, deterministic=True, horizon=horizon)[0]
    out = summarize(run_episodes(model, world, episodes, seed, deterministic=False,
                                 horizon=horizon))
    out.update(success_greedy=float(greedy.success), length_greedy=len(greedy.cells) - 1,
               env_return_greedy=greedy.env_return)
    return out


def train_expert(size: int, steps: int, checkpoints: int, demos_per_checkpoint: int,
                 seed: int, horizon: int, model_path: str | None = None,
                 log=print, demo_policy: str = "sampled") -> tuple[list[tuple[int, Episode]], list[dict]]:
    """PPO on the env's own reward; ``demos_per_checkpoint`` episodes at each of
    ``checkpoints`` evenly spaced points of training (the first before any update).

    ``demo_policy``: "sampled" (the checkpoint's stochastic policy) or "eps:<p>" (its
    greedy action, a uniformly random one with probability p: a noisy demonstrator).
    """
    if demo_policy == "sampled":
        det, epsilon = False, 0.0
    elif demo_policy.startswith("eps:"):
        det, epsilon = True, float(demo_policy[4:])
    else:
        raise ValueError(f"demo_policy is 'sampled' or 'eps:<p>', got {demo_policy!r}")
    world = load_world(size)
    model = make_ppo(make_env(world, horizon), seed)
    n_steps = PPO_KWARGS["n_steps"]
    updates = max(1, -(-steps // n_steps))
    at = sorted({int(round(k * updates / checkpoints)) for k in range(checkpoints)})
    demos: list[tuple[int, Episode]] = []
    curve: list[dict] = []
    t0 = time.perf_counter()
    for u in range(updates + 1):
        if u in at:
            eps = run_episodes(model, world, demos_per_checkpoint, seed=10_000 + 97 * u,
                               deterministic=det, horizon=horizon, epsilon=epsilon)
            demos += [(model.num_timesteps, e) for e in eps]
            s = summarize(eps)
            curve.append(dict(step=model.num_timesteps, **s))
            log(f"  expert @ {model.num_timesteps:6d} steps: {len(eps)} demos, "
                f"reached {s['reached']:.0%}, mean length {s['length']:.0f}, "
                f"bumps {s['bumps']:.1f}  ({time.perf_counter() - t0:.1f} s)")
        if u < updates:
            model.learn(n_steps, reset_num_timesteps=False)
    if len(at) < checkpoints:          # fewer updates than checkpoints: top up at the end
        extra = (checkpoints - len(at)) * demos_per_checkpoint
        eps = run_episodes(model, world, extra, seed=20_000, deterministic=det,
                           horizon=horizon, epsilon=epsilon)
        demos += [(model.num_timesteps, e) for e in eps]
    if model_path:
        model.save(model_path)
    return demos, curve


def train_condition(job: dict) -> dict:
    """One PPO run: ``job`` names size, condition, seed, steps, horizon, eval_episodes and,
    for a shaped run, the potential (poses, metric, eps, alpha, beta)."""
    _torch()
    from tbtc.rl import Potential, TBTRewardWrapper, simplegrid_signals

    t0 = time.perf_counter()
    world = load_world(job["size"])
    pot = None
    if job.get("potential") is not None:
        p = job["potential"]
        pot = Potential(np.asarray(p["poses"]), metric=p["metric"], eps=p["eps"],
                        alpha=p["alpha"], beta=p["beta"])
    env = TBTRewardWrapper(make_env(world, job["horizon"]), world.spec, simplegrid_signals,
                           potential=pot, gamma=PPO_KWARGS["gamma"], mode="sparse",
                           verdicts="never")
    model = make_ppo(env, job["seed"])
    n_steps = PPO_KWARGS["n_steps"]
    updates = max(1, -(-job["steps"] // n_steps))
    curve = []
    for u in range(updates + 1):
        ev = _evaluate(model, world, job["eval_episodes"], 50_000 + 1000 * job["seed"] + u,
                       job["horizon"])
        curve.append(dict(step=model.num_timesteps, **ev))
        if u < updates:
            model.learn(n_steps, reset_num_timesteps=False)
    return dict(name=job["name"], size=job["size"], condition=job["condition"],
                seed=job["seed"], curve=curve, runtime=time.perf_counter() - t0)
