"""Vectorized STL robustness: whole robustness signals and truncated evaluation.

The engine evaluates a formula on a *grid*: a 2-D array whose column c is the
trace truncated at an end ``e_c`` (σ_0 … σ_{e_c}) and whose rows are
consecutive positions; entry ``[r, c]`` is ρ(φ, σ[p : e_c + 1]) with p the row's
position.  Operators act along axis 0 only, looking forward, so one code path
gives

* the robustness signal ``r[i] = ρ(φ, σ[i:])`` (one column, end n − 1),
* the suffix family of a segment end u (one column, end u),
* the *band* ρ(φ, σ^{[s, e]}) for e − s < H (skewed layout: column e holds
  positions e − H + 1 … e), which is all a formula of horizon H needs beyond
  its robustness signal: ρ(φ, σ^{[l,u]}) = r[l] whenever u − l ≥ H,
* and the full table ρ(φ, σ^{[l,u]}) in blocks of ends (aligned layout).

Past the end of its column a row holds ρ(φ, ε) (:func:`empty_robustness`), as
LANGUAGE.md §6 says: a position past the end is the empty suffix.

Cost per operator on an R × C grid (O(R·C) each, vectorized, no sample loop):
predicates and boolean connectives elementwise; X a shift; F/G[a,b] a
van Herk/Gil-Werman sliding max/min; unbounded F/G a reversed running
max/min; U[a,b] = min(G[0,a−1] φ, (φ U[0,b−a] ψ) shifted by a) with the
bounded until by binary doubling of (until-within-L, min-within-L) pairs,
O(R·C·log b); unbounded U the backward recurrence
U[i] = max(ψ[i], min(φ[i], U[i+1])) as a work-efficient scan.
"""
from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np

from tbtc import ir
from tbtc.dag import shared
from tbtc.deep import deep_if
from tbtc.errors import TbtCheckError, TraceError
from tbtc.eval.expr import atom_values
from tbtc.eval.nan import check_vectors, predicates
from tbtc.eval.past_windows import past_window, previous, since
from tbtc.eval.windows import reverse_clamp_scan, shift, sliding
from tbtc.limits import too_large
from tbtc.semantics import (FORMULAS, empty_robustness, has_past, horizon, past_reach,
                            read_reach, tree_children)

__all__ = [
    "Signals", "Grid", "empty_robustness", "horizon", "grid_robustness",
    "robustness_signal", "truncated_robustness", "prefix_robustness",
    "suffix_robustness", "robustness_table", "position_signal", "position_robustness",
]

INF = np.inf
_BLOCK = 1 << 22          # entries per grid block


