"""Online monitors: one stream (:class:`Monitor`), or N at once (:class:`BatchMonitor`).

After k samples, ``value`` is the offline robustness of the prefix,
ρ(T, σ^{[0, k−1]}) (LANGUAGE.md §6), and ``interval()`` bounds ρ of every
completion of the prefix (see :mod:`tbtc.online.bounds`).

Cost per update: the operator tree's own step (see :mod:`tbtc.online.formula`,
:mod:`tbtc.online.first`, :mod:`tbtc.online.tree`, :mod:`tbtc.online.chain`) plus
O(signals) input checks (one compiled call for a ``dict`` sample,
:mod:`tbtc.online.sample`); a ``dict`` of plain numbers without a time, on a float root, takes
a hot path written out in :meth:`Monitor.update` (any other sample: ``_careful``).  A one-stream monitor of a leaf, par or timeout over STL
whose unbounded F/G/U (if any) sit at the root runs on Python floats, with no numpy call
per sample (:mod:`tbtc.online.scalar`, :mod:`tbtc.online.scalar_root`: the numpy
operators' algorithms on floats, 1.6–4× faster at one stream); any other tree steps the
numpy operators with its predicates on floats (:mod:`tbtc.online.compile`).
A predicate that is NaN on a new sample is an :class:`~tbtc.errors.EvaluationError`
before anything steps (:mod:`tbtc.online.guard`): the sample is refused, the state kept.
Nothing else runs per sample: the interval is computed only when ``interval()`` or
``verdict`` is asked (O(|T|)), and once the root's value is final — bounded STL past
its horizon, under par/timeout/not/and/or — the tree is no longer stepped, so an
update is the input check alone.  A :class:`Monitor` keeps its samples (O(k) memory)
so that ``segments()`` can run the offline evaluator on demand, unless made with
``keep_samples=False``.  Timestamps: :mod:`tbtc.online.clock`.

N streams at once: :class:`tbtc.online.batch.BatchMonitor`.
"""
from __future__ import annotations

import functools
import math
from array import array

import numpy as np

from tbtc import ir
from tbtc.deep import SHALLOW, call_deep
from tbtc.eval.offline import Segment, evaluate
from tbtc.online.batch import VERDICTS, BatchMonitor, Cohort, box
from tbtc.errors import TraceError, UsageError
from tbtc.online.bounds import float_interval
from tbtc.online.clock import Clock
from tbtc.online.guard import guard
from tbtc.online.sample import compile_reader
from tbtc.online.past_float import build_root
from tbtc.online.state import check_header, dump, load, pack, spec_hash, unpack
from tbtc.passes import core
from tbtc.samples import SampleReader

