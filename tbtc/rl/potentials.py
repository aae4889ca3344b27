"""Potentials from (repaired) demonstrations, for potential-based reward shaping.

The poses of every demonstration are pooled into one KD-tree (scipy
``cKDTree``, built once).  With d(p) the distance from a pose p to the nearest
demonstrated pose (Euclidean, p = 2, or Manhattan, p = 1)::

    Φ_prox(p) = exp(−d(p))           close to the demonstrations is good
    Φ_safe(p) = −1[d(p) > ε]         far from every demonstration costs 1
    F(p)      = α Φ_prox(p) + β Φ_safe(p)

F is the potential of the shaped reward r' = r + γ F(p') − F(p) (Ng, Harada and
Russell 1999), see :class:`tbtc.rl.shaping.PotentialShaping`; its picture is
:func:`tbtc.plot.plot_heatmap`.

>>> import numpy as np
>>> demo = {"x": np.array([0.0, 1.0, 2.0]), "y": np.array([0.0, 0.0, 0.0])}
>>> pot = Potential.from_demos([demo], eps=0.5)
>>> pot.distance([1.0, 1.0]), pot.prox([1.0, 0.0]), pot.safe([1.0, 1.0])
(1.0, 1.0, -1.0)
>>> pot(np.array([[1.0, 0.0], [2.0, 3.0]])).round(4).tolist()
[0.5, -0.4751]
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from tbtc.errors import UsageError

__all__ = ["Potential", "METRICS"]

METRICS = {"euclidean": 2.0, "manhattan": 1.0}


def _finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"{name} must be finite, got {value}")
    return value


def _demo_poses(traces: Iterable[Mapping[str, Any]], pose: Sequence[str]) -> np.ndarray:
    """The (n, len(pose)) array of every sample of every demonstration."""
    if isinstance(traces, Mapping):
        raise UsageError("from_demos takes a list of demonstrations (mappings name → 1-D "
                         "array); wrap a single trace in a list: [trace]")
    blocks = []
    for k, trace in enumerate(traces):
        if not isinstance(trace, Mapping):
            raise UsageError(f"demonstration {k} is a {type(trace).__name__}, not a mapping "
                             "of signal names to 1-D arrays")
        cols = []
        for name in pose:
            if name not in trace:
                raise UsageError(f"demonstration {k} has no column {name!r} for the pose; it "
                                 f"has: {', '.join(map(str, trace)) or 'no columns'}")
            col = np.asarray(trace[name], dtype=np.float64)
            if col.ndim != 1:
                raise UsageError(f"column {name!r} of demonstration {k} must be 1-D, got "
                                 f"shape {col.shape}")
            cols.append(col)
        if len({c.shape[0] for c in cols}) > 1:
            raise UsageError(f"the pose columns of demonstration {k} have unequal lengths: " +
                             ", ".join(f"{n}={c.shape[0]}" for n, c in zip(pose, cols)))
        block = np.stack(cols, axis=1)
        if not np.isfinite(block).all():
            row = int(np.argwhere(~np.isfinite(block))[0, 0])
            raise UsageError(f"demonstration {k} has a non-finite pose at sample {row}")
        blocks.append(block)
    poses = np.concatenate(blocks, axis=0) if blocks else np.empty((0, len(pose)))
    if poses.shape[0] == 0:
        raise UsageError("no demonstrated poses: give at least one non-empty demonstration")
    return poses


class Potential:
    """F(p) = α exp(−d(p)) − β 1[d(p) > ε], d the distance to the nearest demonstrated pose.

    Build one with :meth:`from_demos`.  Every query takes one pose (shape
    ``(k,)``, k = ``len(pose)``) and returns a float, or N poses (shape
    ``(N, k)``, e.g. one per environment of a vector env) and returns an
    ``(N,)`` array.

    >>> pot = Potential(np.array([[0.0, 0.0]]), metric="manhattan", eps=1.0)
    >>> pot.distance([[1.0, 1.0], [0.5, 0.0]]).tolist(), pot.safe([[1.0, 1.0], [0.5, 0.0]]).tolist()
    ([2.0, 0.5], [-1.0, 0.0])
    """

    def __init__(self, poses: np.ndarray, pose: Sequence[str] = ("x", "y"),
                 metric: str = "euclidean", eps: float = 1.0, alpha: float = 0.5,
                 beta: float = 0.5) -> None:
        from scipy.spatial import cKDTree

        if metric not in METRICS:
            raise UsageError(f"metric must be one of {', '.join(map(repr, METRICS))}, "
                             f"got {metric!r}")
        self.pose: tuple[str, ...] = tuple(pose)
        if not self.pose or len(set(self.pose)) != len(self.pose):
            raise UsageError(f"pose must name one or more distinct columns, got {pose!r}")
        poses = np.asarray(poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != len(self.pose) or poses.shape[0] == 0:
            raise UsageError(f"poses must have shape (n ≥ 1, {len(self.pose)}), got "
                             f"{poses.shape}")
        self.eps = _finite("eps", eps)
        if self.eps < 0:
            raise UsageError(f"eps is a distance and must be ≥ 0, got {self.eps}")
        self.alpha, self.beta = _finite("alpha", alpha), _finite("beta", beta)
        self.metric = metric
        self.poses = poses
        self._p = METRICS[metric]
        self._tree = cKDTree(poses)

    @classmethod
    def from_demos(cls, traces: Iterable[Mapping[str, Any]], pose: Sequence[str] = ("x", "y"),
                   metric: str = "euclidean", eps: float = 1.0, alpha: float = 0.5,
                   beta: float = 0.5) -> Potential:
        """The potential of the pooled poses of ``traces`` (each a mapping name → 1-D array,
        e.g. a :class:`tbtc.trace.Trace` of a repaired demonstration)."""
        return cls(_demo_poses(traces, tuple(pose)), pose, metric, eps, alpha, beta)

    # ---- queries
    def _query(self, p: Any) -> tuple[np.ndarray, bool]:
        arr = np.asarray(p, dtype=np.float64)
        k = len(self.pose)
        if arr.shape == (k,):
            return arr[None, :], True
        if arr.ndim == 2 and arr.shape[1] == k:
            return arr, False
        raise UsageError(f"a pose must have shape ({k},) or (N, {k}) for ({', '.join(self.pose)})"
                         f", got {arr.shape}")

    def _out(self, values: np.ndarray, single: bool) -> float | np.ndarray:
        return float(values[0]) if single else values

    def _distance(self, p: Any) -> tuple[np.ndarray, bool]:
        arr, single = self._query(p)
        if not np.isfinite(arr).all():
            raise UsageError("a queried pose is not finite: "
                             f"{arr[~np.isfinite(arr).all(axis=1)][0].tolist()}")
        d, _ = self._tree.query(arr, k=1, p=self._p)
        return np.asarray(d, dtype=np.float64), single

    def distance(self, p: Any) -> float | np.ndarray:
        """d(p): the distance to the nearest demonstrated pose."""
        return self._out(*self._distance(p))

    def prox(self, p: Any) -> float | np.ndarray:
        """Φ_prox(p) = exp(−d(p))."""
        d, single = self._distance(p)
        return self._out(np.exp(-d), single)

    def safe(self, p: Any) -> float | np.ndarray:
        """Φ_safe(p) = −1[d(p) > ε]."""
        d, single = self._distance(p)
        return self._out(np.where(d > self.eps, -1.0, 0.0), single)

    def __call__(self, p: Any) -> float | np.ndarray:
        """F(p) = α Φ_prox(p) + β Φ_safe(p)."""
        d, single = self._distance(p)
        return self._out(self.alpha * np.exp(-d) + self.beta * np.where(d > self.eps, -1.0, 0.0),
                         single)

    def at_pose(self, pose: tuple[float, ...]) -> float:
        """F at one pose already known to be ``len(pose)`` finite floats (the reward wrappers'
        checked samples): the value of ``self(pose)`` without its checks and array shapes."""
        d = self._tree.query(pose, k=1, p=self._p)[0]
        return float(self.alpha * np.exp(-d) + self.beta * (-1.0 if d > self.eps else 0.0))

    def __repr__(self) -> str:
        return (f"Potential({self.poses.shape[0]} poses over {self.pose}, metric={self.metric!r}"
                f", eps={self.eps}, alpha={self.alpha}, beta={self.beta})")
