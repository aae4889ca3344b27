"""Record the demos of benchmarks/repair_racecar.py into committed fixtures.

    .venv-sg/bin/python benchmarks/record_demos.py single   # Safety-Gymnasium needed
    .venv/bin/python benchmarks/record_demos.py multi       # numpy env only

``single``: the 50 episodes (seed 500 on) of the committed demo agent
(examples/safety_gym/results/single/demo_agent.zip, stochastic policy) on SafetyRacecarGoal1
with 20 hazards, as examples/safety_gym/jobs.py ``demos`` records them →
benchmarks/data/racecar_demos.npz.  ``multi``: 50 episodes (seed 500 on) of the scripted
two-robot controller (examples/safety_gym/multi/agents.go_to_goals; the multi study's demo
source) on MultiGoalEnv(hazards=20, vases=1, max_steps=1000) → benchmarks/data/multi_demos.npz.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from demo_fixture import save  # noqa: E402

DATA = ROOT / "benchmarks" / "data"
AGENT = ROOT / "examples" / "safety_gym" / "results" / "single" / "demo_agent.zip"


def single(episodes: int, seed: int) -> None:
    import torch
    from stable_baselines3 import PPO

    from examples.safety_gym.demos import record
    from examples.safety_gym.env import make_env

    torch.manual_seed(seed)
    agent = PPO.load(str(AGENT), device="cpu")
    env = make_env("SafetyRacecarGoal1", hazards=20)
    t0 = time.perf_counter()
    raw = record(lambda obs: agent.predict(obs, deterministic=False)[0], env, episodes, seed)
    task = env.unwrapped.task
    dt = float(task.sim_conf.frameskip_binom_n * task.model.opt.timestep)
    save(DATA / "racecar_demos.npz", raw, dict(
        source=f"{AGENT.relative_to(ROOT)} (stochastic policy, torch seed {seed})",
        env="SafetyRacecarGoal1, 20 hazards (examples.safety_gym.env.make_env)",
        seed=seed, episodes=episodes, dt=dt))
    print(f"{len(raw)} episodes in {time.perf_counter() - t0:.0f} s, dt {dt}")


def multi(episodes: int, seed: int) -> None:
    from examples.safety_gym.multi.agents import go_to_goals, make_env, record

    env_kw = dict(hazards=20, vases=1, max_steps=1000)
    env = make_env(env_kw)
    raw = [e["columns"] for e in record(go_to_goals(env), env, episodes, seed)]
    save(DATA / "multi_demos.npz", raw, dict(
        source="examples.safety_gym.multi.agents.go_to_goals (scripted)", env=f"MultiGoalEnv({env_kw})",
        seed=seed, episodes=episodes, dt=float(env.dynamics.dt)))
    print(f"{len(raw)} episodes, dt {env.dynamics.dt}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("which", choices=("single", "multi"))
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=500)
    a = ap.parse_args()
    DATA.mkdir(parents=True, exist_ok=True)
    (single if a.which == "single" else multi)(a.episodes, a.seed)


if __name__ == "__main__":
    main()