__all__ = ["Monitor", "BatchMonitor", "make_monitor"]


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

    def __init__(self, spec: ir.Spec, tree: str | None = None,
                 allow_out_of_bounds: bool = False, on_gap: str = "error",
                 keep_samples: bool = True) -> None:
        self.spec, self.tree = spec, core(spec.tree(tree))     # release written out
        self.tree_name = tree
        self.names = spec.signal_names
        self.allow_out_of_bounds = allow_out_of_bounds
        self.period = dict(spec.params).get("period")
        self.keep_samples = keep_samples
        self._clock = Clock(self.period, on_gap)
        self._reader = SampleReader(spec.signals, allow_out_of_bounds)
        self._fast = compile_reader(spec.signals)
        self._box = box(spec)
        self._guard = guard(self.tree, self.names)
        if self.tree.depth > SHALLOW:
            # operators recurse once per level: a deep tree steps on the deep thread, and
            # only a deep one (a shallow tree's update pays nothing for it)
            for name in ("reset", "update", "interval", "segments"):
                setattr(self, name, functools.partial(call_deep, getattr(self, name)))
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the monitor is as new."""
        self._root = build_root(self.tree, self.names)      # floats, else numpy
        if self._root is None:
            self._cohort = Cohort(self.tree, np.zeros(1, dtype=np.int64))
            self._value = float(self._cohort.root.out[0])
            self._settled = self._cohort.settled
        else:
            self._cohort = None
            self._stop = math.inf if self._root.settle is None else self._root.settle
            self._value = self._root.first(0)
            self._settled = self._stop <= 0
        self._samples = array("d")             # row-major, 8 bytes a value
        self._k = 0
        self._clock.last = None
        self._last: list[float] | None = None  # the newest sample, for a hold
        self._bound = (-math.inf, math.inf)
        self._inside = True

    # ---- public
    def update(self, sample, t: float | None = None) -> float:
        """Feed one sample (mapping name → value, or 1-D array in ``spec.signals`` order),
        checked by the rules of LANGUAGE.md §7 (:mod:`tbtc.samples`); an out-of-bounds
        value is an error unless ``allow_out_of_bounds``, and then widens ``interval()``
        to the whole line.  A bad value, or a predicate that is NaN on the sample, raises
        before the monitor changes: the sample is not taken.

        ``t`` is the sample's time: it must advance, and with the spec's ``period`` step
        by it; a gap of whole periods is an error, or with ``on_gap="hold"`` the last
        sample is repeated at each missing instant (:mod:`tbtc.online.clock`).  Once one
        sample has a time, every later one needs one."""
        if type(sample) is dict and t is None:
            # the hot path: a dict of plain numbers, no time, a float root (one call
            # reads and checks the sample; anything else is the careful path below)
            try:
                vals = self._fast(sample)
            except KeyError:
                vals = None
            if vals is not None and self._clock.last is None and self._root is not None:
                if self._guard is not None:
                    self._guard.floats(vals, self._k)
                self._last = vals
                if self.keep_samples:
                    self._samples.extend(vals)
                self._k = k = self._k + 1
                if self._settled:
                    return self._value
                self._value = v = self._root.step(k, vals)
                self._settled = k >= self._stop
                return v
            return self._careful(sample, t, vals)
        return self._careful(sample, t, None)

    def _careful(self, sample, t: float | None, vals: list[float] | None) -> float:
        """:meth:`update` of any sample (``vals``: the fast path's reading of it, if any):
        the rules' own check, times, the numpy engine."""
        if vals is None and type(sample) is dict:
            try:
                vals = self._fast(sample)
            except KeyError:
                pass
        inside = True
        if vals is None:
            vals = self._reader.values(sample, self._k)
            inside = self._reader.inside(vals)
        if self._guard is not None:
            self._guard.floats(vals, self._k)
        if t is not None:
            for _ in range(self._clock.advance(t, self._k)):
                self._take(self._last, True)
        elif self._clock.last is not None:
            raise TraceError(f"sample {self._k} has no time, but the samples before it had",
                             column="t", hint="give every sample its time, update(sample, t=...)")
        self._last = vals
        if self._settled and inside and not self.keep_samples:
            self._k += 1                     # a settled root: nothing else
            return self._value
        return self._take(vals, inside)

    def _take(self, vals, inside: bool) -> float:
        self._last = vals
        self._inside = self._inside and inside
        if self.keep_samples:
            self._samples.extend(vals)
        self._k += 1
        if self._settled:                    # the root's value is final
            return self._value
        root = self._root
        if root is None:
            c = self._cohort
            c.advance(dict(zip(self.names, vals)))
            self._settled = c.settled
            self._value = v = float(c.root.out[0])
            return v
        v = root.step(self._k, vals)
        self._settled = self._k >= self._stop
        self._value = v
        return v

    # ---- saving
    def state(self) -> dict[str, np.ndarray]:
        """The monitor as a dict of numpy arrays (``np.savez`` holds it, no pickle):
        versioned, tagged with a hash of the spec's tree, signals and params
        (:mod:`tbtc.online.state`).  O(the operators' state); the samples are in it only
        with ``keep_samples``."""
        meta = {"tree": self.tree_name, "k": self._k, "value": self._value,
                "settled": self._settled, "bound": list(self._bound), "inside": self._inside,
                "time": self._clock.last, "engine": self._engine(),
                "keep_samples": self.keep_samples}
        ops: dict = {}
        arrays: dict[str, np.ndarray] = {}
        if self._last is not None:
            arrays["last"] = np.array(self._last, dtype=np.float64)
        if self.keep_samples:
            arrays["samples"] = np.frombuffer(self._samples, dtype=np.float64).copy()
        dump(self._cohort if self._root is None else self._root, "root", ops, arrays)
        return pack("monitor", self._digest(), meta, ops, arrays)

    @classmethod
    def restore(cls, spec: ir.Spec, state, tree: str | None = None,
                allow_out_of_bounds: bool = False, on_gap: str = "error",
                keep_samples: bool | None = None) -> "Monitor":
        """A monitor of ``spec`` that goes on from ``state`` (:meth:`state`, or ``np.load``
        of its ``.npz``) exactly as the saved one would; ``tree`` defaults to the saved
        one's.  A state of another spec or tree is a :class:`~tbtc.errors.UsageError`."""
        meta, ops = unpack(state, "monitor") or ({}, {})
        mon = cls(spec, tree if tree is not None else meta.get("tree"), allow_out_of_bounds,
                  on_gap, meta.get("keep_samples", True) if keep_samples is None
                  else keep_samples)
        check_header(state, "monitor", mon._digest())
        if meta["engine"] != mon._engine():
            raise UsageError("the state was saved by another engine of this spec",
                             hint="restore it with the tbtc version that saved it")
        load(mon._cohort if mon._root is None else mon._root, "root", ops, state)
        mon._k, mon._value, mon._settled = int(meta["k"]), float(meta["value"]), meta["settled"]
        mon._bound, mon._inside = tuple(meta["bound"]), bool(meta["inside"])
        mon._clock.last = meta["time"]
        mon._last = np.asarray(state["last"]).tolist() if "last" in state else None
        if mon.keep_samples and "samples" in state:
            mon._samples = array("d", np.asarray(state["samples"]).tolist())
        elif mon.keep_samples and mon._k:
            raise UsageError("the state holds no samples, so this monitor cannot keep them",
                             hint="restore it with keep_samples=False")
        return mon

    def _engine(self) -> str:
        """The engine's name in a state: "numpy", "float", or a float root's own layout."""
        return "numpy" if self._root is None else getattr(self._root, "engine", "float")

    def _digest(self) -> str:
        return call_deep(spec_hash, self.spec, self.tree)

    @property
    def time(self) -> float | None:
        """The time of the newest sample (``None``: no sample had one)."""
        return self._clock.last

    @property
    def value(self) -> float:
        """ρ(T, [0, k−1]) of the prefix seen so far."""
        return self._value

    def interval(self) -> tuple[float, float]:
        """(lo, hi) on ρ of every completion of the prefix (see :meth:`BatchMonitor.interval`)."""
        if not self._inside:
            self._bound = (-math.inf, math.inf)
            return self._bound
        if self._root is not None:
            lo, hi = (self._value, self._value) if self._settled else \
                float_interval(self._root, self._k, self._box)
        else:
            ilo, ihi = self._cohort.bounds(self._box)
            lo, hi = float(ilo[0]), float(ihi[0])
        lo, hi = min(lo, self._value), max(hi, self._value)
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
        O(offline) per call and nothing per update.  Needs ``keep_samples=True``."""
        if not self.keep_samples:
            raise UsageError("segments() needs the samples, and this monitor does not keep "
                             "them", hint="make it with keep_samples=True")
        k = self._k
        # a copy: a live view would stop the array from growing
        data = np.frombuffer(self._samples, dtype=np.float64).copy().reshape(k, len(self.names))
        cols = {name: data[:, j] for j, name in enumerate(self.names)}
        return evaluate(self.tree, cols, k, segments=True).segments


def make_monitor(spec: ir.Spec, tree: str | None = None, batch: int | None = None,
                 allow_out_of_bounds: bool = False, **options) -> Monitor | BatchMonitor:
    """An online monitor of ``spec.tree(tree)``; with ``batch=N``, N streams at once.
    Samples outside the declared bounds are an error unless ``allow_out_of_bounds``;
    ``options`` (one stream): ``on_gap``, ``keep_samples`` (:class:`Monitor`)."""
    if batch is None:
        return Monitor(spec, tree, allow_out_of_bounds, **options)
    if options:
        raise UsageError(f"{', '.join(options)}: options of a one-stream monitor, not of a "
                         "batch")
    return BatchMonitor(spec, tree, batch, allow_out_of_bounds)
