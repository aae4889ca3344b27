"""A landmark's atom rows with every expression choice read off the recorded trace.

In a landmark program (:mod:`tbtc.milp.witness`) each abs/min/max and polygon side
would be a binary fixed to the option the recorded trace takes; building those
binaries and rows only for presolve to remove them dominated a 1000-step repair
(16 binaries and rows per norm and sample).  Here the choice is made while lowering,
one numpy step per expression node over all the atom's samples:

* max(a_1, …, a_m) from below: the a_k largest on the recorded trace (ties: the first),
  a valid restriction, since a_k ≤ max;
* ‖v‖ from below (``hypot(a, b)``, ``sqrt(a^2 + b^2)``): the tangent ⟨u, v⟩ with u the
  unit vector of v on the recorded trace ((1, 0) where it is 0); ⟨u, v⟩ ≤ ‖u‖‖v‖ = ‖v‖
  (Cauchy–Schwarz) for any unit u, with equality at the recorded point.  So "outside the
  disk of radius r about c" is the single row u·(p − c) ≥ r + δ, the half-plane tangent
  to the disk where the recorded position looks at it.  A recorded pass *through* the
  disk would turn u by ~π within a step there (the samples before the centre pushed back,
  those after pushed ahead: no path does both), so on such a pass u is tilted towards one
  side, ``v + r·n`` with n the normal of the pass's direction on the side of its closest
  approach: the tangents then sweep round that side, a path hugging the disk meets them
  (disks that overlap are passed on one side, :func:`cluster_sides`);
* ‖v‖ from above: the inscribed K-gon as in :mod:`tbtc.milp.encode_expr`, an LP
  (one variable and K rows per sample, no binary): "inside a disk" is convex.

Every restriction is sound (a solution satisfies the real atom; the offline evaluator
checks the repair anyway).  An expression this cannot lower (a product with a factor
of varying sign around a choice, a NaN in a data column) returns None, and the caller
lowers it per sample with :class:`~tbtc.milp.encode_expr.Builder`.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.milp.encode_expr import Sense, _squares
from tbtc.milp.model import Model
from tbtc.passes import signals_of

__all__ = ["Rows", "Context", "lower", "add_at_least"]

INF = math.inf


@dataclass(frozen=True, slots=True)
class Rows:
    """Per sample i: const[i] + Σ_t vals_t[i]·x[cols_t[i]]; ``exact``: no choice was made
    (the same term bounds the expression from both sides)."""

    terms: tuple[tuple[np.ndarray, np.ndarray], ...]
    const: np.ndarray
    exact: bool

    def scale(self, c: np.ndarray | float) -> "Rows":
        return Rows(tuple((cols, c * vals) for cols, vals in self.terms), c * self.const,
                    self.exact)

    def __add__(self, other: "Rows") -> "Rows":
        return Rows(self.terms + other.terms, self.const + other.const,
                    self.exact and other.exact)


@dataclass(frozen=True)
class Context:
    """The atom's samples, the state variables there and the recorded columns there."""

    model: Model
    samples: np.ndarray
    states: Mapping[str, np.ndarray]        # signal → its variable at each sample
    bounded: frozenset[str]                 # state signals with declared bounds
    recorded: Mapping[str, np.ndarray]      # every column, at the samples
    sides: int
    gap: np.ndarray | None = None           # how far ρ must rise per sample (a hint only)
    elastic: list | None = None             # collects a slack variable per row, when given
    key: object = None                      # the atom's, for ``passes`` and ``override``
    passes: list | None = None              # collects each tilted pass (see _tilt_passes)
    override: Mapping | None = None         # pass → side (±1) instead of the pass's own
    polygons: bool = True                   # False: a norm from above is not lowered (None)

    def value(self, e: ir.Expr) -> np.ndarray:
        return eval_expr(e, self.recorded, self.samples.size)

    def reads_states(self, e: ir.Expr) -> bool:
        return bool(signals_of(e) & self.states.keys())


