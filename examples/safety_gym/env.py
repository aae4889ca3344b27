"""Safety-Gymnasium's Racecar reach-avoid task as the seed paper runs it (issue #14).

``make_env("SafetyRacecarGoal1")`` is a gymnasium env (0.28, what safety-gymnasium 1.0.0 needs)
built from small wrappers::

    UnitActions(TerminateOutsideMap(TerminateOnContact(SafetyToGymnasium(builder))))

- the task ends when the car reaches the goal (``mechanism_conf.continue_goal = False``; by
  default Safety-Gymnasium draws a new goal), touches a vase (a hard obstacle, for which the
  env only charges a cost) or leaves the map, ``|x| > bound or |y| > bound``;
- actions are in [-1, 1]² (the car's own are velocity in [-20, 20] and steering in
  [-0.785, 0.785], where SB3's initial policy noise, std 1, barely moves it);
- ``info`` of every reset and step carries the pose ``x``, ``y``, ``yaw`` (from
  ``task.agent.pos`` and ``task.agent.mat``), ``goal`` (2,), ``hazards`` (K, 2), ``vases``
  (M, 2) and ``cost``: what a TBT monitor needs (``examples.safety_gym.spec.signals``).

Importing safety-gymnasium 1.0.0 on Python 3.11 needs two fixes, made here at import time
(site-packages stays as installed): its dataclasses have numpy-array defaults, which 3.11
refuses (``ValueError: mutable default <class 'numpy.ndarray'> for field color``), and its
``__init__`` imports gymnasium-robotics, used only by the multi-agent tasks.  And every reset
recompiles the MuJoCo model, which reads six 2.8-4.7 MB PNG skybox images: ``set_light_assets``
swaps them for a built-in gradient (reset 3 s → tens of ms; lidar observations never see the
sky, only vision tasks would).
"""
from __future__ import annotations

import contextlib
import copy
import dataclasses
import importlib
import importlib.util
import math
import sys
import types
from collections.abc import Iterator
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from tbtc.errors import UsageError

__all__ = ["import_safety_gymnasium", "set_light_assets", "make_env", "default_map_bound",
           "layout_info", "SafetyToGymnasium", "TerminateOnContact", "TerminateOutsideMap",
           "UnitActions"]

MAP_MARGIN = 0.5
"""Metres beyond the square where the level places the car, goal and obstacles
(``placements_conf.extents``, ±1.5 m for Goal1, ±2 m for Goal2) that still count as the map:
about one car length of slack for a car that starts at the square's edge."""

_ROBOTICS = "gymnasium_robotics.envs.multiagent_mujoco.mujoco_multi"
_SKYBOX = {"@type": "skybox", "@builtin": "gradient", "@rgb1": "0.4 0.6 0.8", "@rgb2": "0 0 0",
           "@width": "32", "@height": "32"}


@contextlib.contextmanager
def _array_defaults_as_factories() -> Iterator[None]:
    """Let dataclasses with ndarray defaults be defined, as Python 3.10 did.

    3.11 refuses any unhashable default (3.10 only list, dict and set); such a default
    becomes ``default_factory=default.copy``, so each instance gets its own array.
    """
    original = dataclasses._get_field    # type: ignore[attr-defined]

    def get_field(cls: type, name: str, annotation: Any, *rest: Any) -> Any:
        default = cls.__dict__.get(name, dataclasses.MISSING)
        if isinstance(default, np.ndarray):
            setattr(cls, name, dataclasses.field(default_factory=default.copy))
        return original(cls, name, annotation, *rest)

    dataclasses._get_field = get_field    # type: ignore[attr-defined]
    try:
        yield
    finally:
        dataclasses._get_field = original    # type: ignore[attr-defined]


class _NoMultiAgentMujoco:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise UsageError("Safety-Gymnasium's multi-agent tasks need gymnasium-robotics, which "
                         "this environment (.venv-sg) does not install")


@contextlib.contextmanager
def _stand_in_for_gymnasium_robotics() -> Iterator[None]:
    """A placeholder for the one class safety-gymnasium imports from gymnasium-robotics."""
    if importlib.util.find_spec("gymnasium_robotics") is not None:
        yield
        return
    parts = _ROBOTICS.split(".")
    names = [".".join(parts[:i + 1]) for i in range(len(parts))]
    modules = {name: types.ModuleType(name) for name in names}
    modules[_ROBOTICS].MultiAgentMujocoEnv = _NoMultiAgentMujoco    # type: ignore[attr-defined]
    sys.modules.update(modules)
    try:
        yield
    finally:
        for name in names:      # what was imported holds its own reference
            sys.modules.pop(name, None)


