"""Linear terms, one-sided min/max and the exact lowering of predicate expressions.

Every quantity of the encoding is an affine :class:`Lin` over model variables
with interval bounds [lo, hi] that hold for *every* assignment inside the
variable bounds (interval arithmetic, so each big-M is derived per row from
declared signal bounds, never a constant).  The encoding is one-sided: a term
L for a value v (robustness or expression) satisfies

    LOWER:  L ≤ v in every feasible assignment, and L = v is attainable,
    UPPER:  L ≥ v likewise,

so max(a, b) from below and min(a, b) from above need one binary per
argument (t ≤ a_k + M_k(1 − z_k), Σ z_k = 1, M_k = hi(t) − lo(a_k)), while
min from below and max from above are plain LP rows (t ≤ a_k, t ≥ a_k).
This is the standard MILP encoding of STL robustness (Raman et al., CDC 2014;
Belta & Sadraddini, "Formal methods for control synthesis: an optimization
perspective", 2019) with the big-M tightened per constraint.

Euclidean norms ‖v‖ of two affine components (``hypot(a, b)``,
``sqrt(a^2 + b^2)``) use K-gons (``sides``, default 16), both sound:
UPPER uses the regular K-gon *inscribed* in the unit circle,
‖v‖ ≤ max_k ⟨v, n_k⟩ / cos(π/K) (an LP), so "distance ≤ r" becomes "inside
the K-gon inscribed in the circle of radius r"; LOWER uses the *circumscribed*
K-gon, max_k ⟨v, n_k⟩ ≤ ‖v‖ (one binary per side), so "distance ≥ r" becomes
"outside the K-gon circumscribed about it".  Other non-linear expressions
raise :class:`~tbtc.errors.EncodingError` naming the predicate.
"""
from __future__ import annotations

import enum
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.errors import EncodingError
from tbtc.eval.expr import eval_expr
from tbtc.eval.nan import nan_error
from tbtc.milp.model import Model, VarType
from tbtc.passes import signals_of

__all__ = ["Lin", "Sense", "Group", "Builder", "DEFAULT_SIDES"]

INF = math.inf
DEFAULT_SIDES = 16
_UNSEEN = object()
_FLAT = 8           # operands of nested mins considered together for a pair bound


@dataclass(frozen=True, slots=True)
class Lin:
    """const + Σ vals[k]·x[cols[k]], whose value always lies in [lo, hi]."""

    cols: tuple[int, ...]
    vals: tuple[float, ...]
    const: float
    lo: float
    hi: float

    @staticmethod
    def constant(c: float) -> "Lin":
        return Lin((), (), float(c), float(c), float(c))

    def __add__(self, other: "Lin") -> "Lin":
        return Lin(self.cols + other.cols, self.vals + other.vals, self.const + other.const,
                   self.lo + other.lo, self.hi + other.hi)

    def scale(self, c: float) -> "Lin":
        lo, hi = (c * self.lo, c * self.hi) if c >= 0 else (c * self.hi, c * self.lo)
        if c == 0:
            lo = hi = 0.0
        return Lin(self.cols, tuple([c * v for v in self.vals]), c * self.const, lo, hi)

    def value(self, x: np.ndarray) -> float:
        return self.const + float(np.dot(np.asarray(self.vals), x[list(self.cols)])) \
            if self.cols else self.const


class Sense(enum.Enum):
    LOWER = 1
    UPPER = -1

    @property
    def flip(self) -> "Sense":
        return Sense.UPPER if self is Sense.LOWER else Sense.LOWER


@dataclass(frozen=True)
class Group:
    """A set of binaries of which one (par: at least M) is chosen, and what they mean.

    ``key`` says where it comes from (a tree node's path and segment, or a
    formula position); ``values(columns)`` gives each option's value on a trace
    (for landmarks: the witness is the argmax).  ``binaries[k]`` = 1 chooses
    ``options[k]``, except for a two-way max, whose single binary chooses the
    first option at 1 and the second at 0.
    """

    key: tuple
    binaries: np.ndarray
    options: tuple
    values: Callable[[Mapping[str, np.ndarray]], np.ndarray] | None = None


