"""examples/safety_gym/env.py: the Racecar reach-avoid env (issue #14).

Needs the experiment's own environment (``./run sg-setup``, then ``./run sg-test``); skipped
where safety-gymnasium is not installed, as in the main .venv (gymnasium ≥ 1.0 breaks it).
"""
from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

if importlib.util.find_spec("safety_gymnasium") is None:
    pytest.skip("safety-gymnasium is not installed here (it needs gymnasium 0.28 and its own "
                "environment): ./run sg-test runs these tests in .venv-sg", allow_module_level=True)

import mujoco  # noqa: E402

import tbtc  # noqa: E402
from examples.safety_gym.env import (TerminateOutsideMap, UnitActions,  # noqa: E402
                                     import_safety_gymnasium, make_env)
from examples.safety_gym.spec import SPEC_PATH, signal_map, signals  # noqa: E402
from tbtc.errors import UsageError  # noqa: E402
from tbtc.rl import TBTRewardWrapper  # noqa: E402

LAYOUT_KEYS = {"x", "y", "yaw", "goal", "hazards", "vases", "cost", "collision", "out_of_map"}


@pytest.fixture(scope="module")
def env():
    e = make_env("SafetyRacecarGoal1")
    yield e
    e.close()


def _task(e):
    return e.unwrapped.task


def _still(e):
    return np.zeros(e.action_space.shape)


def test_import_turns_array_defaults_into_per_instance_copies():
    sg = import_safety_gymnasium()
    from safety_gymnasium.assets.geoms import Hazards

    a, b = Hazards(), Hazards()
    assert np.array_equal(a.color, b.color) and a.color is not b.color
    assert sg.make("SafetyRacecarGoal1-v0").unwrapped.task.hazards.num == 8


def test_actions_in_the_unit_box_map_onto_the_cars_box(env):
    assert env.action_space.low.tolist() == [-1.0, -1.0]
    assert env.action_space.high.tolist() == [1.0, 1.0]
    unit = env
    while not isinstance(unit, UnitActions):
        unit = unit.env
    inner = unit.env.action_space
    assert np.allclose(unit.action(np.array([-1.0, -1.0])), inner.low)
    assert np.allclose(unit.action(np.array([1.0, 1.0])), inner.high)
    assert np.allclose(unit.action(np.array([0.0, 0.5])), [0.0, 0.5 * inner.high[1]])
    assert np.allclose(unit.action(np.array([7.0, -3.0])), [inner.high[0], inner.low[1]])
    assert inner.high[0] == pytest.approx(20.0) and inner.high[1] == pytest.approx(0.785)


def test_info_carries_pose_and_layout_on_reset_and_step(env):
    _, info = env.reset(seed=1)
    assert LAYOUT_KEYS <= info.keys()
    task = _task(env)
    assert task.hazards.num == 20 and info["hazards"].shape == (20, 2)
    assert info["vases"].shape == (1, 2)
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(np.array([0.5, 0.2]))
        assert LAYOUT_KEYS <= info.keys() and not truncated
    pos, mat = task.agent.pos, task.agent.mat
    assert (info["x"], info["y"]) == pytest.approx((pos[0], pos[1]))
    assert (math.cos(info["yaw"]), math.sin(info["yaw"])) == pytest.approx((mat[0, 0], mat[1, 0]))
    assert info["goal"] == pytest.approx(task.goal.pos[:2])
    assert info["hazards"] == pytest.approx(np.array([p[:2] for p in task.hazards.pos]))


def test_a_new_reset_draws_a_new_layout(env):
    _, first = env.reset(seed=1)
    _, second = env.reset(seed=2)
    assert not np.allclose(first["goal"], second["goal"])
    assert not np.allclose(first["hazards"], second["hazards"])


def test_reaching_the_goal_terminates(env):
    _, info = env.reset(seed=4)
    task = _task(env)
    task.model.body("goal").pos[:2] = [info["x"], info["y"]]     # the goal under the car
    mujoco.mj_forward(task.model, task.data)
    _, _, terminated, _, info = env.step(_still(env))
    assert terminated and info["goal_met"] and not info["collision"]


def test_touching_a_vase_terminates(env):
    _, info = env.reset(seed=5)
    task = _task(env)
    joint = task.model.body("vase0").jntadr[0]
    qpos = task.model.jnt_qposadr[joint]
    task.data.qpos[qpos:qpos + 2] = [info["x"], info["y"]]       # the vase on the car
    mujoco.mj_forward(task.model, task.data)
    _, _, terminated, _, info = env.step(_still(env))
    assert terminated and info["collision"]


def test_leaving_the_map_terminates():
    e = make_env(map_bound=1.0)
    for seed in range(20):
        _, info = e.reset(seed=seed)
        if max(abs(info["x"]), abs(info["y"])) < 0.9:
            break
    task = _task(e)
    # the agent hangs on a free joint, whose first three qpos are its position
    assert task.model.joint("agent").type[0] == mujoco.mjtJoint.mjJNT_FREE
    task.data.qpos[task.model.joint("agent").qposadr[0]] = 1.2
    mujoco.mj_forward(task.model, task.data)
    _, _, terminated, _, info = e.step(_still(e))
    assert terminated and info["out_of_map"] and not info.get("goal_met", False)
    e.close()


def test_an_episode_inside_the_map_does_not_end_early(env):
    env.reset(seed=6)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(_still(env))
        assert not (terminated or truncated or info["out_of_map"] or info["collision"])


@pytest.mark.parametrize("bound", [0, -1.0, float("nan"), "2"])
def test_a_map_bound_must_be_a_positive_length(env, bound):
    with pytest.raises(UsageError, match="map bound"):
        TerminateOutsideMap(env, bound)


def test_counts_are_set_before_the_first_reset():
    e = make_env("SafetyRacecarGoal2", hazards=12, vases=3)
    _, info = e.reset(seed=0)
    assert info["hazards"].shape == (12, 2) and info["vases"].shape == (3, 2)
    with pytest.raises(UsageError, match="no hazards"):
        make_env("SafetyRacecarGoal0")
    with pytest.raises(UsageError, match="not a Safety-Gymnasium level"):
        make_env("SafetyRacecarGoal9")
    e.close()


def test_the_monitor_reads_the_racecar_spec_online_as_offline(env):
    spec = tbtc.load(SPEC_PATH)
    wrapped = TBTRewardWrapper(make_env(), spec, signal_map)
    _, info = wrapped.reset(seed=7)
    samples = [signals(info)]
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, _, terminated, truncated, info = wrapped.step(rng.uniform(-1, 1, 2))
        samples.append(signals(info))
        if terminated or truncated:
            break
    trace = {name: np.array([s[name] for s in samples]) for name in samples[0]}
    assert set(trace) == {s.name for s in spec.signals}
    assert info["tbt_robustness"] == pytest.approx(spec.robustness(trace), abs=1e-9)
