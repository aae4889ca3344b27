"""Demonstrations from the demo agent, their repair, and the pooled poses of the potentials.

Each demo is one episode of the demo agent's stochastic policy, recorded as the spec's signals
(:func:`examples.safety_gym.spec.signals`).  A demo that violates the spec (ρ ≤ 0) is repaired
with tbtc's landmark LP (``repair(..., method="landmark")``) under the linearized Dubins model
``tbtc.models.Dubins(v, w, dt, heading="heading")``: the recorded yaw is the fixed heading, the
speed in [0, v] is decided.  ``v`` and ``w`` are read from the demos (1.25 × their fastest step,
1.05 × their fastest turn, so that every recorded heading sequence is admissible).

**Obstacle pruning.**  The encoding of ``G avoidCollision`` costs rows and (fixed) binaries for
every obstacle at every step, ~5 s per obstacle for a 1000-step trace, so the LP is built for a
spec with only the obstacles that the recorded path comes within ``r + PRUNE`` of
(:func:`examples.safety_gym.spec.racecar_spec` with those counts, renumbered); the repaired path
is then evaluated against the full spec.  The pruned problem is a relaxation of the full one
(fewer constraints, same objective), so a pruned optimum that satisfies the full spec is a
full optimum; one that does not is repaired again with the obstacles it enters added.
"""
from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import tbtc
from examples.safety_gym.spec import HAZARD_AXES, SPEC_PATH, VASE_AXES, racecar_spec, signals
from tbtc.milp.repair import repair
from tbtc.models import Dubins

__all__ = ["PRUNE", "record", "dubins_limits", "near_obstacles", "PrunedRepair", "repair_pruned",
           "repair_demo", "summarize_repairs", "pooled_poses", "OK"]

PRUNE = 0.5             # metres beyond an obstacle's radius that keep it in the pruned spec
OK = ("repaired", "unchanged")
HAZARD_R, VASE_R = 0.2, 0.35