class Builder:
    """Variables, rows (buffered, flushed as one block) and one-sided min/max over Lin."""

    def __init__(self, model: Model, signals: Sequence[ir.SignalDecl], length: int,
                 fixed: Mapping[str, np.ndarray], sides: int = DEFAULT_SIDES) -> None:
        if sides < 3:
            raise ValueError("a polygon needs at least 3 sides")
        self.model, self.n, self.sides = model, length, sides
        self.decls = {d.name: d for d in signals}
        self.fixed = {k: np.asarray(v, dtype=np.float64) for k, v in fixed.items()}
        self.states: dict[str, np.ndarray] = {}
        self._bounds: dict[int, tuple[float, float]] = {}
        # rows as flat lists (entries, then per-row size and bounds), not a tuple per row:
        # the garbage collector walks every tracked tuple, and with one per row its
        # collections took up to half of a 1000-step encoding
        self._row_cols: list[int] = []
        self._row_vals: list[float] = []
        self._row_size: list[int] = []
        self._row_lo: list[float] = []
        self._row_hi: list[float] = []
        self.groups: list[Group] = []
        self.collapsed = 0      # max terms decided by bounds, without a binary
        self.predicate: ir.Formula | None = None
        for d in signals:
            if d.name in self.fixed:
                continue
            b = d.bounds or (-INF, INF)
            vtype = {ir.SigType.REAL: VarType.CONTINUOUS, ir.SigType.INT: VarType.INTEGER,
                     ir.SigType.BOOL: VarType.BINARY}[d.type]
            idx = model.add_vars(length, b[0], b[1], vtype, name=d.name)
            self.states[d.name] = idx
            for j in idx:
                self._bounds[int(j)] = b
        self._columns = {name: idx.tolist() for name, idx in self.states.items()}
        self._affine: dict[tuple[int, Sense], tuple | None] = {}
        self._affine_keep: list[ir.Expr] = []
        self._operands: dict[int, list[Lin]] = {}     # min variable → the terms it is below

    # ------------------------------------------------------------------ primitives
    def var(self, lo: float, hi: float, vtype: VarType = VarType.CONTINUOUS,
            name: str = "aux") -> Lin:
        j = self.model.add_var(lo, hi, vtype, name)
        self._bounds[j] = (lo, hi)
        return Lin((j,), (1.0,), 0.0, lo, hi)

    def binaries(self, k: int, name: str) -> np.ndarray:
        idx = self.model.add_vars(k, 0.0, 1.0, VarType.BINARY, name)
        for j in idx:
            self._bounds[int(j)] = (0.0, 1.0)
        return idx

    def row(self, lin: Lin, lo: float, hi: float) -> None:
        """lo ≤ lin ≤ hi (the constant moved to the bounds)."""
        self._row_cols.extend(lin.cols)
        self._row_vals.extend(lin.vals)
        self._row_size.append(len(lin.cols))
        self._row_lo.append(lo - lin.const)
        self._row_hi.append(hi - lin.const)

    def le(self, a: Lin, b: Lin) -> None:
        """a ≤ b; nothing when the bounds already imply it."""
        if a.hi > b.lo:     # the row a − b ≤ 0, built without intermediate Lins (hot)
            self._difference(a, b)
            self._row_lo.append(-INF)
            self._row_hi.append(-(a.const - b.const))

    def _difference(self, a: Lin, b: Lin, extra: int = 0) -> None:
        """The entries of a − b for a new row (``extra`` more entries follow)."""
        self._row_cols.extend(a.cols)
        self._row_cols.extend(b.cols)
        self._row_vals.extend(a.vals)
        self._row_vals.extend([-v for v in b.vals])
        self._row_size.append(len(a.cols) + len(b.cols) + extra)

    def le_unless(self, a: Lin, b: Lin, z: int | None, when: bool = True) -> None:
        """a ≤ b + M(1 − z) (``when=False``: a ≤ b + M·z), M = hi(a) − lo(b); a ≤ b if z is None."""
        if z is None:
            self.le(a, b)
            return
        big_m = a.hi - b.lo
        if big_m > 0:       # a − b + M z ≤ M, or a − b − M z ≤ 0
            self._difference(a, b, extra=1)
            self._row_cols.append(z)
            self._row_vals.append(big_m if when else -big_m)
            self._row_lo.append(-INF)
            self._row_hi.append((big_m if when else 0.0) - (a.const - b.const))

    def flush(self) -> None:
        if not self._row_size:
            return
        sizes = np.array(self._row_size, dtype=np.int64)
        self.model.add_rows(np.repeat(np.arange(sizes.size), sizes),
                            np.array(self._row_cols, dtype=np.int64),
                            np.array(self._row_vals, dtype=np.float64),
                            np.array(self._row_lo, dtype=np.float64),
                            np.array(self._row_hi, dtype=np.float64), name="stl")
        self._row_cols, self._row_vals, self._row_size = [], [], []
        self._row_lo, self._row_hi = [], []

    # ------------------------------------------------------------------ one-sided min / max
    def min_below(self, terms: Sequence[Lin | float]) -> Lin | float:
        """A term L ≤ min(terms), attainable with equality (LP rows only)."""
        finite = [t for t in terms if not (isinstance(t, float) and t == INF)]
        if any(isinstance(t, float) for t in finite):
            return -INF
        if not finite:
            return INF
        if len(finite) == 1:
            return finite[0]
        lo = min(a.lo for a in finite)
        flat = self._flatten(finite)
        hi = max(lo, min(min(a.hi for a in finite), self._pair_hi(flat)))
        t = self.var(lo, hi, name="min")
        if len(flat) <= _FLAT:
            self._operands[t.cols[0]] = flat
        for a in finite:
            self.le(t, a)
        return t

    def _flatten(self, terms: list[Lin]) -> list[Lin]:
        """The operands of nested mins (a min variable stands for the terms it is below),
        up to _FLAT of them: the sides of one box meet in one list whatever the nesting."""
        out: list[Lin] = []
        for a in terms:
            inner = self._operands.get(a.cols[0]) if (
                len(a.cols) == 1 and a.vals[0] == 1.0 and a.const == 0.0) else None
            out.extend(inner if inner is not None else (a,))
        return out if len(out) <= _FLAT else list(terms)

    def _pair_hi(self, terms: Sequence[Lin], limit: int = 64) -> float:
        """An upper bound on min(terms) that termwise bounds miss: max over the variable
        box of (a + b)/2, for pairs sharing a variable, where it may cancel.

        The two sides of a box, x − 7 and 8 − x, have upper bounds 3 and 8 for x in
        [0, 10], but their minimum never exceeds (1)/2 = 0.5.  Every big-M and the
        robustness variable above such a min inherit the bound: with it HiGHS proves a
        reach-a-box optimum at once instead of branching until the relaxation, stuck at
        the termwise bound, closes (benchmarks/synthesis.py: 34 s → 0.1 s for the single
        integrator at T = 50).  Valid (min ≤ mean ≤ its maximum; a min variable is below
        each of its flattened operands in every feasible point), so nothing is cut off.
        """
        cols = [c for a in terms for c in a.cols]
        if len(set(cols)) == len(cols):        # no shared variable: nothing can cancel
            return INF
        seen: dict[int, list[int]] = {}
        pairs: set[tuple[int, int]] = set()
        for i, a in enumerate(terms):
            for c in a.cols:
                for j in seen.get(c, ()):
                    if len(pairs) < limit:
                        pairs.add((j, i))
                seen.setdefault(c, []).append(i)
        best = INF
        for i, j in pairs:
            a, b = terms[i], terms[j]
            coef: dict[int, float] = {}
            for c, v in zip(a.cols + b.cols, a.vals + b.vals):
                coef[c] = coef.get(c, 0.0) + v
            hi = a.const + b.const
            for c, v in coef.items():
                if v:
                    lo_c, hi_c = self._bounds.get(c, (-INF, INF))
                    hi += v * (hi_c if v > 0 else lo_c)
            best = min(best, 0.5 * hi)
        return best

    def max_below(self, terms: Sequence[Lin | float], key: tuple,
                  values: Callable | None = None) -> Lin | float:
        """A term L ≤ max(terms), attainable: t ≤ a_k + M_k(1 − z_k), Σ z_k = 1.

        The lower bound of t is min_k lo(a_k), so that fixing any one z_k (a
        landmark) keeps the rows feasible.
        """
        keep = [k for k, t in enumerate(terms) if not (isinstance(t, float) and t == -INF)]
        if any(isinstance(terms[k], float) for k in keep):
            return INF
        if not keep:
            return -INF
        if len(keep) == 1:
            return terms[keep[0]]
        finite = [terms[k] for k in keep]
        for a in finite:      # an option that no other can exceed is the max: no binary
            if all(a.lo >= b.hi for b in finite if b is not a):
                self.collapsed += 1
                return a
        t = self.var(min(a.lo for a in finite), max(a.hi for a in finite), name="max")
        if len(finite) == 2:  # z picks the first option, 1 − z the second
            z = self.binaries(1, "choice")
            self.le_unless(t, finite[0], int(z[0]))
            self.le_unless(t, finite[1], int(z[0]), when=False)
        else:
            z = self.binaries(len(finite), "choice")
            for a, zk in zip(finite, z):
                self.le_unless(t, a, int(zk))
            self.row(Lin(tuple(int(j) for j in z), (1.0,) * len(z), 0.0, 0, len(z)), 1.0, 1.0)
        self.groups.append(Group(key, z, tuple(keep), values))
        return t

    def bound(self, e: ir.Expr, k: int, sense: Sense) -> Lin:
        """A Lin L with L ≤ e (LOWER) or L ≥ e (UPPER) at sample k, attainable.

        An affine e over state signals only (most predicates) lowers to the same
        coefficients at every sample, on that sample's state variables; it is lowered
        once and then instantiated per sample (memoized by e's identity and sense: the
        encoder passes one expression object per predicate, kept alive here).
        """
        key = (id(e), sense)        # by identity: hashing an IR tree walks all of it
        affine = self._affine.get(key, _UNSEEN)
        if affine is _UNSEEN:
            return self._lower_first(e, k, sense, key)
        if affine is None:
            return _bound(e, self, k, sense)
        names, vals, const, lo, hi = affine
        columns = self._columns
        return Lin(tuple([columns[s][k] for s in names]), vals, const, lo, hi)

    def at_least(self, e: ir.Expr, samples: np.ndarray, lo: float) -> bool:
        """e ≥ lo at each of ``samples``: one block of rows when e is affine over state
        signals (:meth:`bound`'s template), else a row per sample.  False when some
        sample's e reads no variable and is below lo (the rows cannot all hold)."""
        first = self.bound(e, int(samples[0]), Sense.LOWER)
        template = self._affine.get((id(e), Sense.LOWER))
        if template is None:
            ok = True
            for k in samples.tolist():
                lin = first if k == samples[0] else self.bound(e, k, Sense.LOWER)
                if lin.cols:
                    self.row(lin, lo, INF)
                else:
                    ok = ok and lin.const >= lo
            return ok
        names, vals, const, lo_e, _ = template
        if lo_e >= lo or not any(vals):        # implied by the bounds (or no variable)
            return lo_e >= lo or const >= lo
        k, width = samples.size, len(names)
        if width == 1:                         # c·x ≥ lo − const: a bound on x
            idx = self.states[names[0]][samples]
            lb, ub = self.model.bounds()
            limit = (lo - const) / vals[0]
            if vals[0] > 0:
                self.model.set_bounds(idx, lb=np.maximum(lb[idx], limit))
            else:
                self.model.set_bounds(idx, ub=np.minimum(ub[idx], limit))
            return True
        cols = np.stack([self.states[s][samples] for s in names], axis=1)
        self.model.add_rows(np.repeat(np.arange(k), width), cols.ravel(), np.tile(vals, k),
                            np.full(k, lo - const), INF, name="atom")
        return True

    def _lower_first(self, e: ir.Expr, k: int, sense: Sense, key: tuple) -> Lin:
        """Lower e at k and keep it as a template when it added nothing to the model and
        reads only sample k's state variables (no fixed column, whose values vary)."""
        before = (self.model.num_vars, len(self._row_size), len(self.groups))
        lin = _bound(e, self, k, sense)
        owner = {int(idx[k]): name for name, idx in self.states.items()}
        plain = before == (self.model.num_vars, len(self._row_size), len(self.groups)) and \
            all(c in owner for c in lin.cols) and not (signals_of(e) & self.fixed.keys())
        self._affine[key] = (tuple(owner[c] for c in lin.cols), lin.vals, lin.const, lin.lo,
                             lin.hi) if plain else None
        self._affine_keep.append(e)             # its id stays its own
        return lin

    def value_at(self, e: ir.Expr, k: int) -> float | None:
        """e at sample k when it reads no state variable (constants, fixed signals).

        NaN there makes the predicate NaN at k whatever the states (every linear
        operator propagates it): the NaN rule's error (:mod:`tbtc.eval.nan`)."""
        if not _reads_states(e, self):
            cols = {name: col[k:k + 1] for name, col in self.fixed.items()}
            v = float(eval_expr(e, cols, 1)[0])
            if math.isnan(v):
                pred = self.predicate.arg if isinstance(self.predicate, ir.Not) \
                    else self.predicate
                if isinstance(pred, (ir.Compare, ir.BoolVar)):
                    raise nan_error(pred, k)
                raise EncodingError(f"sample {k}: the expression is NaN", e.span)
            return v
        return None

    def nonlinear(self, e: ir.Expr) -> EncodingError:
        pred = self.predicate
        where = pred.span if pred is not None and pred.span is not None else e.span
        what = f"`{e.func.fname}(...)`" if isinstance(e, ir.Call) else \
            f"`{e.op.value}`" if isinstance(e, ir.BinOp) else "an expression"
        return EncodingError(
            f"predicate is not linear in the signals: {what} over signals cannot be encoded "
            "as a MILP", where,
            "use affine expressions, abs, min, max, or hypot(a, b) / sqrt(a^2 + b^2) "
            "(a polygon); products and functions of signals are not linear")


