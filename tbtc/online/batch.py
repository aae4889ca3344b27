"""N online monitors of one tree, updated together (:class:`BatchMonitor`).

Streams of a batch that were (re)started together form a *cohort* that shares
one prefix length and one vectorized operator tree; ``reset(mask)`` moves the
masked streams into a fresh cohort (a cohort is dropped once none of its
streams is live), so a batch that is reset all at once is one vectorized tree.
``update(samples, mask)`` advances the masked streams only; a cohort with live streams
on both sides of the mask is split first, the masked ones getting a copy of its
operator tree (after ``reset(mask)`` the masked streams are a cohort of their own, so
the usual "restart, then feed the first sample" needs no copy).  Costs: see
:mod:`tbtc.online.monitor`.
"""
from __future__ import annotations

import copy
import functools
import math
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.deep import SHALLOW, call_deep
from tbtc.errors import TraceError, UsageError
from tbtc.passes import core
from tbtc.online.bounds import root_interval
from tbtc.online.expr import RangeBox
from tbtc.online.guard import guard
from tbtc.online.state import check_header, dump, load, pack, spec_hash, unpack
from tbtc.online.streams import column, groups, join, read
from tbtc.online.tree import TreeOp, build_tree
from tbtc.sample_rules import SampleError, column_values
from tbtc.samples import rules

__all__ = ["BatchMonitor", "Cohort", "VERDICTS", "box"]

VERDICTS = ("violated", "undecided", "satisfied")


class Cohort:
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


def box(spec: ir.Spec) -> RangeBox:
    return RangeBox({s.name: s.bounds for s in spec.signals if s.bounds is not None})


