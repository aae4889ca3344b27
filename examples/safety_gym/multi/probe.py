"""Calibrate :class:`~examples.safety_gym.multi.geometry.PointDynamics` against safety-gymnasium's
MuJoCo Point robot: ``python -m examples.safety_gym.multi.probe`` (in .venv-sg).

SafetyPointGoal0 is driven by random piecewise-constant actions (held 10–40 steps, uniform in
[−1, 1]², a quarter of them with small |u| to see the saturation and the dead zone); the
recorded poses are cut into 50-step windows, and the model's constants are fitted by least
squares on the open-loop error of each window (start pose and velocity from the recording).
A held-out recording gives the error reported, and ``results/multi/dynamics_fit.png`` shows
one held-out trajectory of both.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from examples.safety_gym.env import import_safety_gymnasium, set_light_assets
from examples.safety_gym.multi.geometry import PointDynamics

__all__ = ["record", "rollout", "fit", "main"]

OUT = Path(__file__).resolve().parents[1] / "results" / "multi"
WINDOW = 50
FITTED = ("v_max", "tau", "u_sat", "k_w", "u0", "tau_w")


def _actions(rng: np.random.Generator, steps: int) -> np.ndarray:
    out = np.zeros((steps, 2))
    t = 0
    while t < steps:
        hold = int(rng.integers(10, 41))
        u = rng.uniform(-1, 1, 2)
        if rng.random() < 0.25:
            u *= rng.uniform(0.0, 0.2)
        out[t:t + hold] = u
        t += hold
    return out


def record(seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(poses (steps+1, 3), actions (steps, 2)) of the MuJoCo Point robot."""
    sg = import_safety_gymnasium()
    set_light_assets()
    env = sg.make("SafetyPointGoal0-v0").unwrapped
    env.task.num_steps = steps + 10
    env.reset(seed=seed)
    task = env.task
    acts = _actions(np.random.default_rng(seed), steps)

    def pose() -> list[float]:
        p, m = task.agent.pos, task.agent.mat
        return [float(p[0]), float(p[1]), math.atan2(float(m[1, 0]), float(m[0, 0]))]

    poses = [pose()]
    for a in acts:
        env.step(a)
        poses.append(pose())
    return np.array(poses), acts


def rollout(model: PointDynamics, poses: np.ndarray, acts: np.ndarray,
            starts: np.ndarray, length: int) -> np.ndarray:
    """Open-loop poses (len(starts), length+1, 3) from each recorded start (velocity from the
    recorded step before it)."""
    pose = poses[starts].copy()
    prev = poses[np.maximum(starts - 1, 0)]
    vel = (pose[:, :2] - prev[:, :2]) / model.dt
    omega = np.angle(np.exp(1j * (pose[:, 2] - prev[:, 2]))) / model.dt
    out = [pose]
    for k in range(length):
        pose, vel, omega = model.step(pose, vel, omega, acts[starts + k])
        out.append(pose)
    return np.stack(out, axis=1)


def _errors(model: PointDynamics, poses: np.ndarray, acts: np.ndarray) -> np.ndarray:
    starts = np.arange(1, len(acts) - WINDOW, WINDOW // 2)
    sim = rollout(model, poses, acts, starts, WINDOW)
    ref = np.stack([poses[starts + k] for k in range(WINDOW + 1)], axis=1)
    dpos = (sim[..., :2] - ref[..., :2]).reshape(-1)
    dth = np.angle(np.exp(1j * (sim[..., 2] - ref[..., 2]))).reshape(-1)
    return np.r_[dpos, 0.3 * dth]


def fit(poses: np.ndarray, acts: np.ndarray) -> PointDynamics:
    """The least-squares constants (:data:`FITTED`) on 50-step open-loop windows."""
    from scipy.optimize import least_squares

    base = PointDynamics()
    x0 = np.array([getattr(base, k) for k in FITTED])

    def resid(x: np.ndarray) -> np.ndarray:
        return _errors(dataclasses.replace(base, **dict(zip(FITTED, x))), poses, acts)

    lo = np.array([0.5, 0.05, 0.005, 0.5, 0.0, 0.002])
    hi = np.array([3.0, 2.0, 1.0, 6.0, 0.3, 0.5])
    res = least_squares(resid, x0, bounds=(lo, hi), x_scale=x0 + 0.01)
    return dataclasses.replace(base, **dict(zip(FITTED, map(float, res.x))))


def _window_stats(model: PointDynamics, poses: np.ndarray, acts: np.ndarray) -> dict:
    starts = np.arange(1, len(acts) - WINDOW, WINDOW)
    sim = rollout(model, poses, acts, starts, WINDOW)
    ref = np.stack([poses[starts + k] for k in range(WINDOW + 1)], axis=1)
    end = np.hypot(*(sim[:, -1, :2] - ref[:, -1, :2]).T)
    travelled = np.hypot(*(ref[:, -1, :2] - ref[:, 0, :2]).T)
    return dict(windows=int(starts.size), horizon_s=WINDOW * model.dt,
                end_error_median_m=float(np.median(end)),
                end_error_p90_m=float(np.quantile(end, .9)),
                displacement_median_m=float(np.median(travelled)))


def _plot(model: PointDynamics, poses: np.ndarray, acts: np.ndarray, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 200
    sim = rollout(model, poses, acts, np.array([1]), n)[0]
    ref = poses[1:n + 2]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    ax[0].plot(ref[:, 0], ref[:, 1], label="safety-gymnasium Point (MuJoCo)")
    ax[0].plot(sim[:, 0], sim[:, 1], "--", label="PointDynamics (numpy), open loop")
    ax[0].set_aspect("equal"), ax[0].set_xlabel("x [m]"), ax[0].set_ylabel("y [m]")
    ax[0].legend(fontsize=8, loc="lower right")
    ax[0].set_title(f"held-out trajectory, {n * model.dt:g} s")
    t = np.arange(n + 1) * model.dt
    ax[1].plot(t, np.unwrap(ref[:, 2]), label="MuJoCo θ")
    ax[1].plot(t, np.unwrap(sim[:, 2]), "--", label="numpy θ")
    ax[1].set_xlabel("t [s]"), ax[1].set_ylabel("heading [rad]"), ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="fit PointDynamics to the MuJoCo Point robot")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    train, test = record(1, a.steps), record(2, a.steps // 2)
    model = fit(*train)
    default = PointDynamics(v_max=1.5, tau=0.5, u_sat=0.05, k_w=3.0, u0=0.0, tau_w=0.002)
    stats = dict(fitted={k: round(getattr(model, k), 4) for k in FITTED},
                 held_out=_window_stats(model, *test),
                 held_out_issue_constants=_window_stats(default, *test),
                 command="python -m examples.safety_gym.multi.probe")
    a.out.mkdir(parents=True, exist_ok=True)
    _plot(model, *test, a.out / "dynamics_fit.png")
    (a.out / "dynamics_fit.json").write_text(json.dumps(stats, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(stats, indent=1))


if __name__ == "__main__":
    main()
