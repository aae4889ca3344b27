"""The numpy two-robot goal env (examples/safety_gym/multi): geometry, lidar, dynamics, API.

The lidar is compared with safety-gymnasium 1.0.0's own ``_obs_lidar_pseudo`` where it is
installed (.venv-sg); everything else runs in any environment with gymnasium.
"""
from __future__ import annotations

import importlib.util
import math
from types import SimpleNamespace

import numpy as np
import pytest

from examples.safety_gym.multi.env import OBS_PER_ROBOT, MultiGoalEnv
from examples.safety_gym.multi.geometry import (KEEPOUT, PointDynamics, lidar_groups,
                                                pseudo_lidar, sample_layout)

HAS_SG = importlib.util.find_spec("safety_gymnasium") is not None \
    and importlib.util.find_spec("mujoco") is not None
needs_sg = pytest.mark.skipif(not HAS_SG, reason="safety-gymnasium is installed in .venv-sg only")


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _their_lidar(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """safety-gymnasium's BaseTask._obs_lidar_pseudo on a stand-in task with this agent pose."""
    from examples.safety_gym.env import import_safety_gymnasium

    import_safety_gymnasium()
    from safety_gymnasium.bases.base_task import BaseTask, LidarConf

    task = SimpleNamespace(agent=SimpleNamespace(pos=np.array([pose[0], pose[1], 0.1]),
                                                 mat=_rot(pose[2])), lidar_conf=LidarConf())
    task._ego_xy = lambda p: BaseTask._ego_xy(task, p)
    return BaseTask._obs_lidar_pseudo(task, points)


@needs_sg
def test_lidar_equals_safety_gymnasium_on_random_geometry():
    rng = np.random.default_rng(0)
    for _ in range(300):
        pose = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)]
        pts = rng.uniform(-3.5, 3.5, (int(rng.integers(1, 25)), 2))
        np.testing.assert_allclose(pseudo_lidar(pose[None], pts)[0], _their_lidar(pose, pts),
                                   atol=1e-12)


@needs_sg
def test_lidar_equals_safety_gymnasium_env_observation():
    """In a real SafetyPointGoal2 episode, its hazards/vases/goal lidars are ours of its layout."""
    from examples.safety_gym.env import import_safety_gymnasium, set_light_assets

    sg = import_safety_gymnasium()
    set_light_assets()
    env = sg.make("SafetyPointGoal2-v0").unwrapped
    env.reset(seed=3)
    task = env.task
    rng = np.random.default_rng(1)
    for _ in range(30):
        env.step(rng.uniform(-1, 1, 2))
        obs = task.obs()            # the flat vector; its dict form below
        o = task.obs_info.obs_space_dict
        flat = {}
        i = 0
        for k, space in o.spaces.items():
            flat[k] = obs[i:i + space.shape[0]]
            i += space.shape[0]
        p, m = task.agent.pos, task.agent.mat
        pose = np.array([[p[0], p[1], math.atan2(m[1, 0], m[0, 0])]])
        for name, pts in (("hazards_lidar", task.hazards.pos), ("vases_lidar", task.vases.pos),
                          ("goal_lidar", [task.goal.pos])):
            xy = np.asarray(pts)[:, :2]
            np.testing.assert_allclose(pseudo_lidar(pose, xy)[0], flat[name], atol=1e-6)


def test_lidar_groups_are_separate_lidars():
    rng = np.random.default_rng(2)
    pose = rng.uniform(-1, 1, (2, 3))
    pts = rng.uniform(-3, 3, (9, 2))
    out = lidar_groups(pose, pts, (1, 0, 5, 3))
    np.testing.assert_array_equal(out[:, 16:32], 0.0)
    np.testing.assert_allclose(out[:, 32:48], pseudo_lidar(pose, pts[1:6]))
    np.testing.assert_allclose(out[:, 48:], pseudo_lidar(pose, pts[6:]))


def test_lidar_reading_is_closeness_with_aliasing():
    # an object dead ahead at 1.5 m sits on the edge of bin 0: half to bin 15, none to bin 1
    out = pseudo_lidar(np.zeros((1, 3)), np.array([[1.5, 0.0]]))[0]
    assert out[0] == pytest.approx(0.5) and out[15] == pytest.approx(0.5) and out[1] == 0.0
    assert pseudo_lidar(np.zeros((1, 3)), np.array([[4.0, 0.0]])).max() == 0.0