class Signals:
    """A trace prepared for evaluation: float64 columns, a length, cached atom vectors."""

    def __init__(self, columns: Mapping[str, np.ndarray], length: int) -> None:
        self.columns = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
        self.n = int(length)
        self._atoms: dict[ir.Formula, np.ndarray] = {}
        self._signals: dict[ir.Formula, np.ndarray] = {}
        self._checked: dict[int, ir.Formula | ir.Tree] = {}     # by id, the nodes kept
        self.memo: dict[tuple, tuple] = {}   # small tree results (tbtc.eval.tree), node kept

    def _values(self, phi: ir.BoolVar | ir.Compare) -> np.ndarray:
        try:
            return atom_values(phi, self.columns, self.n)
        except KeyError as missing:
            raise TraceError(f"no column for signal {missing.args[0]!r}; the trace has: "
                             f"{', '.join(sorted(self.columns)) or 'no columns'}",
                             column=missing.args[0]) from None

    def atom(self, phi: ir.BoolVar | ir.Compare) -> np.ndarray:
        """The atom's robustness at every sample (a predicate on the suffix from there);
        NaN at a sample is an :class:`~tbtc.errors.EvaluationError` (:mod:`tbtc.eval.nan`)."""
        vec = self._atoms.get(phi)
        if vec is None:
            vec = self._values(phi)
            check_vectors([(phi, vec)])
            self._atoms[phi] = vec
        return vec

    def check(self, node: ir.Formula | ir.Tree) -> None:
        """The NaN rule for every predicate of ``node`` on the whole trace: the earliest
        NaN sample, the first predicate there (:mod:`tbtc.eval.nan`), before evaluating."""
        if id(node) in self._checked:
            return
        pending = [(a, self._values(a)) for a in predicates(node) if a not in self._atoms]
        check_vectors(pending)
        self._atoms.update(pending)
        self._checked[id(node)] = node
        stack = [node] if isinstance(node, ir.TREE_TYPES) else []
        while stack:                     # its leaves' formulas are checked with it: the
            t = stack.pop()              # leaf evaluators ask again (a walk of the formula)
            if isinstance(t, ir.Leaf):
                self._checked[id(t.formula)] = t.formula
            else:
                stack.extend(c for c in tree_children(t) if id(c) not in self._checked)
                self._checked[id(t)] = t

    def window(self, lo: int, hi: int) -> "Signals":
        """Samples lo … hi − 1 as a trace of their own: segments inside it read only those
        samples (LANGUAGE.md §6), and atoms are per sample, so theirs are sliced."""
        sub = Signals({k: v[lo:hi] for k, v in self.columns.items()}, hi - lo)
        sub._atoms = {phi: vec[lo:hi] for phi, vec in self._atoms.items()}
        return sub

    def signal(self, phi: ir.Formula) -> np.ndarray:
        """r[i] = ρ(φ, σ[i:]) for i ∈ [0, n−1], cached."""
        vec = self._signals.get(phi)
        if vec is None:
            if not self.n:
                vec = np.empty(0)
            elif has_past(phi):        # every suffix is a trace of its own
                vec = based_robustness(phi, self, np.arange(self.n),
                                       np.full(self.n, self.n - 1))
            else:
                vec = grid_robustness(phi, Grid.aligned(self, 0, np.array([self.n - 1])))[:, 0]
            self._signals[phi] = vec
        return vec


class Grid:
    """Positions of a batch of truncated traces (see the module docstring).

    ``aligned(sig, first, ends)``: rows are positions first … max(ends) for every
    column; rows past a column's end are masked.  ``skewed(sig, ends, rows)``:
    column c holds positions ends[c] − rows + 1 … ends[c] (rows before 0 hold
    garbage that only rows before 0 can see, since operators look forward).
    """

    def __init__(self, sig: Signals, pos: np.ndarray, past: np.ndarray | None,
                 ends: np.ndarray, based: bool = False) -> None:
        self.sig, self.pos, self.past, self.ends = sig, pos, past, ends
        self.shape = pos.shape
        # rows are positions of one trace per column, which starts at row 0 and ends at least
        # past_reach + 1 rows before the last: past operators may run, and what lies past
        # the last row equals it (LANGUAGE.md §11)
        self.based = based
        self.shared: frozenset[int] = frozenset()
        self.memo: dict[int, np.ndarray] = {}
        self._index: np.ndarray | None = None

    @classmethod
    def aligned(cls, sig: Signals, first: int, ends: np.ndarray) -> "Grid":
        ends = np.asarray(ends, dtype=np.int64)
        pos = np.arange(first, int(ends.max()) + 1)[:, None]
        past = pos > ends[None, :]
        pos = np.broadcast_to(pos, past.shape)
        return cls(sig, pos, past if past.any() else None, ends)

    @classmethod
    def skewed(cls, sig: Signals, ends: np.ndarray, rows: int) -> "Grid":
        ends = np.asarray(ends, dtype=np.int64)
        pos = ends[None, :] - rows + 1 + np.arange(rows)[:, None]
        return cls(sig, pos, None, ends)

    @classmethod
    def based(cls, sig: Signals, bases: np.ndarray, ends: np.ndarray, rows: int) -> "Grid":
        """Column c is the trace σ^{[bases[c], ends[c]]} at its positions 0 … rows − 1."""
        pos = bases[None, :] + np.arange(rows)[:, None]
        return cls(sig, pos, pos > ends[None, :], ends, based=True)

    def fill(self, phi: ir.Formula, x: np.ndarray) -> float | np.ndarray:
        """What φ holds past the last row: ρ(φ, ε), or in a based grid the last row."""
        return x[-1] if self.based else empty_robustness(phi)

    def atom(self, phi: ir.BoolVar | ir.Compare) -> np.ndarray:
        vec = self.sig.atom(phi)
        if self._index is None:          # the same samples for every atom (a 10^5-atom
            self._index = np.clip(self.pos, 0, max(self.sig.n - 1, 0))   # chain: once)
        out = vec[self._index]
        if self.past is not None:
            out[self.past] = -INF
        return out

    def masked(self, x: np.ndarray, value: float) -> np.ndarray:
        """x with the rows past each column's end set to ``value``."""
        if self.past is None:
            return x
        return np.where(self.past, value, x)