def add_at_least(ctx: Context, rho: ir.Expr, lo: float, sense: Sense = Sense.LOWER
                 ) -> bool | None:
    """Rows ρ ≥ lo at every sample of ``ctx``; False when a sample's ρ reads no variable
    and is below lo, None when ρ cannot be lowered here (nothing was added).  With
    ``sense=Sense.UPPER`` the rows bound ρ from above instead: implied by ρ ≥ lo (a
    relaxation; no pass is tilted)."""
    if sense is Sense.LOWER:
        ctx = dataclasses.replace(ctx, gap=lo - ctx.value(rho))
    rows = lower(rho, ctx, sense)            # on None, a K-gon's rows may stay: t ≥ sides
    if rows is None:                           # with t unbounded above, always feasible
        return None
    k = ctx.samples.size
    cols = np.stack([c for c, _ in rows.terms], axis=1) if rows.terms else \
        np.empty((k, 0), dtype=np.int64)
    vals = np.stack([v for _, v in rows.terms], axis=1) if rows.terms else np.empty((k, 0))
    live = vals != 0
    empty = ~live.any(axis=1)
    if (rows.const[empty] < lo).any():
        return False
    keep = ~empty
    cols, vals, live = cols[keep], vals[keep], live[keep]
    if cols.shape[0]:
        r = np.repeat(np.arange(cols.shape[0]), cols.shape[1]).reshape(cols.shape)
        r, c, v = r[live], cols[live], vals[live]
        if ctx.elastic is not None:           # ρ + s ≥ lo, s ≥ 0 priced by the caller
            s = ctx.model.add_vars(cols.shape[0], 0.0, INF, name="slack")
            ctx.elastic.append(s)
            r, c = np.r_[r, np.arange(s.size)], np.r_[c, s]
            v = np.r_[v, np.ones(s.size)]
        ctx.model.add_rows(r, c, v, lo - rows.const[keep], INF, name="atom")
    return True


@functools.singledispatch
def lower(e: ir.Expr, ctx: Context, sense: Sense) -> Rows | None:
    """A bound on e from ``sense``'s side at every sample, choices from the recorded trace."""
    return None


def _constant(e: ir.Expr, ctx: Context) -> Rows | None:
    v = ctx.value(e)
    return None if np.isnan(v).any() else Rows((), v, True)


@lower.register
def _(e: ir.Num, ctx: Context, sense: Sense) -> Rows | None:
    return Rows((), np.full(ctx.samples.size, e.value), True)


@lower.register
def _(e: ir.Var, ctx: Context, sense: Sense) -> Rows | None:
    if e.name not in ctx.states:
        return _constant(e, ctx)
    if e.name not in ctx.bounded:        # the Builder says what to declare
        return None
    return Rows(((ctx.states[e.name], np.ones(ctx.samples.size)),),
                np.zeros(ctx.samples.size), True)


@lower.register
def _(e: ir.Neg, ctx: Context, sense: Sense) -> Rows | None:
    out = lower(e.arg, ctx, sense.flip)
    return None if out is None else out.scale(-1.0)


def _scaled(e: ir.Expr, c: np.ndarray, ctx: Context, sense: Sense) -> Rows | None:
    """c·e for a per-sample factor c: a choice inside e needs one sign of c throughout."""
    if np.isnan(c).any() or np.isinf(c).any():
        return None
    if (c >= 0).all() or (c <= 0).all():
        out = lower(e, ctx, sense if (c >= 0).all() else sense.flip)
    else:
        out = lower(e, ctx, sense)
        out = out if out is not None and out.exact else None
    return None if out is None else out.scale(c)


@lower.register
def _(e: ir.BinOp, ctx: Context, sense: Sense) -> Rows | None:
    if not ctx.reads_states(e):
        return _constant(e, ctx)
    match e.op:
        case ir.ArithOp.ADD | ir.ArithOp.SUB:
            left = lower(e.left, ctx, sense)
            right = lower(e.right, ctx, sense if e.op is ir.ArithOp.ADD else sense.flip)
            if left is None or right is None:
                return None
            return left + (right if e.op is ir.ArithOp.ADD else right.scale(-1.0))
        case ir.ArithOp.MUL:
            for c, other in ((e.left, e.right), (e.right, e.left)):
                if not ctx.reads_states(c):
                    return _scaled(other, ctx.value(c), ctx, sense)
        case ir.ArithOp.DIV if not ctx.reads_states(e.right):
            c = ctx.value(e.right)
            if (c != 0).all():
                return _scaled(e.left, 1.0 / c, ctx, sense)
    return None


def _choose(options: list[Rows], values: np.ndarray) -> Rows:
    """Per sample the option with the largest recorded value (ties: the first)."""
    best = np.argmax(values, axis=0)
    terms, const = [], np.zeros(best.size)
    for k, opt in enumerate(options):
        pick = best == k
        terms.extend((cols, np.where(pick, vals, 0.0)) for cols, vals in opt.terms)
        const = np.where(pick, opt.const, const)
    return Rows(tuple(terms), const, all(o.exact for o in options) and len(options) == 1)


