"""Online monitors: one stream (:class:`Monitor`) or N streams at once (:class:`BatchMonitor`).

After k samples, ``value`` is the offline robustness of the prefix,
ρ(T, σ^{[0, k−1]}) (LANGUAGE.md §6), and ``interval()`` bounds ρ of every
completion of the prefix (see :mod:`tbtc.online.bounds`).

Cost per update: the operator tree's own step (see :mod:`tbtc.online.formula`,
:mod:`tbtc.online.first`, :mod:`tbtc.online.tree`, :mod:`tbtc.online.chain`) plus
O(signals) input checks (one compiled call for a ``dict`` sample,
:mod:`tbtc.online.sample`); a one-stream monitor runs its predicates on Python floats
(:mod:`tbtc.online.compile`).
Nothing else runs per sample: the interval is computed only when ``interval()`` or
``verdict`` is asked (O(|T|)), and once the root's value is final — bounded STL past
its horizon, under par/timeout/not/and/or — the tree is no longer stepped, so an
update is the input check alone.  A :class:`Monitor` keeps its samples (O(k) memory)
so that ``segments()`` can run the offline evaluator on demand.

Streams of a batch that were (re)started together form a *cohort* that shares
one prefix length and one vectorized operator tree; ``reset(mask)`` moves the
masked streams into a fresh cohort (a cohort is dropped once none of its
streams is live), so a batch that is reset all at once is one vectorized tree.
"""
from __future__ import annotations

import math
from array import array
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.errors import TraceError, UsageError
from tbtc.eval.offline import Segment, evaluate
from tbtc.online.bounds import root_interval
from tbtc.online.sample import compile_reader, limits
from tbtc.online.tree import TreeOp, build_tree

__all__ = ["Monitor", "BatchMonitor", "make_monitor"]

VERDICTS = ("violated", "undecided", "satisfied")


class _Cohort:
    """One operator tree over ``len(streams)`` streams that share a prefix length."""

    def __init__(self, tree: ir.Tree, streams: np.ndarray) -> None:
        self.streams = streams                      # stream index of each column
        self.live = np.ones(len(streams), dtype=bool)
        self.root: TreeOp = build_tree(tree, len(streams), first=True)
        self.settle = self.root.settle
        self.k = 0

    @property
    def settled(self) -> bool:
        return self.settle is not None and self.k >= self.settle

    def advance(self, row: Mapping[str, np.ndarray] | Mapping[str, float]) -> None:
        """One sample per stream (floats for a one-stream cohort); a settled root keeps
        its (final) value."""
        if self.settled:
            self.k += 1
            return
        self.k += 1
        if self.root.n == 1:               # float atoms mute their own numpy calls
            self.root.step(self.k, row)
            return
        with np.errstate(all="ignore"):
            self.root.step(self.k, row)

    def bounds(self, box) -> tuple[np.ndarray, np.ndarray]:
        if self.settled:
            return self.root.out, self.root.out
        return root_interval(self.root, self.k, box)