# --------------------------------------------------------------------- the grid engine
def grid_robustness(phi: ir.Formula, grid: Grid) -> np.ndarray:
    """ρ(φ, σ[p : e_c + 1]) for every grid row p and column c (see :class:`Grid`).

    A subformula with several parents (a macro used twice) is evaluated once per
    call: its array is kept until the call ends (:func:`tbtc.dag.shared`).  A formula
    with past operators reads each entry as a trace of its own (:func:`based_robustness`)."""
    if has_past(phi) and not grid.based:
        return based_robustness(phi, grid.sig, np.asarray(grid.pos).ravel(),
                                np.broadcast_to(grid.ends, grid.shape).ravel()
                                ).reshape(grid.shape)
    grid.shared, grid.memo = shared(phi), {}
    with np.errstate(all="ignore"):
        return deep_if(phi.depth, _sub, phi, grid)


def _sub(phi: ir.Formula, grid: Grid) -> np.ndarray:
    if id(phi) not in grid.shared:
        return _g(phi, grid)
    out = grid.memo.get(id(phi))
    if out is None:
        out = grid.memo[id(phi)] = _g(phi, grid)
    return out


@functools.singledispatch
def _g(phi: ir.Formula, grid: Grid) -> np.ndarray:
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@_g.register
def _(phi: ir.BoolConst, grid: Grid) -> np.ndarray:
    return np.full(grid.shape, INF if phi.value else -INF)


@_g.register(ir.BoolVar)
@_g.register(ir.Compare)
def _(phi, grid: Grid) -> np.ndarray:
    return grid.atom(phi)


@_g.register
def _(phi: ir.Not, grid: Grid) -> np.ndarray:
    return -_sub(phi.arg, grid)


@_g.register
def _(phi: ir.And, grid: Grid) -> np.ndarray:
    return np.minimum(_sub(phi.left, grid), _sub(phi.right, grid))


@_g.register
def _(phi: ir.Or, grid: Grid) -> np.ndarray:
    return np.maximum(_sub(phi.left, grid), _sub(phi.right, grid))


@_g.register
def _(phi: ir.Implies, grid: Grid) -> np.ndarray:
    return np.maximum(-_sub(phi.left, grid), _sub(phi.right, grid))


@_g.register
def _(phi: ir.Iff, grid: Grid) -> np.ndarray:
    a, b = _sub(phi.left, grid), _sub(phi.right, grid)
    return np.minimum(np.maximum(-a, b), np.maximum(-b, a))


@_g.register
def _(phi: ir.Next, grid: Grid) -> np.ndarray:
    x = _sub(phi.arg, grid)
    return shift(x, 1, grid.fill(phi.arg, x))