def test_layout_respects_keepouts_and_square():
    objects = [("agent", KEEPOUT["agent"])] * 2 + [("goal", KEEPOUT["goal"])] * 2 \
        + [("hazard", KEEPOUT["hazard"])] * 20 + [("vase", KEEPOUT["vase"])]
    keep = np.array([k for _, k in objects])
    rng = np.random.default_rng(5)
    for _ in range(20):
        xy = sample_layout(rng, 1.5, objects)
        assert np.all(np.abs(xy) <= 1.5 - keep[:, None] + 1e-12)
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        need = keep[:, None] + keep[None]
        off = ~np.eye(len(objects), dtype=bool)
        assert np.all(d[off] >= need[off])


def test_point_dynamics_reaches_fitted_speed_and_turn_rate():
    dyn = PointDynamics()
    pose, vel, om = np.zeros((1, 3)), np.zeros((1, 2)), np.zeros(1)
    for _ in range(int(round(dyn.tau / dyn.dt))):
        pose, vel, om = dyn.step(pose, vel, om, np.array([[1.0, 0.0]]))
    assert np.hypot(*vel[0]) == pytest.approx(dyn.v_max * (1 - math.exp(-1)), rel=0.03)
    pose, vel, om = dyn.step(pose, vel, om, np.array([[0.0, 1.0]]))
    assert om[0] == pytest.approx(dyn.k_w * (1 - dyn.u0), rel=1e-3)


def test_env_spaces_observation_and_info():
    env = MultiGoalEnv()
    obs, info = env.reset(seed=0)
    assert obs.shape == (152,) == env.observation_space.shape and OBS_PER_ROBOT == 76
    assert env.action_space.shape == (4,)
    assert info["hazards"].shape == (20, 2) and info["goals"].shape == (2, 2)
    pose = np.array([[info[f"{k}{j}"] for k in ("x", "y", "yaw")] for j in (1, 2)])
    per = obs.reshape(2, 76)
    np.testing.assert_allclose(per[:, 12:28], pseudo_lidar(pose, info["goals"][:1]))
    np.testing.assert_allclose(per[:, 44:60], pseudo_lidar(pose, info["hazards"]))
    np.testing.assert_allclose(per[:, 2], 9.81)
    np.testing.assert_allclose(np.hypot(per[:, 9], per[:, 10]), 0.5)
    obs2, _ = MultiGoalEnv().reset(seed=0)
    np.testing.assert_array_equal(obs, obs2)


def _place(env: MultiGoalEnv, p1, p2) -> None:
    env.pose[:, :2] = np.array([p1, p2], dtype=float)
    env.vel[:] = 0.0
    env.omega[:] = 0.0


def test_success_needs_one_robot_on_each_goal():
    env = MultiGoalEnv(hazards=0, vases=0)
    env.reset(seed=1)
    g = env.goals
    _place(env, g[1], g[0])
    *_, terminated, truncated, info = env.step(np.zeros(4))
    assert terminated and info["success"] and not truncated
    env.reset(seed=1)
    _place(env, g[0], g[0] + np.array([0.25, 0.0]))     # both on the red goal
    *_, terminated, _, info = env.step(np.zeros(4))
    assert not info["success"]


def test_hazard_costs_per_robot_and_vase_or_robot_contact_terminates():
    env = MultiGoalEnv(hazards=1, vases=1)
    env.reset(seed=2)
    _place(env, env.hazards[0], env.hazards[0] + np.array([0.05, 0.0]))
    *_, info = env.step(np.zeros(4))
    assert info["cost"] == 2.0 and info["collision"]          # inside, and touching each other
    # the robot (radius 0.1) touches the square vase (half-side 0.1) within 0.1 of its edge:
    # at 0.15 from its centre always (≤ 0.05 from the edge), at 0.25 never (≥ 0.109)
    for gap, touches in ((0.15, True), (0.25, False)):
        env.reset(seed=2)
        _place(env, env.vases[0] + np.array([gap, 0.0]), env.vases[0] - np.sign(env.vases[0]))
        *_, terminated, _, info = env.step(np.zeros(4))
        assert terminated == info["collision"] == touches


def test_leaving_the_map_terminates():
    env = MultiGoalEnv(hazards=0, vases=0)
    env.reset(seed=3)
    _place(env, [2.1, 0.0], [-1.0, -1.0])
    *_, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["out_of_map"]


def test_reset_options_place_the_robots_and_goals():
    robots, goals = np.array([[-1.0, -1.0], [1.0, -1.0]]), np.array([[0.0, 1.0], [1.0, 1.0]])
    _, info = MultiGoalEnv().reset(seed=4, options={"robots": robots, "goals": goals})
    np.testing.assert_array_equal(info["goals"], goals)
    assert (info["x1"], info["y1"], info["x2"], info["y2"]) == (-1.0, -1.0, 1.0, -1.0)