def _reads_states(e: ir.Expr, b: Builder) -> bool:
    match e:
        case ir.Var(name=name):
            return name not in b.fixed
        case ir.Num():
            return False
        case ir.Neg(arg=a):
            return _reads_states(a, b)
        case ir.BinOp(left=l, right=r):
            return _reads_states(l, b) or _reads_states(r, b)
        case ir.Call(args=args):
            return any(_reads_states(a, b) for a in args)
    raise TypeError(f"not an expression node: {type(e).__name__}")


# --------------------------------------------------------------------- expressions
@functools.singledispatch
def _bound(e: ir.Expr, b: Builder, k: int, sense: Sense) -> Lin:
    raise TypeError(f"not an expression node: {type(e).__name__}")


@_bound.register
def _(e: ir.Num, b: Builder, k: int, sense: Sense) -> Lin:
    return Lin.constant(e.value)


@_bound.register
def _(e: ir.Var, b: Builder, k: int, sense: Sense) -> Lin:
    if e.name in b.fixed:
        return Lin.constant(b.fixed[e.name][k])
    decl = b.decls.get(e.name)
    if decl is None or decl.bounds is None:
        pred = b.predicate
        where = pred.span if pred is not None and pred.span is not None else e.span
        raise EncodingError(
            f"signal {e.name!r} has no bounds, but the MILP encoding of a predicate over it "
            "needs them (big-M)", where,
            f"declare them, e.g. `signal {e.name} : real in [lo, hi]`")
    j = int(b.states[e.name][k])
    lo, hi = decl.bounds
    return Lin((j,), (1.0,), 0.0, lo, hi)


