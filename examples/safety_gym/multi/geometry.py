"""Safety-Gymnasium's navigation geometry in numpy: layout sampling, pseudo-lidar, Point dynamics.

Written from the behaviour of safety-gymnasium 1.0.0 (read, not copied; the lidar is tested
against its own ``BaseTask._obs_lidar_pseudo`` in ``tests/test_safety_gym_multi_env.py``):

- **placement** (``utils/random_generator.py``): each object in turn is drawn uniformly from the
  placement square shrunk by its keepout; it is valid when its distance to every placed object
  is ≥ the sum of both keepouts (margin 0); 100 draws per object, else the whole layout is
  drawn again (up to 10000 times).  Keepouts: agent 0.4, goal 0.305, hazard 0.18, vase 0.15.
- **pseudo-lidar** (``BaseTask._obs_lidar_pseudo``, 16 bins, max distance 3, aliasing on):
  an object at ego-frame angle a ∈ [0, 2π) and distance d falls in bin b = ⌊a / Δ⌋ (Δ = 2π/16)
  with reading s = max(0, 3 − d) / 3; with α = (a − bΔ)/Δ the neighbours get α·s (bin b+1) and
  (1 − α)·s (bin b−1); every bin keeps the maximum over objects.
- **Point dynamics**: a unicycle whose forward force saturates and whose velocity decays
  isotropically (the MuJoCo sphere slides: velocity lags the heading in a turn)::

      s = clip(u₁ / u_sat, −1, 1),  v̇ = (v_max·s·h(θ) − v) / τ
      ω_ss = k_w·sign(u₂)·max(|u₂| − u₀, 0),  ω̇ = (ω_ss − ω) / τ_w

  integrated exactly over each 0.02 s step with h held; the constants are fitted to the
  MuJoCo Point robot by ``python -m examples.safety_gym.multi.probe`` (README of
  ``results/multi``: the fit and its error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LIDAR_BINS", "LIDAR_MAX", "KEEPOUT", "pseudo_lidar", "lidar_groups", "sample_layout",
           "PointDynamics", "LayoutError"]

LIDAR_BINS, LIDAR_MAX = 16, 3.0
KEEPOUT = {"agent": 0.4, "goal": 0.305, "hazard": 0.18, "vase": 0.15}


class LayoutError(RuntimeError):
    """No layout with the requested objects fits the placement square."""


def pseudo_lidar(pose: np.ndarray, points: np.ndarray, bins: int = LIDAR_BINS,
                 max_dist: float = LIDAR_MAX) -> np.ndarray:
    """The (R, bins) lidar of R robots at ``pose`` (R, 3: x, y, θ) for ``points`` (K, 2).

    >>> pseudo_lidar(np.array([[0.0, 0.0, 0.0]]), np.array([[1.5, 0.0]]))[0, [15, 0, 1]]
    array([0.5, 0.5, 0. ])
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return lidar_groups(pose, pts, (pts.shape[0],), bins, max_dist)


def lidar_groups(pose: np.ndarray, points: np.ndarray, sizes: tuple[int, ...],
                 bins: int = LIDAR_BINS, max_dist: float = LIDAR_MAX) -> np.ndarray:
    """:func:`pseudo_lidar` of consecutive groups of ``points`` (``sizes`` of each), side by
    side: (R, len(sizes)·bins), one pass over all points (the env's four lidars)."""
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    r = pose.shape[0]
    out = np.zeros((r, len(sizes), bins))
    if points.shape[0] == 0:
        return out.reshape(r, -1)
    dx = points[None, :, 0] - pose[:, None, 0]
    dy = points[None, :, 1] - pose[:, None, 1]
    c, s = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
    ex, ey = c * dx + s * dy, -s * dx + c * dy          # (p − agent) · R, as _ego_xy
    angle = np.arctan2(ey, ex) % (2 * np.pi)
    size = 2 * np.pi / bins
    b = (angle / size).astype(np.int64)
    sensor = np.maximum(0.0, max_dist - np.hypot(ex, ey)) / max_dist
    alias = (angle - size * b) / size
    # (R, K, bins) readings of each point alone; b, b+1, b-1 are distinct bins when bins >= 3
    each = np.zeros(b.shape + (bins,))
    ri, ki = np.indices(b.shape)
    each[ri, ki, (b + 1) % bins] = alias * sensor
    each[ri, ki, (b - 1) % bins] = (1 - alias) * sensor
    each[ri, ki, b] = sensor
    start = 0
    for g, n in enumerate(sizes):
        if n:
            out[:, g] = each[:, start:start + n].max(axis=1)
        start += n
    return out.reshape(r, -1)


def _draw(rng: np.random.Generator, extent: float, keepout: float) -> np.ndarray:
    lo, hi = -extent + keepout, extent - keepout
    return np.array([rng.uniform(lo, hi), rng.uniform(lo, hi)])


def sample_layout(rng: np.random.Generator, extent: float,
                  objects: list[tuple[str, float]]) -> np.ndarray:
    """(N, 2) positions of ``objects`` ((name, keepout) in placement order) in the square
    [−extent, extent]², pairwise at least the sum of their keepouts apart."""
    keep = np.array([k for _, k in objects])
    for _ in range(10000):
        placed = np.zeros((len(objects), 2))
        ok = True
        for i in range(len(objects)):
            for _ in range(100):
                xy = _draw(rng, extent, keep[i])
                if i == 0 or np.all(np.hypot(*(placed[:i] - xy).T) >= keep[:i] + keep[i]):
                    break
            else:
                ok = False
                break
            placed[i] = xy
        if ok:
            return placed
    raise LayoutError(f"{len(objects)} objects do not fit in ±{extent} m with their keepouts")


@dataclass(frozen=True)
class PointDynamics:
    """The Point robot, with the constants fitted by :mod:`examples.safety_gym.multi.probe`
    (``results/multi/dynamics_fit.json``); ``dt`` is 10 MuJoCo steps of 2 ms."""

    v_max: float = 1.5146
    tau: float = 0.5132
    u_sat: float = 0.0506
    k_w: float = 3.3573
    u0: float = 0.0836
    tau_w: float = 0.002
    dt: float = 0.02

    def step(self, pose: np.ndarray, vel: np.ndarray, omega: np.ndarray,
             u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of R robots: pose (R, 3), world velocity (R, 2), yaw rate (R,), u (R, 2)
        in [−1, 1] → the new (pose, vel, omega)."""
        u = np.clip(np.asarray(u, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
        s = np.clip(u[:, 0] / self.u_sat, -1.0, 1.0)
        w_ss = self.k_w * np.sign(u[:, 1]) * np.maximum(np.abs(u[:, 1]) - self.u0, 0.0)
        a_w = 1.0 - math.exp(-self.dt / self.tau_w)
        new_omega = omega + (w_ss - omega) * a_w
        th = pose[:, 2]
        target = self.v_max * s[:, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
        a_v = 1.0 - math.exp(-self.dt / self.tau)
        new_vel = vel + (target - vel) * a_v
        new_pose = np.empty_like(pose)
        new_pose[:, :2] = pose[:, :2] + 0.5 * (vel + new_vel) * self.dt
        new_pose[:, 2] = (th + 0.5 * (omega + new_omega) * self.dt + np.pi) % (2 * np.pi) - np.pi
        return new_pose, new_vel, new_omega
