"""What the TBT reward wrappers share, without gymnasium: argument checks and F of a sample.

The reward modes and the shaping term are :mod:`tbtc.reward_modes` (one
definition for these wrappers and the generated gym module).  A wrapper reads
a potential F at the sample its signal map returns: a
:class:`~tbtc.rl.potentials.Potential` at the sample's pose (its columns
``potential.pose``), or any callable ``sample -> float``.

>>> import numpy as np
>>> from tbtc.rl.potentials import Potential
>>> f = SamplePotential(Potential(np.array([[0.0, 0.0]]), eps=1.0))
>>> f({"x": 3.0, "y": 4.0}, lambda: "episode step 0")
-0.49663102650045726
"""
from __future__ import annotations

import math
import operator
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tbtc import ir
from tbtc.api import Spec, as_spec, load
from tbtc.errors import TraceError, UsageError
from tbtc.reward_modes import MODES
from tbtc.rl.potentials import Potential

__all__ = ["MODES", "VERDICTS", "SamplePotential", "Parts", "compose", "checked_gamma",
           "checked_mode", "checked_range", "checked_signal_map", "checked_verdicts", "clipper",
           "load_spec", "unbounded"]

VERDICTS = ("end", "step", "never")
_CACHE = 1 << 16          # poses whose F is kept; a grid world has far fewer cells


def load_spec(spec: Any) -> Spec:
    """A :class:`tbtc.Spec`, or the spec of a .tbt file's path."""
    if isinstance(spec, ir.Spec):
        return as_spec(spec)
    if isinstance(spec, (str, os.PathLike)):
        return load(spec)
    raise UsageError(f"spec must be a tbtc.Spec or the path of a .tbt file, got {spec!r}")


def checked_signal_map(signal_map: Any) -> Any:
    """The signal map every wrapper takes: a callable (obs, info, env) -> {signal: value}."""
    if not callable(signal_map):
        raise UsageError("signal_map must be a callable (obs, info, env) -> {signal: value}"
                         f", got {type(signal_map).__name__}")
    return signal_map


def checked_mode(mode: Any) -> str:
    if mode not in MODES:
        raise UsageError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    return mode


def checked_verdicts(verdicts: Any) -> str:
    if verdicts not in VERDICTS:
        raise UsageError(f"verdicts must be one of {', '.join(VERDICTS)} (when info gets "
                         f"tbt_verdict), got {verdicts!r}")
    return verdicts


def checked_gamma(gamma: Any) -> float:
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise UsageError(f"gamma must be a number in [0, 1], got {gamma!r}") from None
    if not 0.0 <= gamma <= 1.0:
        raise UsageError(f"gamma is a discount factor and must be in [0, 1], got {gamma}")
    return gamma


def checked_range(name: str, bounds: Any) -> tuple[float, float]:
    """A finite range (lo, hi) with lo < hi."""
    try:
        lo, hi = (float(c) for c in bounds)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a pair (lo, hi), got {bounds!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise UsageError(f"{name} must be a finite range with lo < hi (ρ may be ±inf), "
                         f"got {bounds!r}")
    return lo, hi


def clipper(lo: float, hi: float) -> Callable[[float], float]:
    """ρ ↦ min(max(ρ, lo), hi) on a float (NaN stays NaN), the ``bound`` of a mode."""
    def clip(rho: float) -> float:
        return rho if rho != rho else (lo if rho < lo else hi if rho > hi else rho)
    return clip


def unbounded(rho: float) -> float:
    """ρ itself, the ``bound`` of a mode whose reward is bounded later (gymnasium's ClipReward)."""
    return rho


class SamplePotential:
    """F of a sample (a signal map's output): ``potential(sample)`` for a callable, or a
    Potential at the pose ``(sample[n] for n in potential.pose)``.

    A Potential's values are cached per pose: on a grid world, after its first visit
    a cell's F is a dict lookup of the KD-tree query's own value (exact).  Only poses
    that passed the checks are cached (finite numbers), so a lookup by the sample's own
    values (1 and 1.0 are one key) needs no check.  ``where()`` names the step in an error.
    """

    def __init__(self, potential: Potential | Callable[[Mapping[str, Any]], float]) -> None:
        if not callable(potential):
            raise UsageError(f"potential must be a tbtc.rl.Potential or a callable sample -> "
                             f"float, got {type(potential).__name__}")
        self.potential = potential
        self.pose = potential.pose if isinstance(potential, Potential) else None
        if self.pose is not None:
            self._raw = (operator.itemgetter(*self.pose) if len(self.pose) > 1 else
                         lambda sample, n=self.pose[0]: (sample[n],))
        self._cache: dict[tuple[float, ...], float] = {}

    def __call__(self, sample: Mapping[str, Any], where: Callable[[], str]) -> float:
        if self.pose is None:
            return float(self.potential(sample))
        try:
            value = self._cache.get(self._raw(sample))
        except (KeyError, TypeError):        # a missing name, not a mapping, unhashable values
            value = None
        if value is None:
            key = self._key(sample, where)
            if len(self._cache) >= _CACHE:
                self._cache.clear()
            value = self._cache[key] = self.potential.at_pose(key)
        return value

    def _key(self, sample: Mapping[str, Any], where: Callable[[], str]) -> tuple[float, ...]:
        if not isinstance(sample, Mapping):
            raise TraceError(f"{where()}: the signal map must return a mapping signal → value, "
                             f"got {type(sample).__name__}")
        pose = ", ".join(self.pose)
        try:
            key = tuple(float(sample[n]) for n in self.pose)
        except KeyError as exc:
            raise TraceError(f"{where()}: the potential's pose ({pose}) needs {exc.args[0]!r}; "
                             f"the sample has: {', '.join(map(str, sample))}") from None
        except (TypeError, ValueError):
            raise TraceError(f"{where()}: the pose ({pose}) must be numbers, got "
                             f"{[sample[n] for n in self.pose]!r}") from None
        if not all(map(math.isfinite, key)):
            raise TraceError(f"{where()}: the pose ({pose}) must be finite, got {list(key)}")
        return key


# --------------------------------------------------------------------- the composition
@dataclass(frozen=True)
class Parts:
    """The three wrappers a TBT reward wrapper composes: the scalar ones or their vector twins."""

    monitor_reward: Callable[..., Any]
    clip_reward: Callable[..., Any]
    potential_shaping: Callable[..., Any]


def compose(parts: Parts, env: Any, spec: Any, signal_map: Any, potential: Any, gamma: float,
            mode: str, tree: str | None, clip: tuple[float, float], verdicts: str,
            allow_out_of_bounds: bool) -> tuple[Any, Any, Any]:
    """MonitorReward, then ClipReward (robustness mode), then PotentialShaping (with a
    potential), innermost first: ``(monitor_reward, shaping or None, outermost)``.

    ``TBTRewardWrapper`` and ``TBTVecRewardWrapper`` are this one composition of their
    ``parts``, so the two cannot come to differ.
    """
    lo, hi = checked_range("clip", clip)
    gamma = checked_gamma(gamma)
    inner = parts.monitor_reward(env, spec, signal_map, checked_mode(mode), tree=tree,
                                 verdicts=verdicts, rho_range=(lo, hi),
                                 allow_out_of_bounds=allow_out_of_bounds)
    chain = parts.clip_reward(inner, lo, hi) if mode == "robustness" else inner
    shaped = None if potential is None else parts.potential_shaping(chain, potential,
                                                                    signal_map, gamma)
    return inner, shaped, chain if shaped is None else shaped