@_bound.register
def _(e: ir.Neg, b: Builder, k: int, sense: Sense) -> Lin:
    return _bound(e.arg, b, k, sense.flip).scale(-1.0)


@_bound.register
def _(e: ir.BinOp, b: Builder, k: int, sense: Sense) -> Lin:
    const = b.value_at(e, k)
    if const is not None:
        return Lin.constant(const)
    match e.op:
        case ir.ArithOp.ADD:
            return _bound(e.left, b, k, sense) + _bound(e.right, b, k, sense)
        case ir.ArithOp.SUB:
            return _bound(e.left, b, k, sense) + _bound(e.right, b, k, sense.flip).scale(-1.0)
        case ir.ArithOp.MUL:
            for c_expr, other in ((e.left, e.right), (e.right, e.left)):
                c = b.value_at(c_expr, k)
                if c is not None:
                    return _scaled(other, c, b, k, sense)
        case ir.ArithOp.DIV:
            c = b.value_at(e.right, k)
            if c is not None and c != 0:
                return _scaled(e.left, 1.0 / c, b, k, sense)
    raise b.nonlinear(e)


def _scaled(e: ir.Expr, c: float, b: Builder, k: int, sense: Sense) -> Lin:
    return _bound(e, b, k, sense if c >= 0 else sense.flip).scale(c)


