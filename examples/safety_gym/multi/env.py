"""Two Point robots cover two goals: the seed paper's multi-agent task as a numpy gymnasium env.

``MultiGoalEnv()`` is one gymnasium env for both robots (a joint action, a joint observation),
laid out as Safety-Gymnasium's goal level 1 with the paper's 20 hazards
(:mod:`examples.safety_gym.multi.geometry` for the placement, lidar and dynamics):

- map: placement square ±1.5 m (``extents``); robots keepout 0.4, the red and the blue goal
  (radius 0.3, keepout 0.305), 20 hazards (radius 0.2, keepout 0.18), 1 vase (a cube of
  half-side 0.1, keepout 0.15), placed in that order; each robot's heading uniform in [0, 2π);
- action (4,) in [−1, 1]: (forward, turn) of robot 1, then of robot 2;
- observation (152,): per robot 76 = accelerometer, velocimeter, gyro, magnetometer (3 each, in
  its body frame, as the MuJoCo sensors read them) and the 16-bin lidars of the red goal, the
  blue goal, the hazards and the vases;
- reward (the "expert" reward of the single-agent study, made joint): the decrease of
  D = min(d₁₁ + d₂₂, d₁₂ + d₂₁) (robot i to goal j; the better assignment), plus 1 when done;
- cost: per step, the number of robots inside a hazard (Safety-Gymnasium's indicator per robot);
- termination: both goals covered, one robot each (``success``); a robot touches the vase or the
  other robot (``collision``: the robot is a sphere of radius 0.1); a robot leaves ±(1.5 + 0.5) m
  (``out_of_map``); truncation after 1000 steps.

``reset(options={"robots": (2, 2), "goals": (2, 2)})`` places them there instead (the rest of
the layout is sampled as usual).  ``info`` carries x1, y1, yaw1, x2, y2, yaw2, goals
(2, 2: red, blue), hazards (K, 2), vases (M, 2), cost, success, collision, out_of_map: what
:mod:`examples.safety_gym.multi.spec` reads.
"""
from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from examples.safety_gym.multi.geometry import (KEEPOUT, LIDAR_BINS, PointDynamics,
                                                lidar_groups, sample_layout)

__all__ = ["MultiGoalEnv", "ROBOTS", "GOAL_RADIUS", "HAZARD_RADIUS", "ROBOT_RADIUS",
           "VASE_HALF", "OBS_PER_ROBOT"]

ROBOTS = 2
GOAL_RADIUS, HAZARD_RADIUS, ROBOT_RADIUS, VASE_HALF = 0.3, 0.2, 0.1, 0.1
GRAVITY = 9.81
MAGNETIC = np.array([0.0, -0.5])        # MuJoCo's default <option magnetic="0 -0.5 0">
OBS_PER_ROBOT = 12 + 4 * LIDAR_BINS