def record(predict: Callable[[np.ndarray], np.ndarray], env: Any, episodes: int,
           seed: int, steps: list | None = None) -> list[dict[str, list[float]]]:
    """``episodes`` episodes of ``predict``: each the columns of the spec's signals.

    ``steps``: a list that gets, per episode, its observations (the reset one first),
    actions, rewards, terminations and truncations (what a Minari dataset stores).
    """
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        rows = [signals(info)]
        st = dict(observations=[obs], actions=[], rewards=[], terminations=[], truncations=[])
        while True:
            action = predict(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            rows.append(signals(info))
            for key, v in zip(st, (obs, action, reward, terminated, truncated)):
                st[key].append(v)
            if terminated or truncated:
                break
        out.append({k: [r[k] for r in rows] for k in rows[0]})
        if steps is not None:
            steps.append(st)
    return out


def dubins_limits(demos: Sequence[Mapping[str, Sequence[float]]], dt: float) -> tuple[float, float]:
    """(v, w): 1.25 × the fastest step speed and 1.05 × the fastest turn rate of the demos."""
    speed, turn = 0.0, 0.0
    for d in demos:
        x, y, th = (np.asarray(d[k], dtype=float) for k in ("x", "y", "heading"))
        if x.size > 1:
            speed = max(speed, float(np.hypot(np.diff(x), np.diff(y)).max()) / dt)
            turn = max(turn, float(np.abs(np.angle(np.exp(1j * np.diff(th)))).max()) / dt)
    return 1.25 * speed + 1e-6, 1.05 * turn + 1e-3


def _points(cols: Mapping[str, np.ndarray], axes: tuple[str, str]) -> list[int]:
    n = 0
    while f"{axes[0]}[{n}]" in cols:
        n += 1
    return list(range(n))


def near_obstacles(cols: Mapping[str, np.ndarray], margin: float = PRUNE
                   ) -> tuple[list[int], list[int]]:
    """Indices of the hazards and vases the path comes within radius + ``margin`` of."""
    x, y = np.asarray(cols["x"]), np.asarray(cols["y"])
    out = []
    for (ax, ay), r in ((HAZARD_AXES, HAZARD_R), (VASE_AXES, VASE_R)):
        keep = [i for i in _points(cols, (ax, ay))
                if np.min(np.hypot(x - cols[f"{ax}[{i}]"][0],
                                   y - cols[f"{ay}[{i}]"][0])) <= r + margin]
        out.append(keep)
    return out[0], out[1]


def _pruned(cols: Mapping[str, np.ndarray], hz: list[int], vs: list[int]) -> dict[str, np.ndarray]:
    out = {k: cols[k] for k in ("x", "y", "heading", "goal_x", "goal_y")}
    for (ax, ay), keep in ((HAZARD_AXES, hz), (VASE_AXES, vs)):
        for j, i in enumerate(keep):
            out[f"{ax}[{j}]"], out[f"{ay}[{j}]"] = cols[f"{ax}[{i}]"], cols[f"{ay}[{i}]"]
    return out


@dataclass(frozen=True)
class PrunedRepair:
    """What :func:`repair_pruned` reads of a study: its full spec (``full``, loaded per repair),
    the text of its spec with ``n`` hazards and ``m`` vases (``spec``), the obstacles a path
    comes within radius + margin of (``near``), a trace's columns for the pruned spec with
    those obstacles renumbered (``columns``), and the columns a repair decides (``pose``; the
    first one's length is the demo's)."""

    full: Callable[[], Any]
    spec: Callable[[int, int], str]
    near: Callable[..., tuple[list[int], list[int]]]
    columns: Callable[[Mapping[str, np.ndarray], list[int], list[int]], dict[str, np.ndarray]]
    pose: tuple[str, ...]


def repair_pruned(demo: Mapping[str, Sequence[float]], model: Any, time_limit: float,
                  how: PrunedRepair, rounds: int = 3) -> dict[str, Any]:
    """Repair one demo with the LP of the pruned spec, checked against the full one (see the
    module): status, cost, time, ρ before/after, obstacles kept, the new columns."""
    t0 = time.perf_counter()
    spec = how.full()
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in demo.items()}
    before = float(spec.robustness(cols))
    base = dict(length=int(cols[how.pose[0]].size), robustness_before=before)
    if before > 0:
        return dict(base, status="unchanged", cost=0.0, time_s=time.perf_counter() - t0,
                    robustness_after=before, obstacles=0, columns=dict(demo))
    hz, vs = how.near(cols)
    res = None
    for _ in range(rounds):
        small = tbtc.loads(how.spec(len(hz), len(vs)))
        left = time_limit - (time.perf_counter() - t0)
        if left <= 0:
            break
        res = repair(small, how.columns(cols, hz, vs), model, method="landmark", time_limit=left)
        if res.status.value not in OK:
            break
        given = how.columns(cols, hz, vs)   # the pose, and what an exact model writes
        full = dict(cols, **{k: np.asarray(res.trace[k]) for k in res.trace.names
                             if k in how.pose or (k in cols and k in given and
                                                  not np.array_equal(res.trace[k], given[k]))})
        after = float(spec.robustness(full))
        if after > 0:
            return dict(base, status="repaired", cost=float(res.cost),
                        time_s=time.perf_counter() - t0, robustness_after=after,
                        obstacles=len(hz) + len(vs),
                        columns={k: np.asarray(v).tolist() for k, v in full.items()})
        more_hz, more_vs = how.near(full, 0.0)
        hz, vs = sorted(set(hz) | set(more_hz)), sorted(set(vs) | set(more_vs))
    status = "failed" if res is None or res.status.value in OK else str(res.status.value)
    return dict(base, status=status, cost=None, time_s=time.perf_counter() - t0,
                robustness_after=None, obstacles=len(hz) + len(vs),
                message="" if res is None else res.message[:300], columns=None)


_RACECAR = PrunedRepair(full=lambda: tbtc.load(SPEC_PATH), spec=racecar_spec,
                        near=near_obstacles, columns=_pruned, pose=("x", "y"))


def repair_demo(demo: Mapping[str, Sequence[float]], model: Dubins, time_limit: float,
                rounds: int = 3) -> dict[str, Any]:
    """Repair one demo (see the module): status, cost, time, ρ before/after, the new columns."""
    return repair_pruned(demo, model, time_limit, _RACECAR, rounds)


def summarize_repairs(records: Sequence[Mapping[str, Any]], model: str) -> dict[str, Any]:
    """Counts and times of the repairs of the violating demos (median, p95, max)."""
    tried = [r for r in records if r["status"] != "unchanged"]
    times = [r["time_s"] for r in tried]
    pct = (lambda q: float(np.percentile(times, q)) if times else None)
    return dict(demos=len(records), violating=len(tried),
                status_counts=dict(Counter(r["status"] for r in records)),
                time_median_s=pct(50), time_p95_s=pct(95),
                time_max_s=max(times) if times else None, model=model,
                per_demo=[{k: v for k, v in r.items() if k != "columns"} for r in records])


def pooled_poses(traces: Sequence[Mapping[str, Sequence[float]]], relative: bool) -> np.ndarray:
    """The (n, 2) poses of every sample: (x, y), or (x − goal_x, y − goal_y) when ``relative``."""
    blocks = []
    for t in traces:
        x, y = np.asarray(t["x"], dtype=float), np.asarray(t["y"], dtype=float)
        if relative:
            x, y = x - np.asarray(t["goal_x"]), y - np.asarray(t["goal_y"])
        blocks.append(np.stack([x, y], axis=1))
    return np.concatenate(blocks) if blocks else np.empty((0, 2))
