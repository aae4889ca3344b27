"""The reward of the TBT wrappers, shared by the single-env and the vector-env wrapper.

For a step s_t → s_{t+1} with env reward r_t, and ρ_t the robustness of the
episode's prefix σ_0 … σ_t (σ_0 is the reset observation's sample)::

    r'_t = r_env,t + γ F(s_{t+1}) − F(s_t),     F(s_{t+1}) = 0 when s_{t+1} is terminal

(potential-based shaping, Ng, Harada and Russell 1999: the optimal policy is
unchanged; a truncated episode's last state keeps its potential).  ``mode``
chooses r_env,t:

* ``robustness``: clip(ρ_{t+1}) into the finite range ``clip``;
* ``increment``:  clip(ρ_{t+1}) − clip(ρ_t) (an episode's sum telescopes to
  clip(ρ_T) − clip(ρ_0));
* ``sparse``:     on the episode's last step (terminated or truncated) 1 if
  ρ_{T} > 0 else 0; 0 on every other step;
* ``env``:        r_t, the environment's own reward.

F = α Φ_prox + β Φ_safe for a :class:`~tbtc.rl.potentials.Potential` (α, β
default to the potential's), any callable ``sample -> float``, or 0.

>>> import tbtc
>>> spec = tbtc.loads("signal x, y : real\\ntbt main = F x > 2")
>>> cfg = RewardConfig(spec, mode="increment", clip=(-1.0, 1.0))
>>> cfg.env_reward(np.array([5.0]), np.array([-1.0]), np.array([False]), np.array([0.0]))
array([2.])
"""
from __future__ import annotations

import math
import operator
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError, UsageError
from tbtc.online.sample import compile_reader
from tbtc.rl.potentials import Potential
from tbtc.samples import SampleReader

__all__ = ["MODES", "RewardConfig", "checked_signal_map"]

MODES = ("robustness", "increment", "sparse", "env")
VERDICTS = ("end", "step", "never")


def checked_signal_map(signal_map: Any) -> Any:
    """The signal map both wrappers take: a callable (obs, info, env) -> {signal: value}."""
    if not callable(signal_map):
        raise UsageError("signal_map must be a callable (obs, info, env) -> {signal: value}"
                         f", got {type(signal_map).__name__}")
    return signal_map