def _box(spec: ir.Spec) -> dict[str, tuple[float, float]]:
    return {s.name: s.bounds for s in spec.signals if s.bounds is not None}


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
        self._box = _box(spec)
        lo = [s.bounds[0] if s.bounds else -math.inf for s in spec.signals]
        hi = [s.bounds[1] if s.bounds else math.inf for s in spec.signals]
        self._lo, self._hi = np.array(lo), np.array(hi)
        self._cohorts: list[_Cohort] = []
        self._count = np.zeros(self.n, dtype=np.int64)
        self._bound = np.full((2, self.n), [[-math.inf], [math.inf]])
        self._inside = np.ones(self.n, dtype=bool)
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
        if streams.size == 0:
            return
        for c in self._cohorts:
            c.live &= ~mask[c.streams]
        self._cohorts = [c for c in self._cohorts if c.live.any()]
        self._cohorts.append(_Cohort(self.tree, streams))
        self._count[streams] = 0
        self._bound[0, streams], self._bound[1, streams] = -math.inf, math.inf
        self._inside[streams] = True
        self._gather()

    def _gather(self) -> None:
        if len(self._cohorts) == 1 and self._cohorts[0].streams.size == self.n:
            self._value = self._cohorts[0].root.out
            return
        value = np.empty(self.n)
        for c in self._cohorts:
            value[c.streams[c.live]] = c.root.out[c.live]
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
        finite = np.isfinite(rows)
        if finite.all() and not (self._bools.any() and
                                 ((rows[:, self._bools] != 0) & (rows[:, self._bools] != 1)).any()):
            return rows
        bad = ~finite | (self._bools & (rows != 0.0) & (rows != 1.0))
        stream, sig = map(int, np.argwhere(bad)[0])
        what = "is not finite" if not np.isfinite(rows[stream, sig]) else "is not 0 or 1"
        raise TraceError(f"sample {self._count[stream]}{self._stream(stream)}: value "
                         f"{rows[stream, sig]} of signal {self.names[sig]!r} {what}",
                         row=int(self._count[stream]), column=self.names[sig])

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
        for c in self._cohorts:
            if c.settled:
                c.k += 1
                continue
            if c.streams.size == 1:           # a one-stream cohort runs on floats
                c.advance(dict(zip(self.names, rows[c.streams[0]].tolist())))
                continue
            part = rows if c.streams.size == self.n else rows[c.streams]
            c.advance({name: part[:, j] for j, name in enumerate(self.names)})
        self._count += 1
        self._gather()
        return self.value

    @property
    def value(self) -> np.ndarray:
        """ρ(T, [0, k−1]) of every stream's prefix (ρ on ∅ before any sample)."""
        return self._value.copy()

    def interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): bounds on ρ of every completion of each stream's prefix, the prefix
        itself included, assuming future samples within the declared signal bounds.

        Computed when asked, O(|T|), and intersected with the intervals asked before
        (a longer prefix has fewer completions), so intervals only shrink."""
        lo, hi = np.empty(self.n), np.empty(self.n)
        for c in self._cohorts:
            cols = c.streams[c.live]
            ilo, ihi = c.bounds(self._box)
            lo[cols], hi[cols] = ilo[c.live], ihi[c.live]
        value = self._value
        lo, hi = np.minimum(lo, value), np.maximum(hi, value)
        self._bound[0] = np.where(self._inside, np.maximum(self._bound[0], lo), -math.inf)
        self._bound[1] = np.where(self._inside, np.minimum(self._bound[1], hi), math.inf)
        return self._bound[0].copy(), self._bound[1].copy()

    @property
    def verdict(self) -> np.ndarray:
        """Per stream: "satisfied" (lo > 0), "violated" (hi < 0) or "undecided"."""
        lo, hi = self.interval()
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
        self.spec, self.tree = spec, spec.tree(tree)
        self.names = spec.signal_names
        self._bools = [i for i, s in enumerate(spec.signals) if s.type is ir.SigType.BOOL]
        self._limits = limits(spec)
        self._fast = compile_reader(spec)
        self._box = _box(spec)
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the monitor is as new."""
        self._cohort = _Cohort(self.tree, np.zeros(1, dtype=np.int64))
        self._samples = array("d")             # row-major, 8 bytes a value
        self._k = 0
        self._value = float(self._cohort.root.out[0])
        self._settled = self._cohort.settled
        self._bound = (-math.inf, math.inf)
        self._inside = True

    # ---- input
    def _read(self, sample) -> list[float]:
        k = self._k
        if isinstance(sample, Mapping):
            try:
                return [float(sample[name]) for name in self.names]
            except KeyError:
                name = next(n for n in self.names if n not in sample)
                raise TraceError(f"sample {k} has no value for signal {name!r}",
                                 column=name) from None
            except (TypeError, ValueError) as err:
                raise TraceError(f"sample {k}: {err}") from None
        row = np.asarray(sample, dtype=np.float64)
        if row.ndim != 1:
            raise TraceError(f"sample {k} must be 1-D (one value per signal), "
                             f"got shape {row.shape}")
        if row.shape[0] != len(self.names):
            raise TraceError(f"sample {k} has shape {row.shape}; expected "
                             f"({len(self.names)},) (signals {', '.join(self.names)})")
        return row.tolist()

    def _check(self, vals: list[float]) -> None:
        """Slow path of the input check: raise on a bad value, else note out-of-bounds."""
        k = self._k
        for i, v in enumerate(vals):
            name = self.names[i]
            if not math.isfinite(v):
                raise TraceError(f"sample {k}: value {v} of signal {name!r} is not finite",
                                 row=k, column=name)
            if i in self._bools and v not in (0.0, 1.0):
                raise TraceError(f"sample {k}: value {v} of signal {name!r} is not 0 or 1",
                                 row=k, column=name)
        self._inside = self._inside and all(
            lo <= v <= hi for v, (lo, hi) in zip(vals, self._limits))

    # ---- public
    def update(self, sample) -> float:
        """Feed one sample (mapping name → value, or 1-D array in ``spec.signals`` order)."""
        ok = False
        if type(sample) is dict:
            try:
                vals, ok = self._fast(sample)
            except (KeyError, TypeError, ValueError):
                vals = self._read(sample)
        else:
            vals = self._read(sample)
        if not ok:
            self._check(vals)
        self._samples.extend(vals)
        self._k += 1
        if self._settled:                    # the root's value is final
            return self._value
        c = self._cohort
        c.advance(dict(zip(self.names, vals)))
        self._settled = c.settled
        self._value = v = float(c.root.out[0])
        return v

    @property
    def value(self) -> float:
        """ρ(T, [0, k−1]) of the prefix seen so far."""
        return self._value

    def interval(self) -> tuple[float, float]:
        """(lo, hi) on ρ of every completion of the prefix (see :meth:`BatchMonitor.interval`)."""
        if not self._inside:
            self._bound = (-math.inf, math.inf)
            return self._bound
        lo, hi = self._cohort.bounds(self._box)
        lo, hi = min(float(lo[0]), self._value), max(float(hi[0]), self._value)
        if math.isnan(self._value):
            lo, hi = -math.inf, math.inf
        self._bound = (max(self._bound[0], lo), min(self._bound[1], hi))
        return self._bound

    @property
    def verdict(self) -> str:
        """"satisfied" (lo > 0), "violated" (hi < 0) or "undecided"."""
        lo, hi = self.interval()
        return VERDICTS[2 if lo > 0 else 0 if hi < 0 else 1]

    @property
    def length(self) -> int:
        """Samples seen since the last reset."""
        return self._k

    def segments(self) -> tuple[Segment, ...]:
        """The witness segmentation of the prefix, as :func:`tbtc.eval.offline.evaluate`
        gives it (``segments=True``): the offline evaluator on the kept samples, so
        O(offline) per call and nothing per update."""
        k = self._k
        # a copy: a live view would stop the array from growing
        data = np.frombuffer(self._samples, dtype=np.float64).copy().reshape(k, len(self.names))
        cols = {name: data[:, j] for j, name in enumerate(self.names)}
        return evaluate(self.tree, cols, k, segments=True).segments


def make_monitor(spec: ir.Spec, tree: str | None = None,
                 batch: int | None = None) -> Monitor | BatchMonitor:
    """An online monitor of ``spec.tree(tree)``; with ``batch=N``, N streams at once."""
    if batch is None:
        return Monitor(spec, tree)
    return BatchMonitor(spec, tree, batch)