@lower.register
def _(e: ir.Call, ctx: Context, sense: Sense) -> Rows | None:
    if not ctx.reads_states(e):
        return _constant(e, ctx)
    match e.func:
        case ir.Func.ABS:
            return lower(ir.Call(ir.Func.MAX, (e.args[0], ir.Neg(e.args[0])), e.span), ctx,
                         sense)
        case ir.Func.MAX if sense is Sense.LOWER:
            options = [lower(a, ctx, sense) for a in e.args]
            if any(o is None for o in options):
                return None
            return _choose(options, np.stack([ctx.value(a) for a in e.args]))
        case ir.Func.MIN:   # min(a) = −max(−a)
            neg = ir.Call(ir.Func.MAX, tuple(ir.Neg(a) for a in e.args), e.span)
            out = lower(neg, ctx, sense.flip)
            return None if out is None else out.scale(-1.0)
        case ir.Func.DEG | ir.Func.RAD:
            c = 180.0 / math.pi if e.func is ir.Func.DEG else math.pi / 180.0
            return _scaled(e.args[0], np.full(ctx.samples.size, c), ctx, sense)
        case ir.Func.HYPOT:
            return _norm(list(e.args), ctx, sense, id(e))
        case ir.Func.SQRT:
            parts = _squares(e.args[0])
            if parts is not None:
                return _norm(parts, ctx, sense, id(e))
    return None


def _norm(parts: list[ir.Expr], ctx: Context, sense: Sense, node: int = 0) -> Rows | None:
    """‖(a, b)‖: the recorded tangent from below, the inscribed K-gon from above."""
    if len(parts) != 2:
        return None
    comps = [lower(a, ctx, sense) for a in parts]
    if any(c is None or not c.exact for c in comps):
        return None
    if sense is Sense.LOWER:
        v = np.stack([ctx.value(a) for a in parts])
        size = np.hypot(v[0], v[1])
        flat = size == 0
        u = np.where(flat, np.array([[1.0], [0.0]]), v / np.where(flat, 1.0, size))
        if ctx.gap is not None:
            plane = tuple(_signal_of(ctx, c) for c in comps)
            centre = -np.stack([c.const for c in comps])
            _tilt_passes(u, v, size, ctx.samples, size + ctx.gap, ctx, (ctx.key, node), plane,
                         centre)
        out = comps[0].scale(u[0]) + comps[1].scale(u[1])
        return Rows(out.terms, out.const, False)
    if not ctx.polygons:
        return None
    k, K = ctx.samples.size, ctx.sides
    t = ctx.model.add_vars(k, 0.0, INF, name="norm")
    inv = 1.0 / math.cos(math.pi / K)
    for th in 2.0 * math.pi * np.arange(K) / K:      # side_θ / cos(π/K) − t ≤ 0
        side = (comps[0].scale(inv * math.cos(th)) + comps[1].scale(inv * math.sin(th)))
        cols = np.stack([c for c, _ in side.terms] + [t], axis=1)
        vals = np.stack([v for _, v in side.terms] + [-np.ones(k)], axis=1)
        ctx.model.add_rows(np.repeat(np.arange(k), cols.shape[1]), cols.ravel(),
                           vals.ravel(), np.full(k, -INF), -side.const, name="norm")
    return Rows(((t, np.ones(k)),), np.zeros(k), False)


def _signal_of(ctx: Context, rows: Rows) -> tuple:
    """Which state signals (with their coefficients' signs) a component reads: passes in
    the same plane are those of the same signals."""
    out = []
    for cols, vals in rows.terms:
        name = next((k for k, st in ctx.states.items() if np.array_equal(st, cols)), None)
        out.append((name, float(np.sign(vals[0])) if vals.size else 0.0))
    return tuple(sorted(out, key=repr))


@dataclass(frozen=True, slots=True)
class Pass:
    """A recorded run of samples near a disk (closer than twice the distance it must keep):
    its key (atom, norm, first sample; None for a run that stays clear, which is not
    tilted), its samples [first, last], the plane it is in, the disk's centre and the
    distance to keep at the closest sample, the point there, the normal of the run's
    travel and the side (±1 about it) the tilt takes."""

    key: tuple | None
    first: int
    last: int
    plane: tuple
    centre: tuple[float, float]
    need: float
    point: tuple[float, float]
    normal: tuple[float, float]
    side: float


def _runs(mask: np.ndarray, samples: np.ndarray) -> list[np.ndarray]:
    cut = np.flatnonzero((np.diff(samples) != 1) | (mask[1:] != mask[:-1])) + 1
    return [r for r in np.split(np.arange(mask.size), cut) if mask[r[0]]]


