"""Repair of the two-robot demos: one landmark LP over both robots' poses.

A violating demo is repaired with ``repair(..., method="landmark")`` under
``Product(Dubins(v, w, dt, ("x1", "y1"), "heading1"), Dubins(v, w, dt, ("x2", "y2"),
"heading2"))`` (:class:`tbtc.models.Product`): each robot's recorded heading is fixed, its
speeds are decided, and the spec couples the two (which robot covers which goal, their
separation) inside the one LP.  ``v``, ``w`` come from the demos of both robots
(:func:`examples.safety_gym.demos.dubins_limits`).

As in the single-agent repair (:mod:`examples.safety_gym.demos`), the LP is built for the spec
with only the obstacles either robot comes within radius + ``PRUNE`` of, then checked against the
full spec; an obstacle the repaired paths enter is added and the LP solved again.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import tbtc
from examples.safety_gym.demos import PRUNE, PrunedRepair, dubins_limits, repair_pruned
from examples.safety_gym.multi.spec import POSE, SPEC_PATH, multi_goal_spec
from tbtc.models import Dubins, Product

__all__ = ["joint_dubins", "near_obstacles", "repair_demo", "pooled_joint_poses"]

HAZARD_R, VASE_R = 0.2, 0.25
_KEEP = ("x1", "y1", "heading1", "x2", "y2", "heading2", "g1_x", "g1_y", "g2_x", "g2_y")


# how far (rad) a repair may turn a robot from its recorded heading (as in the single-agent study)
STEER = 0.3


def joint_dubins(demos: Sequence[Mapping[str, Sequence[float]]], dt: float) -> Product:
    """One linearized Dubins model per robot, limits from both robots' recorded motion; each
    may turn ``STEER`` rad from its recorded heading and drive backwards (the Point robot's
    velocity command is in [-1, 1])."""
    per_robot = [{"x": d[f"x{j}"], "y": d[f"y{j}"], "heading": d[f"heading{j}"]}
                 for d in demos for j in (1, 2)]
    v, w = dubins_limits(per_robot, dt)
    return Product(*(Dubins(v=v, w=w, dt=dt, signals=(f"x{j}", f"y{j}"), heading=f"heading{j}",
                            steer=STEER, reverse=True) for j in (1, 2)))


def _count(cols: Mapping[str, Any], prefix: str) -> int:
    n = 0
    while f"{prefix}{n}_x" in cols:
        n += 1
    return n


def near_obstacles(cols: Mapping[str, np.ndarray], margin: float = PRUNE
                   ) -> tuple[list[int], list[int]]:
    """Hazards and vases that either robot's path comes within radius + ``margin`` of."""
    out = []
    for prefix, r in (("hz", HAZARD_R), ("vs", VASE_R)):
        keep = []
        for i in range(_count(cols, prefix)):
            ox, oy = cols[f"{prefix}{i}_x"][0], cols[f"{prefix}{i}_y"][0]
            d = min(np.min(np.hypot(np.asarray(cols[f"x{j}"]) - ox, np.asarray(cols[f"y{j}"]) - oy))
                    for j in (1, 2))
            if d <= r + margin:
                keep.append(i)
        out.append(keep)
    return out[0], out[1]


def _pruned(cols: Mapping[str, np.ndarray], hz: list[int], vs: list[int]) -> dict[str, np.ndarray]:
    out = {k: cols[k] for k in _KEEP}
    for prefix, keep in (("hz", hz), ("vs", vs)):
        for j, i in enumerate(keep):
            for axis in "xy":
                out[f"{prefix}{j}_{axis}"] = cols[f"{prefix}{i}_{axis}"]
    return out


def repair_demo(demo: Mapping[str, Sequence[float]], model: Product, time_limit: float,
                spec_text: str | None = None, rounds: int = 3) -> dict[str, Any]:
    """Repair one demo: status, cost, time, ρ before/after, obstacles kept, the new columns
    (``spec_text``: the full spec, ``specs/multi_goal.tbt`` by default)."""
    how = PrunedRepair(full=lambda: tbtc.loads(spec_text) if spec_text else tbtc.load(SPEC_PATH),
                       spec=multi_goal_spec, near=near_obstacles, columns=_pruned, pose=POSE)
    return repair_pruned(demo, model, time_limit, how, rounds)


def pooled_joint_poses(traces: Sequence[Mapping[str, Sequence[float]]]) -> np.ndarray:
    """The (n, 4) joint poses (x1, y1, x2, y2) of every sample of ``traces``."""
    blocks = [np.stack([np.asarray(t[k], dtype=float) for k in POSE], axis=1) for t in traces]
    return np.concatenate(blocks) if blocks else np.empty((0, len(POSE)))