def _expr_values(exprs: Sequence[ir.Expr], k: int, sign: float = 1.0):
    def values(columns: Mapping[str, np.ndarray]) -> np.ndarray:
        cols = {name: np.asarray(col)[k:k + 1] for name, col in columns.items()}
        return np.array([sign * float(eval_expr(a, cols, 1)[0]) for a in exprs])
    return values


def _max_above(terms: Sequence[Lin], b: Builder) -> Lin:
    if len(terms) == 1:
        return terms[0]
    t = b.var(max(a.lo for a in terms), max(a.hi for a in terms), name="max")
    for a in terms:
        b.le(a, t)
    return t


@_bound.register
def _(e: ir.Call, b: Builder, k: int, sense: Sense) -> Lin:
    const = b.value_at(e, k)
    if const is not None:
        return Lin.constant(const)
    match e.func:
        case ir.Func.ABS:
            return _bound(ir.Call(ir.Func.MAX, (e.args[0], ir.Neg(e.args[0])), e.span),
                          b, k, sense)
        case ir.Func.MAX if sense is Sense.UPPER:
            return _max_above([_bound(a, b, k, sense) for a in e.args], b)
        case ir.Func.MAX:
            terms = [_bound(a, b, k, sense) for a in e.args]
            return b.max_below(terms, ("max", id(e), k), _expr_values(e.args, k))
        case ir.Func.MIN:   # min(a) = −max(−a)
            neg = ir.Call(ir.Func.MAX, tuple(ir.Neg(a) for a in e.args), e.span)
            return _bound(neg, b, k, sense.flip).scale(-1.0)
        case ir.Func.DEG | ir.Func.RAD:
            c = 180.0 / math.pi if e.func is ir.Func.DEG else math.pi / 180.0
            return _scaled(e.args[0], c, b, k, sense)
        case ir.Func.HYPOT:
            return _norm(e, list(e.args), b, k, sense)
        case ir.Func.SQRT:
            parts = _squares(e.args[0])
            if parts is not None:
                return _norm(e, parts, b, k, sense)
    raise b.nonlinear(e)