@_g.register(ir.Eventually)
@_g.register(ir.Always)
def _(phi, grid: Grid) -> np.ndarray:
    is_f = isinstance(phi, ir.Eventually)
    op = np.maximum if is_f else np.minimum
    x = _sub(phi.arg, grid)
    if phi.hi is not None:
        return sliding(x, phi.lo, phi.hi, grid.fill(phi.arg, x), op)
    neutral = -INF if is_f else INF          # i ranges over the trace only
    x = grid.masked(x, neutral)
    acc = np.flip(op.accumulate(np.flip(x, 0), axis=0), 0)
    return shift(acc, phi.lo, neutral)


@_g.register
def _(phi: ir.Until, grid: Grid) -> np.ndarray:
    left, right = _sub(phi.left, grid), _sub(phi.right, grid)
    if phi.hi is None:
        right = grid.masked(right, -INF)
    return _until(left, right, phi.lo, phi.hi, grid.fill(phi.left, left),
                  grid.fill(phi.right, right))


def _until(left: np.ndarray, right: np.ndarray, a: int, b: int | None,
           e_left: float | np.ndarray, e_right: float | np.ndarray) -> np.ndarray:
    """φ U[a,b] ψ on rows, ``e_left``/``e_right`` the operands past the last row (an
    unbounded until reads ψ only where it is not masked to −∞)."""
    R = left.shape[0]
    if b is None:
        inner = reverse_clamp_scan(right, left)          # φ U[0,∞) ψ
        inner = shift(inner, a, -INF)
    else:
        w = min(b - a, R)
        a = min(a, R + 1)
        inner = shift(_until_window(left, right, w + 1, e_left, e_right), a, e_right)
    if a == 0:
        return inner
    return np.minimum(sliding(left, 0, a - 1, e_left, np.minimum), inner)


# --------------------------------------------------------------------- past operators
@_g.register
def _(phi: ir.Release, grid: Grid) -> np.ndarray:
    # no rule of its own: its definition (tbtc.semantics), not (not φ U not ψ), whose φ and ψ
    # are the node's own (a shared operand keeps its memo); tbtc.passes.core does the same
    return _g(FORMULAS[ir.Release].definition(phi), grid)


@_g.register
def _(phi: ir.Previous, grid: Grid) -> np.ndarray:
    return previous(_sub(phi.arg, grid))


@_g.register(ir.Once)
@_g.register(ir.Historically)
def _(phi, grid: Grid) -> np.ndarray:
    op = np.maximum if isinstance(phi, ir.Once) else np.minimum
    return past_window(_sub(phi.arg, grid), phi.lo, phi.hi, op)


@_g.register
def _(phi: ir.Since, grid: Grid) -> np.ndarray:
    return since(_sub(phi.left, grid), _sub(phi.right, grid), phi.lo, phi.hi, _until)


MAX_PADDING = 1_000_000
"""Rows past a trace's end that a grid may hold beyond the trace's own length."""


def _padding(phi: ir.Formula, n: int) -> int:
    """Rows a grid of an n-sample trace needs past its end (see ``read_reach``), or "spec
    too large" when a past window of a huge bound sits under a future one as huge."""
    pad = min(past_reach(phi), read_reach(phi))
    if pad > max(n, MAX_PADDING):
        raise TbtCheckError([too_large(
            f"its past operators look {pad:,} positions back, from positions as far past the "
            f"end of the trace as its future windows read", max(n, MAX_PADDING), phi.span,
            "bound the past operators (Y, O, H, S) or the future windows around them by the "
            "trace's length, or leave their intervals out")])
    return pad