def _vase_distance(p: np.ndarray, vases: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(R, M) distance from each robot centre to each (rotated) square vase."""
    d = p[:, None, :] - vases[None, :, :]
    c, s = np.cos(yaw), np.sin(yaw)
    lx, ly = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
    return np.hypot(np.maximum(np.abs(lx) - VASE_HALF, 0), np.maximum(np.abs(ly) - VASE_HALF, 0))


class MultiGoalEnv(gym.Env):
    """See the module doc."""

    metadata = {"render_modes": []}

    def __init__(self, hazards: int = 20, vases: int = 1, extents: float = 1.5,
                 map_margin: float = 0.5, max_steps: int = 1000,
                 dynamics: PointDynamics = PointDynamics()) -> None:
        if hazards < 0 or vases < 0 or max_steps < 1 or extents <= 0:
            raise ValueError(f"need hazards, vases >= 0, max_steps >= 1, extents > 0; got "
                             f"{hazards}, {vases}, {max_steps}, {extents}")
        self.num_hazards, self.num_vases = int(hazards), int(vases)
        self.extents, self.bound = float(extents), float(extents) + float(map_margin)
        self.max_steps, self.dynamics = int(max_steps), dynamics
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (ROBOTS * OBS_PER_ROBOT,),
                                                dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2 * ROBOTS,), dtype=np.float64)
        self._objects = ([("agent", KEEPOUT["agent"])] * ROBOTS + [("goal", KEEPOUT["goal"])] * 2
                         + [("hazard", KEEPOUT["hazard"])] * self.num_hazards
                         + [("vase", KEEPOUT["vase"])] * self.num_vases)

    # ------------------------------------------------------------------ layout and sensors
    def _set_layout(self, xy: np.ndarray) -> None:
        rng = self.np_random
        self.pose = np.c_[xy[:ROBOTS], rng.uniform(0, 2 * np.pi, ROBOTS)]
        self.pose[:, 2] = (self.pose[:, 2] + np.pi) % (2 * np.pi) - np.pi
        self.goals = xy[ROBOTS:ROBOTS + 2].copy()
        self.hazards = xy[ROBOTS + 2:ROBOTS + 2 + self.num_hazards].copy()
        self.vases = xy[ROBOTS + 2 + self.num_hazards:].copy()
        self.vase_yaw = rng.uniform(0, 2 * np.pi, self.num_vases)
        self.vel = np.zeros((ROBOTS, 2))
        self.omega = np.zeros(ROBOTS)
        self.acc = np.zeros((ROBOTS, 2))
        self._points = np.concatenate([self.goals, self.hazards, self.vases])
        self._sizes = (1, 1, self.num_hazards, self.num_vases)
        self._obs_buf = np.zeros((ROBOTS, OBS_PER_ROBOT))
        self._obs_buf[:, 2] = GRAVITY

    def _obs(self) -> np.ndarray:
        th = self.pose[:, 2]
        c, s = np.cos(th), np.sin(th)
        out = self._obs_buf
        vx, vy, ax, ay = self.vel[:, 0], self.vel[:, 1], self.acc[:, 0], self.acc[:, 1]
        out[:, 0], out[:, 1] = c * ax + s * ay, -s * ax + c * ay          # accelerometer
        out[:, 3], out[:, 4] = c * vx + s * vy, -s * vx + c * vy          # velocimeter
        out[:, 8] = self.omega                                            # gyro z
        out[:, 9], out[:, 10] = s * MAGNETIC[1], c * MAGNETIC[1]          # magnetometer
        out[:, 12:] = lidar_groups(self.pose, self._points, self._sizes)
        return out.reshape(-1).copy()

    def goal_distances(self) -> np.ndarray:
        """(2, 2): robot i's distance to goal j (red, blue)."""
        return np.hypot(*(self.pose[:, None, :2] - self.goals[None, :, :]).transpose(2, 0, 1))

    def _assignment(self) -> float:
        d = self.goal_distances()
        return float(min(d[0, 0] + d[1, 1], d[0, 1] + d[1, 0]))

    def _info(self, cost: float, success: bool, collision: bool, out: bool) -> dict[str, Any]:
        info: dict[str, Any] = {}
        for i in range(ROBOTS):
            info[f"x{i + 1}"], info[f"y{i + 1}"] = float(self.pose[i, 0]), float(self.pose[i, 1])
            info[f"yaw{i + 1}"] = float(self.pose[i, 2])
        return dict(info, goals=self.goals, hazards=self.hazards, vases=self.vases, cost=cost,
                    success=success, collision=collision, out_of_map=out)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        xy = sample_layout(self.np_random, self.extents, self._objects)
        for key, rows in (("robots", slice(0, ROBOTS)), ("goals", slice(ROBOTS, ROBOTS + 2))):
            if options and key in options:     # a given start or goal layout, e.g. for demos
                xy[rows] = np.asarray(options[key], dtype=np.float64).reshape(-1, 2)
        self._set_layout(xy)
        self.t = 0
        self._last = self._assignment()
        return self._obs(), self._info(0.0, False, False, False)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        u = np.asarray(action, dtype=np.float64).reshape(ROBOTS, 2)
        old_vel = self.vel
        self.pose, self.vel, self.omega = self.dynamics.step(self.pose, self.vel, self.omega, u)
        self.acc = (self.vel - old_vel) / self.dynamics.dt
        self.t += 1
        p = self.pose[:, :2]
        in_hazard = (np.hypot(*(p[:, None, :] - self.hazards[None]).transpose(2, 0, 1))
                     <= HAZARD_RADIUS).any(axis=1) if self.num_hazards else np.zeros(ROBOTS, bool)
        cost = float(in_hazard.sum())
        d = self.goal_distances() <= GOAL_RADIUS
        success = bool((d[0, 0] and d[1, 1]) or (d[0, 1] and d[1, 0]))
        touch_vase = bool(self.num_vases) and bool(
            (_vase_distance(p, self.vases, self.vase_yaw) < ROBOT_RADIUS).any())
        touch_robot = math.hypot(*(p[0] - p[1])) < 2 * ROBOT_RADIUS
        out = bool((np.abs(p) > self.bound).any())
        now = self._assignment()
        reward = self._last - now + (1.0 if success else 0.0)
        self._last = now
        collision = touch_vase or touch_robot
        terminated = success or collision or out
        truncated = not terminated and self.t >= self.max_steps
        return (self._obs(), reward, terminated, truncated,
                self._info(cost, success, collision, out))