def _squares(e: ir.Expr) -> list[ir.Expr] | None:
    """[a, b, ...] when e is a^2 + b^2 + ... (a*a also counts), else None."""
    match e:
        case ir.BinOp(op=ir.ArithOp.ADD, left=l, right=r):
            left, right = _squares(l), _squares(r)
            return None if left is None or right is None else left + right
        case ir.BinOp(op=ir.ArithOp.POW, left=a, right=ir.Num(value=2.0)):
            return [a]
        case ir.BinOp(op=ir.ArithOp.MUL, left=a, right=c) if a == c:
            return [a]
    return None


def _norm(e: ir.Expr, parts: list[ir.Expr], b: Builder, k: int, sense: Sense) -> Lin:
    """‖(a, b)‖ by K-gons: inscribed from above (LP), circumscribed from below (binaries)."""
    if len(parts) == 1:
        return _bound(ir.Call(ir.Func.ABS, (parts[0],), e.span), b, k, sense)
    if len(parts) != 2:
        raise b.nonlinear(e)
    K = b.sides
    angles = 2.0 * math.pi * np.arange(K) / K
    normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    # ⟨v, n⟩ = cos θ·a + sin θ·b: each component bounded from whichever side its sign needs
    sides = []
    for c, s in normals:
        side = _scaled(parts[0], float(c), b, k, sense) + _scaled(parts[1], float(s), b, k, sense)
        sides.append(side)
    if sense is Sense.UPPER:
        inv = 1.0 / math.cos(math.pi / K)
        scaled = [side.scale(inv) for side in sides]
        t = b.var(0.0, max(max(s.hi for s in scaled), 0.0), name="norm")
        for side in scaled:
            b.le(side, t)
        return t

    components = _expr_values(parts, k)

    def values(columns: Mapping[str, np.ndarray]) -> np.ndarray:
        return normals @ components(columns)

    return b.max_below(sides, ("norm", id(e), k), values)  # type: ignore[return-value]
