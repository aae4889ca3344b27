"""Online monitors: one stream (:class:`Monitor`) or N streams at once (:class:`BatchMonitor`).

After k samples, ``value`` is the offline robustness of the prefix,
ρ(T, σ^{[0, k−1]}) (LANGUAGE.md §6), and ``interval()`` bounds ρ of every
completion of the prefix (see :mod:`tbtc.online.bounds`).

Streams of a batch that were (re)started together form a *cohort* that shares
one prefix length and one vectorized operator tree; ``reset(mask)`` moves the
masked streams into a fresh cohort (a cohort is dropped once none of its
streams is live), so a batch that is reset all at once is one vectorized tree.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError, UsageError
from tbtc.online.bounds import root_interval
from tbtc.online.tree import TreeOp, build_tree

__all__ = ["Monitor", "BatchMonitor", "make_monitor"]

VERDICTS = ("violated", "undecided", "satisfied")


class _Cohort:
    def __init__(self, tree: ir.Tree, streams: np.ndarray) -> None:
        self.streams = streams                      # stream index of each column
        self.live = np.ones(len(streams), dtype=bool)
        self.root: TreeOp = build_tree(tree, len(streams), first=True)
        self.k = 0


class BatchMonitor:
    """N independent online monitors of one tree, updated together.

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = G x > 0.5")
    >>> mon = make_monitor(spec, batch=2)
    >>> mon.update(np.array([[0.75], [0.25]])).tolist()
    [0.25, -0.25]
    """

    def __init__(self, spec: ir.Spec, tree: str | None, batch: int) -> None:
        if batch < 1:
            raise UsageError(f"batch must be at least 1, got {batch}")
        self.spec, self.tree, self.n = spec, spec.tree(tree), batch
        self.names = spec.signal_names
        self._bools = np.array([s.type is ir.SigType.BOOL for s in spec.signals], dtype=bool)
        self._box = {s.name: s.bounds for s in spec.signals if s.bounds is not None}
        lo = [s.bounds[0] if s.bounds else -math.inf for s in spec.signals]
        hi = [s.bounds[1] if s.bounds else math.inf for s in spec.signals]
        self._lo, self._hi = np.array(lo), np.array(hi)
        self.reset()

    # ---- state
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the streams where ``mask`` is true (all of them by default)."""
        if mask is None:
            mask = np.ones(self.n, dtype=bool)
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise UsageError(f"reset mask must have shape ({self.n},), got {mask.shape}")
        streams = np.flatnonzero(mask)
        if not hasattr(self, "_cohorts"):
            self._cohorts: list[_Cohort] = []
            self._count = np.zeros(self.n, dtype=np.int64)
            self._bound = np.full((2, self.n), [[-math.inf], [math.inf]])
            self._inside = np.ones(self.n, dtype=bool)
        if streams.size == 0:
            return
        for c in self._cohorts:
            c.live &= ~mask[c.streams]
        self._cohorts = [c for c in self._cohorts if c.live.any()]
        self._cohorts.append(_Cohort(self.tree, streams))
        self._count[streams] = 0
        self._bound[0, streams], self._bound[1, streams] = -math.inf, math.inf
        self._inside[streams] = True
        self._refresh()

    def _refresh(self) -> None:
        value = np.empty(self.n)
        lo, hi = np.empty(self.n), np.empty(self.n)
        for c in self._cohorts:
            cols = c.streams[c.live]
            value[cols] = c.root.out[c.live]
            ilo, ihi = root_interval(c.root, c.k, self._box)
            lo[cols], hi[cols] = ilo[c.live], ihi[c.live]
        lo, hi = np.minimum(lo, value), np.maximum(hi, value)
        # completions of a longer prefix are completions of a shorter one
        self._bound[0] = np.where(self._inside, np.maximum(self._bound[0], lo), -math.inf)
        self._bound[1] = np.where(self._inside, np.minimum(self._bound[1], hi), math.inf)
        self._value = value

    # ---- input
    def _rows(self, samples) -> np.ndarray:
        if isinstance(samples, Mapping):
            cols = []
            for name in self.names:
                if name not in samples:
                    raise TraceError(f"sample {self._where()} has no value for signal "
                                     f"{name!r}", column=name)
                cols.append(np.broadcast_to(np.asarray(samples[name], dtype=np.float64),
                                            (self.n,)))
            rows = np.stack(cols, axis=1)
        else:
            rows = np.asarray(samples, dtype=np.float64)
            if rows.shape != (self.n, len(self.names)):
                raise TraceError(f"sample {self._where()} has shape {rows.shape}; expected "
                                 f"{(self.n, len(self.names))} (streams × signals "
                                 f"{', '.join(self.names)})")
        bad = ~np.isfinite(rows) | (self._bools & (rows != 0.0) & (rows != 1.0))
        if bad.any():
            stream, sig = map(int, np.argwhere(bad)[0])
            what = "is not finite" if not np.isfinite(rows[stream, sig]) else "is not 0 or 1"
            raise TraceError(f"sample {self._count[stream]}{self._stream(stream)}: value "
                             f"{rows[stream, sig]} of signal {self.names[sig]!r} {what}",
                             row=int(self._count[stream]), column=self.names[sig])
        return rows

    def _where(self) -> str:
        return str(int(self._count.max())) if self.n == 1 else "batch"

    def _stream(self, stream: int) -> str:
        return f" of stream {stream}" if self.n > 1 else ""

    # ---- public
    def update(self, samples) -> np.ndarray:
        """Feed one sample per stream: an ``(N, n_signals)`` array in ``spec.signals``
        order, or a mapping name → ``(N,)``; returns ρ of every stream's prefix."""
        rows = self._rows(samples)
        self._inside &= ((rows >= self._lo) & (rows <= self._hi)).all(axis=1)
        with np.errstate(all="ignore"):
            for c in self._cohorts:
                c.k += 1
                part = rows[c.streams]
                c.root.step(c.k, {name: part[:, j] for j, name in enumerate(self.names)})
        self._count += 1
        self._refresh()
        return self.value

    @property
    def value(self) -> np.ndarray:
        """ρ(T, [0, k−1]) of every stream's prefix (ρ on ∅ before any sample)."""
        return self._value.copy()

    def interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): bounds on ρ of every completion of each stream's prefix, the prefix
        itself included, assuming future samples within the declared signal bounds."""
        return self._bound[0].copy(), self._bound[1].copy()

    @property
    def verdict(self) -> np.ndarray:
        """Per stream: "satisfied" (lo > 0), "violated" (hi < 0) or "undecided"."""
        lo, hi = self._bound
        return np.array(VERDICTS, dtype=object)[np.where(lo > 0, 2, np.where(hi < 0, 0, 1))]

    @property
    def lengths(self) -> np.ndarray:
        """Samples seen by each stream since its last reset."""
        return self._count.copy()


class Monitor:
    """An online monitor of one stream: ``update(sample) -> ρ`` of the prefix so far.

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = G x > 0.5")
    >>> mon = make_monitor(spec)
    >>> mon.value, mon.update({"x": 0.75}), mon.update({"x": 0.625})
    (inf, 0.25, 0.125)
    >>> mon.update({"x": 0.25}), mon.verdict
    (-0.25, 'violated')
    """

    def __init__(self, spec: ir.Spec, tree: str | None = None) -> None:
        self._batch = BatchMonitor(spec, tree, 1)

    def update(self, sample) -> float:
        """Feed one sample (mapping name → value, or 1-D array in ``spec.signals`` order)."""
        if not isinstance(sample, Mapping):
            sample = np.asarray(sample, dtype=np.float64)
            if sample.ndim != 1:
                raise TraceError(f"sample {int(self._batch.lengths[0])} must be 1-D (one "
                                 f"value per signal), got shape {sample.shape}")
            sample = sample[None, :]
        return float(self._batch.update(sample)[0])

    @property
    def value(self) -> float:
        """ρ(T, [0, k−1]) of the prefix seen so far."""
        return float(self._batch.value[0])

    def reset(self) -> None:
        """Forget every sample: the monitor is as new."""
        self._batch.reset()

    def interval(self) -> tuple[float, float]:
        lo, hi = self._batch.interval()
        return float(lo[0]), float(hi[0])

    @property
    def verdict(self) -> str:
        return str(self._batch.verdict[0])

    @property
    def length(self) -> int:
        return int(self._batch.lengths[0])


def make_monitor(spec: ir.Spec, tree: str | None = None,
                 batch: int | None = None) -> Monitor | BatchMonitor:
    """An online monitor of ``spec.tree(tree)``; with ``batch=N``, N streams at once."""
    if batch is None:
        return Monitor(spec, tree)
    return BatchMonitor(spec, tree, batch)