def based_robustness(phi: ir.Formula, sig: Signals, bases: np.ndarray,
                     ends: np.ndarray) -> np.ndarray:
    """v[c] = ρ(φ, σ^{[bases[c], ends[c]]}) (ρ(φ, ε) where the segment is empty or starts
    before 0), position-wise from each segment's own first position.

    φ reads no position past its horizon H, so an end later than base + H reads as
    base + H; each column then gets past_reach(φ) + 1 rows past its end.  O(C·(H + P))
    for C segments, in blocks of columns.
    """
    bases = np.asarray(bases, dtype=np.int64)
    ends = np.asarray(ends, dtype=np.int64)
    out = np.full(bases.shape, float(empty_robustness(phi)))
    live = np.nonzero((bases >= 0) & (bases <= ends))[0]
    if not len(live):
        return out
    b, e = bases[live], ends[live]
    h = horizon(phi)
    if h != INF:
        e = np.minimum(e, b + int(h))
    span = int((e - b).max())
    rows = span + 2 + _padding(phi, span + 1)
    step = max(1, _BLOCK // rows)
    with np.errstate(all="ignore"):
        for k in range(0, len(live), step):
            grid = Grid.based(sig, b[k:k + step], e[k:k + step], rows)
            grid.shared, grid.memo = shared(phi), {}
            out[live[k:k + step]] = deep_if(phi.depth, _sub, phi, grid)[0]
    return out


def _until_window(left: np.ndarray, right: np.ndarray, length: int,
                  e_left: float, e_right: float) -> np.ndarray:
    """φ U[0, length−1] ψ by doubling.

    With U_L[p] = max_{k<L} min(ψ[p+k], min φ[p..p+k−1]) and P_L[p] = min φ[p..p+L−1]:
    U_{L+M}[p] = max(U_L[p], min(P_L[p], U_M[p+L])), P_{L+M}[p] = min(P_L[p], P_M[p+L]).
    """
    u_pow, p_pow, size = right, left, 1
    acc_u: np.ndarray | None = None
    acc_p: np.ndarray | None = None
    acc_len = 0
    remaining = length
    while True:
        if remaining & 1:
            if acc_u is None:
                acc_u, acc_p = u_pow, p_pow
            else:
                acc_u = np.maximum(acc_u, np.minimum(acc_p, shift(u_pow, acc_len, e_right)))
                acc_p = np.minimum(acc_p, shift(p_pow, acc_len, e_left))
            acc_len += size
        remaining >>= 1
        if not remaining:
            return acc_u
        u_pow = np.maximum(u_pow, np.minimum(p_pow, shift(u_pow, size, e_right)))
        p_pow = np.minimum(p_pow, shift(p_pow, size, e_left))
        size *= 2


# --------------------------------------------------------------------- public families
def _signals(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
             length: int | None) -> Signals:
    """The prepared trace, with φ's predicates checked on it (:meth:`Signals.check`)."""
    if isinstance(columns, Signals):
        sig = columns
    else:
        if length is None:
            length = len(next(iter(columns.values()))) if columns else 0
        sig = Signals(columns, length)
    sig.check(phi)
    return sig


def robustness_signal(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                      length: int | None = None) -> np.ndarray:
    """r[i] = ρ(φ, σ[i:]) for i ∈ [0, n−1].

    >>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    >>> robustness_signal(ir.Eventually(0, 1, p), {"x": np.array([-1.0, 2.0, -3.0])}).tolist()
    [2.0, 2.0, -3.0]
    """
    return _signals(phi, columns, length).signal(phi).copy()


def truncated_robustness(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                         lower: int, upper: int, length: int | None = None) -> float:
    """ρ(φ, σ^{[lower, upper]}) (the empty trace when lower > upper)."""
    sig = _signals(phi, columns, length)
    if lower > upper:
        return float(empty_robustness(phi))
    if has_past(phi):
        return float(based_robustness(phi, sig, np.array([lower]), np.array([upper]))[0])
    if upper == sig.n - 1:      # the whole suffix: the (cached) robustness signal, O(1) per call
        return float(sig.signal(phi)[lower])
    return float(grid_robustness(phi, Grid.aligned(sig, lower, np.array([upper])))[0, 0])


def suffix_robustness(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                      upper: int, length: int | None = None) -> np.ndarray:
    """v[l] = ρ(φ, σ^{[l, upper]}) for l ∈ [0, upper]: the signal of the trace cut at upper."""
    sig = _signals(phi, columns, length)
    return grid_robustness(phi, Grid.aligned(sig, 0, np.array([upper])))[:, 0]


def prefix_robustness(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                      lower: int, length: int | None = None) -> np.ndarray:
    """v[k] = ρ(φ, σ^{[lower, lower + k]}) for k ∈ [0, n − 1 − lower].

    Ends at least H past ``lower`` take the robustness signal's value at lower;
    only the first H ends are evaluated truncated (all of them, in blocks, when φ
    is unbounded).
    """
    sig = _signals(phi, columns, length)
    n = sig.n
    h = horizon(phi)
    last = n - 1 if h == INF else min(n - 1, lower + h - 1)
    out = np.full(n - lower, sig.signal(phi)[lower] if lower < n else -INF)
    for e0, e1 in _blocks(lower, last + 1, max(1, _BLOCK // max(1, last + 1 - lower))):
        g = grid_robustness(phi, Grid.aligned(sig, lower, np.arange(e0, e1)))
        out[e0 - lower:e1 - lower] = g[0]
    return out


def robustness_table(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                     length: int | None = None) -> np.ndarray:
    """T[l, u] = ρ(φ, σ^{[l,u]}) for all l, u ∈ [0, n−1] (ρ(φ, ε) where l > u). O(n²) memory."""
    sig = _signals(phi, columns, length)
    n = sig.n
    table = np.full((n, n), empty_robustness(phi))
    for e0, e1 in _blocks(0, n, max(1, _BLOCK // max(n, 1))):
        g = grid_robustness(phi, Grid.aligned(sig, 0, np.arange(e0, e1)))
        past = np.arange(g.shape[0])[:, None] > np.arange(e0, e1)[None, :]
        table[: e1, e0:e1] = np.where(past, empty_robustness(phi), g)
    return table


def _blocks(start: int, stop: int, size: int):
    for b in range(start, stop, size):
        yield b, min(stop, b + size)


def position_signal(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                    length: int | None = None) -> np.ndarray:
    """v[i] = ρ(φ, σ, i) for i ∈ [0, n−1]: φ at every position of the whole trace
    (LANGUAGE.md §11), past operators looking back to position 0.  Without past operators
    it is :func:`robustness_signal`.  O(n) per operator.

    >>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    >>> position_signal(ir.Once(0, 1, p), {"x": np.array([-1.0, 2.0, -3.0])}).tolist()
    [-1.0, 2.0, 2.0]
    """
    sig = _signals(phi, columns, length)
    if not sig.n or not has_past(phi):
        return sig.signal(phi).copy()
    grid = Grid.based(sig, np.array([0]), np.array([sig.n - 1]), sig.n + 1 + _padding(phi, sig.n))
    grid.shared, grid.memo = shared(phi), {}
    with np.errstate(all="ignore"):
        return deep_if(phi.depth, _sub, phi, grid)[: sig.n, 0].copy()


def position_robustness(phi: ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                        base: int, upper: int, position: int,
                        length: int | None = None) -> float:
    """ρ(φ, σ^{[base, upper]}, position − base): φ at one position (≥ base, possibly past
    upper) of the trace σ_base … σ_upper (LANGUAGE.md §11)."""
    sig = _signals(phi, columns, length)
    if not has_past(phi):
        return truncated_robustness(phi, sig, position, upper)
    if base > upper:
        base, upper, position = 0, -1, position - base
    rows = max(position - base + 1, upper - base + 2 + _padding(phi, upper - base + 1))
    grid = Grid.based(sig, np.array([base]), np.array([upper]), rows)
    grid.shared, grid.memo = shared(phi), {}
    with np.errstate(all="ignore"):
        return float(deep_if(phi.depth, _sub, phi, grid)[position - base, 0])