class BatchMonitor:
    """N independent online monitors of one tree, updated together.

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 1]\\ntbt main = G x > 0.5")
    >>> mon = BatchMonitor(spec, None, 2)
    >>> mon.update(np.array([[0.75], [0.25]])).tolist()
    [0.25, -0.25]
    """

    def __init__(self, spec: ir.Spec, tree: str | None, batch: int,
                 allow_out_of_bounds: bool = False) -> None:
        if batch < 1:
            raise UsageError(f"batch must be at least 1, got {batch}")
        self.spec, self.tree, self.n = spec, core(spec.tree(tree)), batch   # release written out
        self.tree_name = tree
        self.names = spec.signal_names
        self.allow_out_of_bounds = allow_out_of_bounds
        self._rules = rules(spec.signals)
        self._box = box(spec)
        self._guard = guard(self.tree, self.names, batch)
        lo = [s.bounds[0] if s.bounds else -math.inf for s in spec.signals]
        hi = [s.bounds[1] if s.bounds else math.inf for s in spec.signals]
        self._lo, self._hi = np.array(lo), np.array(hi)
        self._real = all(r[1] == "real" for r in self._rules)   # the fast input check's case
        self._cohorts: list[Cohort] = []
        self._count = np.zeros(self.n, dtype=np.int64)
        self._bound = np.full((2, self.n), [[-math.inf], [math.inf]])
        self._inside = np.ones(self.n, dtype=bool)
        if self.tree.depth > SHALLOW:         # as Monitor: a deep tree steps on the deep thread
            for name in ("reset", "update", "interval", "stream_states", "restore_stream",
                         "_take_streams"):
                setattr(self, name, functools.partial(call_deep, getattr(self, name)))
        self.reset()

    # ---- state
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the streams where ``mask`` is true (all of them by default)."""
        mask = self._mask(mask, "reset")
        streams = np.flatnonzero(mask)
        if streams.size:
            self._install(mask, [Cohort(self.tree, streams)], 0, (-math.inf, math.inf), True)

    def _install(self, mask: np.ndarray, cohorts: list[Cohort], count, bound, inside) -> None:
        """The masked streams leave their cohorts and go on in ``cohorts``."""
        for c in self._cohorts:
            c.live &= ~mask[c.streams]
        self._cohorts = [c for c in self._cohorts if c.live.any()] + cohorts
        self._count[mask] = count
        self._bound[0, mask], self._bound[1, mask] = bound
        self._inside[mask] = inside
        self._gather()

    def _mask(self, mask: np.ndarray | None, what: str) -> np.ndarray:
        if mask is None:
            return np.ones(self.n, dtype=bool)
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise UsageError(f"{what} mask must have shape ({self.n},), got {mask.shape}")
        return mask

    def _split(self, mask: np.ndarray) -> None:
        """Give the masked streams of a cohort that also has live unmasked ones a copy of
        its operator tree (O(its state), once per split), so that the two parts can take
        samples at different steps; a cohort whose live streams are all masked, or none,
        is left as it is."""
        twins = []
        for c in self._cohorts:
            part = c.live & mask[c.streams]
            if part.any() and (c.live & ~part).any():
                twin = copy.deepcopy(c)
                twin.live, c.live = part, c.live & ~part
                twins.append(twin)
        self._cohorts += twins

    def _gather(self) -> None:
        if len(self._cohorts) == 1 and self._cohorts[0].streams.size == self.n:
            self._value = self._cohorts[0].root.out
            return
        value = np.empty(self.n)
        for c in self._cohorts:
            value[c.streams[c.live]] = c.root.out[c.live]
        self._value = value

    # ---- saving
    def state(self) -> dict[str, np.ndarray]:
        """Every stream's monitor as a dict of numpy arrays (``np.savez`` holds it): the
        cohorts with their streams and operator state, and per stream its prefix length,
        interval so far and bounds flag (:mod:`tbtc.online.state`)."""
        arrays: dict[str, np.ndarray] = {"count": self._count.copy(), "bound": self._bound.copy(),
                                         "inside": self._inside.copy()}
        ops: dict = {}
        for i, c in enumerate(self._cohorts):
            dump(c, f"c{i}", ops, arrays)
        meta = {"tree": self.tree_name, "n": self.n, "cohorts": len(self._cohorts)}
        return pack("batch", call_deep(spec_hash, self.spec, self.tree), meta, ops, arrays)

    @classmethod
    def restore(cls, spec: ir.Spec, state, tree: str | None = None,
                allow_out_of_bounds: bool = False) -> "BatchMonitor":
        """A batch monitor of ``spec`` whose streams go on from ``state`` (:meth:`state`)
        exactly as the saved ones would, each on its own; ``tree``: the saved one's."""
        meta, ops = unpack(state, "batch") or ({"tree": tree, "n": 1}, {})
        mon = cls(spec, tree if tree is not None else meta.get("tree"), int(meta["n"]),
                  allow_out_of_bounds)
        check_header(state, "batch", call_deep(spec_hash, mon.spec, mon.tree))
        cohorts = []
        for i in range(int(meta["cohorts"])):
            c = Cohort(mon.tree, np.asarray(state[f"a:c{i}.streams"]).astype(np.int64))
            load(c, f"c{i}", ops, state)
            cohorts.append(c)
        mon._cohorts = cohorts
        mon._count = np.asarray(state["count"]).astype(np.int64)
        mon._bound = np.array(state["bound"], dtype=np.float64)
        mon._inside = np.asarray(state["inside"]).astype(bool)
        mon._gather()
        return mon

    # ---- one stream at a time (tbtc.online.streams)
    def stream_states(self, streams=None) -> list[dict[str, np.ndarray]]:
        """The state of each of ``streams`` (indices; all by default) on its own, for
        :meth:`from_streams` and :meth:`restore_stream`: O(that stream's state), the same
        format as :meth:`state` with kind "stream"."""
        digest = call_deep(spec_hash, self.spec, self.tree)
        dumped: dict[int, tuple[dict, dict]] = {}
        out = []
        for i in range(self.n) if streams is None else streams:
            i = self._index(i)
            c, j = next((c, int(np.flatnonzero(c.live & (c.streams == i))[0]))
                        for c in self._cohorts if (c.live & (c.streams == i)).any())
            if id(c) not in dumped:
                dumped[id(c)] = ({}, {})
                dump(c, "c", *dumped[id(c)])
            ops, arrays = column(*dumped[id(c)], c.streams.size, j)
            state = pack("stream", digest, {"tree": self.tree_name}, ops, arrays)
            state.update(count=np.array(self._count[i]), inside=np.array(self._inside[i]),
                         bound=self._bound[:, i].copy())
            out.append(state)
        return out

    def stream_state(self, stream: int) -> dict[str, np.ndarray]:
        """One stream's state on its own (:meth:`stream_states`)."""
        return self.stream_states([stream])[0]

    def restore_stream(self, stream: int, state) -> None:
        """Stream ``stream`` goes on from ``state`` (:meth:`stream_state` of a batch of the
        same spec and tree, of any size) exactly as the saved stream would; the other
        streams are unaffected."""
        i = self._index(stream)
        col = read(state, call_deep(spec_hash, self.spec, self.tree), "")
        mask = np.zeros(self.n, dtype=bool)
        mask[i] = True
        self._install(mask, [self._cohort([i], [col])], col[2], col[3], col[4])

    @classmethod
    def from_streams(cls, spec: ir.Spec, states, tree: str | None = None,
                     allow_out_of_bounds: bool = False) -> "BatchMonitor":
        """A batch whose stream j goes on from ``states[j]`` (:meth:`stream_state`, of one
        batch or of several); streams saved at the same point share a vectorized tree."""
        states = list(states)
        if not states:
            raise UsageError("from_streams needs at least one stream state")
        if tree is None:                        # no meta: check_header says what is wrong
            tree = (unpack(states[0], "stream") or ({}, {}))[0].get("tree")
        mon = cls(spec, tree, len(states), allow_out_of_bounds)
        mon._take_streams(states)
        return mon

    def _take_streams(self, states: list) -> None:
        digest = call_deep(spec_hash, self.spec, self.tree)
        cols = [read(s, digest, f"stream state {j}: ") for j, s in enumerate(states)]
        cohorts = [self._cohort(idx, [cols[j] for j in idx]) for idx in groups(cols)]
        self._cohorts = []
        self._install(np.ones(self.n, dtype=bool), cohorts, [c[2] for c in cols],
                      np.array([c[3] for c in cols]).T, [c[4] for c in cols])

    def _index(self, stream) -> int:
        if isinstance(stream, (bool, np.bool_)) or not isinstance(stream, (int, np.integer)) \
                or not 0 <= stream < self.n:
            raise UsageError(f"stream {stream!r} is not one of this batch's (0 … {self.n - 1})")
        return int(stream)

    def _cohort(self, streams: list[int], cols: list[tuple]) -> Cohort:
        ops, arrays = join([(col[0], col[1]) for col in cols])
        c = Cohort(self.tree, np.array(streams, dtype=np.int64))
        load(c, "c", ops, arrays)
        c.streams, c.live = np.array(streams, dtype=np.int64), np.ones(len(streams), dtype=bool)
        return c

    # ---- input
    def _rows(self, samples, mask: np.ndarray | None) -> np.ndarray:
        """The ``(N, n_signals)`` rows, every column checked by the rules of LANGUAGE.md §7
        (:func:`tbtc.sample_rules.column_values`); masked-out streams' rows become 0
        unchecked."""
        if mask is None and self._real and type(samples) is np.ndarray \
                and samples.dtype == np.float64 and samples.shape == (self.n, len(self.names)):
            # a whole float64 block of real signals: one check of every cell at once; a bad
            # cell goes the column-by-column way below, for its message
            fine = np.isfinite(samples)
            if not self.allow_out_of_bounds:
                fine &= (samples >= self._lo) & (samples <= self._hi)
            if fine.all():
                return samples.copy()
        if isinstance(samples, Mapping):
            cols = []
            for name in self.names:
                if name not in samples:
                    raise TraceError(f"sample {self._where()} has no value for signal "
                                     f"{name!r}", column=name)
                col = np.asarray(samples[name])
                if col.ndim > 1 or (col.ndim == 1 and col.shape[0] not in (1, self.n)):
                    raise TraceError(f"sample {self._where()} of signal {name!r} has shape "
                                     f"{col.shape}; expected ({self.n},), one value per "
                                     "stream", column=name)
                cols.append(np.broadcast_to(col, (self.n,)))
        else:
            block = np.asarray(samples)
            if block.shape != (self.n, len(self.names)):
                raise TraceError(f"sample {self._where()} has shape {block.shape}; expected "
                                 f"{(self.n, len(self.names))} (streams × signals "
                                 f"{', '.join(self.names)})")
            cols = list(block.T)
        streams = None if mask is None else np.flatnonzero(mask)
        rows = np.zeros((self.n, len(self.names)))
        for j, (col, rule) in enumerate(zip(cols, self._rules)):
            part = col if streams is None else col[streams]
            try:
                checked = column_values(part, rule, self.allow_out_of_bounds)
            except SampleError as err:
                stream = int(err.index if streams is None else streams[err.index]) \
                    if err.index is not None else 0
                k = int(self._count[stream])
                raise TraceError(f"{err.message} (sample {k}{self._stream(stream)})",
                                 column=err.column, hint=err.hint) from None
            if streams is None:
                rows[:, j] = checked
            else:
                rows[streams, j] = checked
        return rows

    def _where(self) -> str:
        return str(int(self._count.max())) if self.n == 1 else "batch"

    def _stream(self, stream: int) -> str:
        return f" of stream {stream}" if self.n > 1 else ""

    # ---- public
    def update(self, samples, mask: np.ndarray | None = None) -> np.ndarray:
        """Feed one sample per stream: an ``(N, n_signals)`` array in ``spec.signals``
        order, or a mapping name → ``(N,)``; returns ρ of every stream's prefix.  With a
        boolean ``mask`` of shape ``(N,)`` only the streams where it is true take their
        sample; the others' rows are ignored and their prefixes stay as they are.  A bad
        value, or a predicate NaN on a stream's sample, raises before any stream changes
        (the error names the lowest such stream)."""
        cohorts = self._cohorts
        if mask is not None:
            mask = self._mask(mask, "update")
        rows = self._rows(samples, mask)
        if self._guard is not None:
            self._guard.rows(rows, self._count, mask, self.n > 1)
        if mask is None:
            self._inside &= ((rows >= self._lo) & (rows <= self._hi)).all(axis=1)
        else:
            self._inside &= ~mask | ((rows >= self._lo) & (rows <= self._hi)).all(axis=1)
            self._split(mask)
            cohorts = [c for c in self._cohorts if mask[c.streams[c.live]].any()]
        for c in cohorts:
            if c.settled:
                c.k += 1
                continue
            if c.streams.size == 1:           # a one-stream cohort runs on floats
                c.advance(dict(zip(self.names, rows[c.streams[0]].tolist())))
                continue
            part = rows if c.streams.size == self.n else rows[c.streams]
            c.advance({name: part[:, j] for j, name in enumerate(self.names)})
        if mask is None:
            self._count += 1
        else:
            self._count[mask] += 1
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