def _spec(spec: Any) -> ir.Spec:
    if isinstance(spec, ir.Spec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        import tbtc

        return tbtc.load(spec)
    raise UsageError(f"spec must be a tbtc.Spec or the path of a .tbt file, got {spec!r}")


class RewardConfig:
    """Validated wrapper arguments and the vectorized reward formula (see the module)."""

    def __init__(self, spec: Any, potential: Potential | Callable | None = None,
                 alpha: float | None = None, beta: float | None = None, gamma: float = 0.99,
                 mode: str = "robustness", tree: str | None = None,
                 clip: tuple[float, float] = (-10.0, 10.0), verdicts: str = "end",
                 allow_out_of_bounds: bool = False) -> None:
        self.spec = _spec(spec)
        self.allow_out_of_bounds = allow_out_of_bounds
        self.tree = tree
        self.spec.tree(tree)                     # an unknown tree fails here, not at reset
        if mode not in MODES:
            raise UsageError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        if verdicts not in VERDICTS:
            raise UsageError(f"verdicts must be one of {', '.join(VERDICTS)} (when info gets "
                             f"tbt_verdict), got {verdicts!r}")
        self.verdicts = verdicts
        try:
            gamma = float(gamma)
        except (TypeError, ValueError):
            raise UsageError(f"gamma must be a number in [0, 1], got {gamma!r}") from None
        if not 0.0 <= gamma <= 1.0:
            raise UsageError(f"gamma is a discount factor and must be in [0, 1], got {gamma}")
        self.gamma = gamma
        try:
            lo, hi = (float(c) for c in clip)
        except (TypeError, ValueError):
            raise UsageError(f"clip must be a pair (lo, hi), got {clip!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise UsageError(f"clip must be a finite range with lo < hi (ρ may be ±inf), "
                             f"got {clip!r}")
        self.clip = (lo, hi)
        self._potential(potential, alpha, beta)
        self.names = self.spec.signal_names + [n for n in self.pose if n not in
                                               self.spec.signal_names]
        # a pose coordinate the spec does not declare is a plain real
        decls = [*self.spec.signals, *(ir.SignalDecl(n, ir.SigType.REAL)
                                       for n in self.names[len(self.spec.signals):])]
        self._reader = SampleReader(decls, allow_out_of_bounds)
        self._fast = compile_reader(decls)
        self._pose_cols = [self.names.index(n) for n in self.pose]
        cols = self._pose_cols
        # the pose of a row as a tuple, the key of the per-pose cache of F
        self._pose_key = (operator.itemgetter(*cols) if len(cols) > 1 else
                          (lambda row, c=cols[0]: (row[c],)) if cols else None)
        self._cache: dict[tuple[float, ...], float] = {}

    def _potential(self, potential: Any, alpha: float | None, beta: float | None) -> None:
        self.potential = potential
        self.pose: tuple[str, ...] = ()
        if isinstance(potential, Potential):
            self.alpha = potential.alpha if alpha is None else float(alpha)
            self.beta = potential.beta if beta is None else float(beta)
            if not (math.isfinite(self.alpha) and math.isfinite(self.beta)):
                raise UsageError(f"alpha and beta must be finite, got {alpha}, {beta}")
            self.pose = potential.pose
        elif potential is not None and not callable(potential):
            raise UsageError(f"potential must be a tbtc.rl.Potential, a callable sample -> "
                             f"float, or None, got {type(potential).__name__}")
        elif alpha is not None or beta is not None:
            raise UsageError("alpha and beta weight the terms of a tbtc.rl.Potential; pass one "
                             "as potential= (a plain callable is used as F itself)")

    # ---- samples
    def row(self, sample: Any, where: str) -> np.ndarray:
        """The sample (a signal map's output) as a float row in ``self.names`` order,
        checked by the rules of LANGUAGE.md §7 (:mod:`tbtc.samples`)."""
        if not isinstance(sample, Mapping):
            raise TraceError(f"{where}: the signal map must return a mapping signal → value, "
                             f"got {type(sample).__name__}")
        return np.array(self._reader.values(sample, source=where))

    def fast_values(self, sample: Any) -> list[float] | None:
        """The sample in ``self.names`` order when it is a dict of plain Python numbers that
        the rules accept outright (the monitor's compiled fast path,
        :mod:`tbtc.online.sample`); ``None`` sends the caller to :meth:`row`, which
        validates anything else and names what is wrong."""
        if type(sample) is not dict:
            return None
        try:
            return self._fast(sample)
        except KeyError:
            return None

    def spec_columns(self, rows: np.ndarray) -> np.ndarray:
        return rows[:, : len(self.spec.signals)]

    # ---- the formula
    def phi(self, rows: np.ndarray, samples: list[Mapping[str, Any]] | None = None) -> np.ndarray:
        """F of each row (shape (N,)); 0 without a potential."""
        if self.potential is None:
            return np.zeros(len(rows))
        if isinstance(self.potential, Potential):
            d = np.asarray(self.potential.distance(rows[:, self._pose_cols]))
            return self.alpha * np.exp(-d) + self.beta * np.where(d > self.potential.eps,
                                                                   -1.0, 0.0)
        return np.array([float(self.potential(s)) for s in samples or []], dtype=np.float64)

    def phi_one(self, row: Sequence[float], sample: Mapping[str, Any]) -> float:
        """F of one row (a list or array in ``self.names`` order).

        A Potential's values are cached per pose: a grid world has few cells, so
        after its first visit a cell's F is a dict lookup, the KD-tree query's own
        value (exact, not an approximation).
        """
        if self.potential is None:
            return 0.0
        if not isinstance(self.potential, Potential):
            return float(self.potential(sample))
        key = self._pose_key(row)
        value = self._cache.get(key)
        if value is None:
            if len(self._cache) >= 1 << 16:
                self._cache.clear()
            arr = np.asarray(row, dtype=np.float64)[None, :]
            value = self._cache[key] = float(self.phi(arr)[0])
        return value

    def clip_one(self, rho: float) -> float:
        lo, hi = self.clip
        return rho if rho != rho else (lo if rho < lo else hi if rho > hi else rho)

    def env_reward_one(self, rho: float, prev: float, done: bool, reward: float) -> float:
        """:meth:`env_reward` of one step, without arrays."""
        if self.mode == "robustness":
            return self.clip_one(rho)
        if self.mode == "increment":
            return self.clip_one(rho) - prev
        if self.mode == "sparse":
            return (1.0 if rho > 0 else 0.0) if done else 0.0
        return float(reward)

    def clipped(self, rho: np.ndarray) -> np.ndarray:
        return np.clip(rho, *self.clip)

    def env_reward(self, rho: np.ndarray, prev: np.ndarray, done: np.ndarray,
                   reward: np.ndarray) -> np.ndarray:
        """r_env by mode, from ρ after the step, clip(ρ) before it, episode ends, env reward."""
        if self.mode == "robustness":
            return self.clipped(rho)
        if self.mode == "increment":
            return self.clipped(rho) - prev
        if self.mode == "sparse":
            return np.where(done, np.where(rho > 0, 1.0, 0.0), 0.0)
        return np.asarray(reward, dtype=np.float64)