def _tilt_passes(u: np.ndarray, v: np.ndarray, size: np.ndarray, samples: np.ndarray,
                 need: np.ndarray, ctx: Context | None = None, key: tuple = (),
                 plane: tuple = (), centre: np.ndarray | None = None) -> None:
    """Tilt ``u`` in place on each recorded pass through the disk (see the module): on a
    run of consecutive samples closer than ``need``, u ∝ v + λ·need·n with λ = 1 − size/need
    (radial at the rim, n at the centre); samples already far enough keep theirs.  The
    side is the pass's closest approach's unless ``ctx.override`` names one; when
    ``ctx.passes`` is a list, each pass, and each run within twice ``need`` of the centre
    that stays clear, is appended to it (a :class:`Pass`)."""
    finite = np.isfinite(need)
    inside = finite & (size < need)
    collect = ctx is not None and ctx.passes is not None and centre is not None
    if collect:
        for run in _runs(finite & (size < 2.0 * need) & ~inside, samples):
            close = run[np.argmin(size[run] - need[run])]
            ctx.passes.append(Pass(None, int(samples[run[0]]), int(samples[run[-1]]), plane,
                                   tuple(centre[:, close]), float(need[close]),
                                   tuple(centre[:, close] + v[:, close]), (0.0, 0.0), 0.0))
    for run in _runs(inside, samples):
        a, b = max(run[0] - 1, 0), min(run[-1] + 1, size.size - 1)
        a = a if samples[run[0]] - samples[a] <= 1 else run[0]
        b = b if samples[b] - samples[run[-1]] <= 1 else run[-1]
        travel = v[:, b] - v[:, a]
        length = math.hypot(travel[0], travel[1])
        if length <= 1e-9 * max(1.0, float(need[run].max())):
            continue                      # standing in the disk: radial is right
        n = np.array([-travel[1], travel[0]]) / length
        close = run[np.argmin(size[run])]
        side = -1.0 if float(n @ v[:, close]) < 0 else 1.0
        name = key + (int(samples[run[0]]),)
        if collect:
            ctx.passes.append(Pass(name, int(samples[a]), int(samples[b]), plane,
                                   tuple(centre[:, close]), float(need[close]),
                                   tuple(centre[:, close] + v[:, close]), tuple(n), side))
        lam = 1.0 - size[run] / need[run]
        if ctx is not None and ctx.override is not None and name in ctx.override:
            side = ctx.override[name]     # against the pass's own lean: the approach and
            run = _widen(run, finite & (size < 2.0 * need), samples)   # the leaving tilt too
            lam = np.clip(2.0 - size[run] / need[run], 0.0, 1.0)
        w = v[:, run] + side * lam * need[run] * n[:, None]
        norm = np.hypot(w[0], w[1])
        ok = norm > 0
        u[:, run[ok]] = w[:, ok] / norm[ok]


def _widen(run: np.ndarray, near: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """The run of consecutive ``near`` samples that holds ``run``."""
    lo, hi = int(run[0]), int(run[-1])
    while lo > 0 and near[lo - 1] and samples[lo] - samples[lo - 1] == 1:
        lo -= 1
    while hi + 1 < near.size and near[hi + 1] and samples[hi + 1] - samples[hi] == 1:
        hi += 1
    return np.arange(lo, hi + 1)


def cluster_sides(passes: list[Pass]) -> dict[tuple, float]:
    """One side per cluster of disks that no path passes between: disks whose kept
    distances overlap (centres closer than the sum), near the same samples (runs that
    overlap in time), in the same plane.  A pass through one of them goes round the
    whole cluster on the side of its centroid that the pass is on.  Only the passes whose
    side that changes are returned."""
    out: dict[tuple, float] = {}
    for q in passes:
        if q.key is None:
            continue
        members, frontier = [q], [q]
        while frontier:                      # the cluster: connected overlapping disks
            a = frontier.pop()
            for b in passes:
                if b in members or b.plane != a.plane or b.first > a.last + 1 or \
                        a.first > b.last + 1:
                    continue
                if math.dist(a.centre, b.centre) < a.need + b.need:
                    members.append(b)
                    frontier.append(b)
        if len(members) < 2:
            continue
        centroid = np.mean([m.centre for m in members], axis=0)
        lean = float(np.dot(q.normal, np.subtract(q.point, centroid)))
        side = -1.0 if lean < 0 else 1.0
        if side != q.side:
            out[q.key] = side
    return out