def import_safety_gymnasium() -> types.ModuleType:
    """``import safety_gymnasium`` with the two Python 3.11 fixes (see the module doc)."""
    if "safety_gymnasium" in sys.modules:
        return sys.modules["safety_gymnasium"]
    try:
        with _array_defaults_as_factories(), _stand_in_for_gymnasium_robotics():
            return importlib.import_module("safety_gymnasium")
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] not in ("safety_gymnasium", "mujoco"):
            raise
        raise UsageError(f"the Safety-Gymnasium experiment needs its own environment ({exc.name} "
                         "is not installed here): ./run sg-setup makes .venv-sg") from exc


class _LightAssetsYaml:
    """Stands in for ``yaml`` inside ``safety_gymnasium.world``, whose ``World.build`` parses
    ``configs/assets.yaml`` on every reset: parsed once, with a built-in skybox."""

    def __init__(self, yaml: types.ModuleType) -> None:
        self.yaml = yaml
        self._parsed: dict[str, Any] = {}

    def load(self, stream: Any, Loader: Any = None) -> Any:    # noqa: N803 (yaml's name)
        key = getattr(stream, "name", None)
        if key is None:
            return self.yaml.load(stream, Loader=Loader)
        if key not in self._parsed:
            config = self.yaml.load(stream, Loader=Loader)
            if "skybox" in config.get("textures", {}):
                config["textures"]["skybox"] = dict(_SKYBOX)
            self._parsed[key] = config
        return copy.deepcopy(self._parsed[key])

    def __getattr__(self, name: str) -> Any:
        return getattr(self.yaml, name)


def set_light_assets(enabled: bool = True) -> None:
    """Build every later Safety-Gymnasium world (of this process) with a 32-pixel gradient
    skybox instead of six PNG images (``enabled=False`` restores them)."""
    world = importlib.import_module("safety_gymnasium.world")
    current = world.yaml
    plain = current.yaml if isinstance(current, _LightAssetsYaml) else current
    world.yaml = _LightAssetsYaml(plain) if enabled else plain


def _xy(points: Any) -> np.ndarray:
    return np.asarray([p[:2] for p in points], dtype=np.float64).reshape(-1, 2)


def layout_info(task: Any, hazards: np.ndarray | None = None) -> dict[str, Any]:
    """The car's pose and the episode's layout: x, y, yaw, goal (2,), hazards (K, 2), vases (M, 2).

    yaw = atan2(R[1, 0], R[0, 0]) of the car's rotation matrix R (the heading of its x axis).
    ``hazards``, when given, is used instead of reading them (they do not move in an episode).
    """
    pos, mat = task.agent.pos, task.agent.mat
    return {"x": float(pos[0]), "y": float(pos[1]),
            "yaw": math.atan2(float(mat[1, 0]), float(mat[0, 0])),
            "goal": np.asarray(task.goal.pos[:2], dtype=np.float64),
            "hazards": hazards if hazards is not None else
            _xy(task.hazards.pos if hasattr(task, "hazards") else []),
            "vases": _xy(task.vases.pos if hasattr(task, "vases") else [])}


class SafetyToGymnasium(gym.Wrapper):
    """Safety-Gymnasium's ``(obs, reward, cost, terminated, truncated, info)`` as gymnasium's
    five-tuple, with ``info["cost"]`` and the pose and layout of :func:`layout_info`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._hazards: np.ndarray | None = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        layout = layout_info(self.env.unwrapped.task)
        self._hazards = layout["hazards"]
        return obs, dict(info, cost=0.0, **layout)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, cost, terminated, truncated, info = self.env.step(action)
        layout = layout_info(self.env.unwrapped.task, self._hazards)
        return obs, reward, terminated, truncated, dict(info, cost=float(cost), **layout)


class TerminateOnContact(gym.Wrapper):
    """Ends the episode (terminated, ``info["collision"] = True``) when a geom of the car touches
    a geom whose name starts with ``prefix`` (``"vase"``: Safety-Gymnasium's hard obstacles)."""

    def __init__(self, env: gym.Env, prefix: str = "vase") -> None:
        if not prefix:
            raise UsageError("TerminateOnContact needs a non-empty geom name prefix, e.g. 'vase'")
        super().__init__(env)
        self.prefix = prefix
        self._car = self._obstacles = np.zeros(0, dtype=np.int64)

    def _geom_ids(self) -> None:
        # the model is compiled anew at every reset, so the ids are looked up each time
        # the car's geoms are unnamed: they are those under the body "agent"
        model = self.env.unwrapped.task.model
        root = np.asarray(model.body_rootid)[np.asarray(model.geom_bodyid)]
        self._car = np.flatnonzero(root == model.body("agent").id)
        names = [model.geom(i).name for i in range(model.ngeom)]
        self._obstacles = np.array([i for i, n in enumerate(names) if n.startswith(self.prefix)],
                                   dtype=np.int64)

    def touching(self) -> bool:
        """Whether the car touches an obstacle in the current MuJoCo state."""
        data = self.env.unwrapped.task.data
        n = int(data.ncon)
        if n == 0 or self._obstacles.size == 0:
            return False
        g1 = np.asarray(data.contact.geom1[:n])
        g2 = np.asarray(data.contact.geom2[:n])
        car1, car2 = np.isin(g1, self._car), np.isin(g2, self._car)
        hit1, hit2 = np.isin(g1, self._obstacles), np.isin(g2, self._obstacles)
        return bool(np.any((car1 & hit2) | (car2 & hit1)))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._geom_ids()
        return obs, dict(info, collision=False)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        hit = self.touching()
        return obs, reward, bool(terminated or hit), truncated, dict(info, collision=hit)


class TerminateOutsideMap(gym.Wrapper):
    """Ends the episode (terminated, ``info["out_of_map"] = True``) when ``|x| > bound`` or
    ``|y| > bound``, reading the pose ``info["x"]``, ``info["y"]`` of :class:`SafetyToGymnasium`."""

    def __init__(self, env: gym.Env, bound: float) -> None:
        if not (isinstance(bound, (int, float)) and math.isfinite(bound) and bound > 0):
            raise UsageError(f"the map bound is a half-width in metres > 0, got {bound!r}")
        super().__init__(env)
        self.bound = float(bound)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, dict(info, out_of_map=False)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        out = abs(info["x"]) > self.bound or abs(info["y"]) > self.bound
        return obs, reward, bool(terminated or out), truncated, dict(info, out_of_map=out)


class UnitActions(gym.ActionWrapper):
    """Actions in [-1, 1]ⁿ, mapped affinely onto the env's box: a = lo + (u + 1)(hi − lo)/2.

    gymnasium 0.28's ``RescaleAction`` rescales but keeps announcing the inner box as its
    ``action_space`` (fixed in 0.29), so SB3 would sample and clip in the wrong box.  Values
    outside [-1, 1] are clipped, as SB3 clips its Gaussian samples.
    """

    def __init__(self, env: gym.Env) -> None:
        space = env.action_space
        if not (isinstance(space, gym.spaces.Box) and space.is_bounded("both")):
            raise UsageError(f"UnitActions needs a bounded Box action space, got {space}")
        super().__init__(env)
        self._low = space.low.astype(np.float64)
        self._half = (space.high.astype(np.float64) - self._low) / 2.0
        self.action_space = gym.spaces.Box(-1.0, 1.0, space.shape, dtype=space.dtype)

    def action(self, action: Any) -> np.ndarray:
        unit = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return self._low + (unit + 1.0) * self._half


def default_map_bound(task: Any) -> float:
    """The largest |coordinate| of the level's placement square plus :data:`MAP_MARGIN`."""
    return max(abs(float(e)) for e in task.placements_conf.extents) + MAP_MARGIN


def _set_count(task: Any, obstacle: str, num: int | None, level: str) -> None:
    if num is None:
        return
    if not hasattr(task, obstacle):
        raise UsageError(f"{level} has no {obstacle}; pass {obstacle}=None (a Goal level ≥ 1 "
                         "has them)")
    if not isinstance(num, int) or num < 0:
        raise UsageError(f"the number of {obstacle} is a whole number ≥ 0, got {num!r}")
    getattr(task, obstacle).num = num


def make_env(level: str = "SafetyRacecarGoal1", *, hazards: int | None = 20,
             vases: int | None = None, map_bound: float | None = None, rescale: bool = True,
             terminate_on_vase: bool = True, light_assets: bool = True,
             render_mode: str | None = None) -> gym.Env:
    """The reach-avoid task of the seed paper on a Safety-Gymnasium level (see the module doc).

    ``hazards`` / ``vases``: their number (``None``: the level's own; Goal1 has 8 and 1, Goal2
    10 and 10), set before the first reset, the only time the level's layout is sampled from
    its counts.  ``map_bound``: the half-width of the map (default: :func:`default_map_bound`).
    """
    sg = import_safety_gymnasium()
    set_light_assets(light_assets)
    try:
        builder = sg.make(f"{level}-v0", render_mode=render_mode).unwrapped
    except (gym.error.Error, AssertionError) as exc:    # safety-gymnasium asserts the id
        raise UsageError(f"{level!r} is not a Safety-Gymnasium level ({exc}); e.g. "
                         "SafetyRacecarGoal1 or SafetyRacecarGoal2") from exc
    task = builder.task
    if not hasattr(task, "goal"):
        raise UsageError(f"{level} has no goal; the reach-avoid task needs a Goal level")
    task.mechanism_conf.continue_goal = False
    _set_count(task, "hazards", hazards, level)
    _set_count(task, "vases", vases, level)
    env: gym.Env = SafetyToGymnasium(builder)
    if terminate_on_vase and hasattr(task, "vases"):
        env = TerminateOnContact(env, "vase")
    env = TerminateOutsideMap(env, default_map_bound(task) if map_bound is None else map_bound)
    if rescale:
        env = UnitActions(env)
    return env
