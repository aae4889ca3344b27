"""STL formulas as one-sided MILP terms: L(φ, p, e) ≤ ρ(φ, σ^{[p, e]}), attainable.

For each subformula φ (in NNF, :func:`tbtc.passes.nnf`), position p and
sub-trace end e (LANGUAGE.md §6; Raman et al., CDC 2014)::

    atom                  the predicate's affine lowering at sample p (−∞ if p > e;
                          a negated atom is +∞ there)
    and, G[a,b]           t ≤ L_k for each operand / position     (no binaries)
    or, F[a,b]            t ≤ L_k + M_k(1 − z_k), Σ z_k = 1       (a binary per option;
                          one binary for two options)
    φ U[a,b] ψ            max over i of min(L(ψ, p+i), L(φ, p+j) for j < i)
    not (φ U ψ)           min over i of max(L(¬ψ, p+i), L(¬φ, p+j) for j < i)

Unbounded G and release use the recursions of the semantics instead, so the
terms of one end e are shared by every start p (the suffix family that a
seq's later children need)::

    G φ (s) = min(φ(s), G φ (s[1:]))                              (+∞ on ∅; LP rows)
    not (φ U ψ) (s) = min(¬ψ(s), max(¬φ(s), not (φ U ψ) (s[1:])))  (+∞ on ∅; one binary)
    G[a,∞) φ at p = G φ at p + a;  not (φ U[a,∞) ψ) likewise with max over ¬φ at p … p+a−1

and the prefix family (fixed p, growing e) of a G over a formula of horizon 0
extends G φ on [p, e−1] by φ(σ_e).  Unbounded F and U stay flat (one binary
per position, Σ z = 1): the recursion max(φ(s), F φ (s[1:])) has fewer
binaries but nests big-Ms, and its LP relaxation is much weaker (HiGHS on the
30-step gridworld repair: 2075 branch-and-bound nodes and 5.5 s, against 20
nodes and 1.7 s flat).

Windows are cut at e exactly as §6 says: bounded positions are
[a, min(b, max(a, m))] with m = e − p + 1, and a suffix past e is the empty
trace, whose value is static (±∞), so ±∞ never reaches a row.  Terms are
memoized by (φ, p, e), with e normalised to n − 1 when p + H(φ) ≤ e.
"""
from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.eval.stl import truncated_robustness
from tbtc.milp.deadline import TimeUp
from tbtc.milp.encode_expr import Builder, Lin, Sense
from tbtc.milp.encode_past import past_term
from tbtc.passes import negate, nnf, signals_of
from tbtc.semantics import has_past, horizon, predicate

__all__ = ["Encoder", "atom_rho", "operands", "FLAT_OR"]

INF = math.inf
FLAT_OR = 8
"""Operands from which an `or` chain is encoded as one k-way choice instead of nested pairs."""

# ρ(e1 ~ e2) as an IR expression, which the encoder lowers like any other (the rule:
# tbtc.semantics)
_PREDICATE: dict[ir.Cmp, Callable[[ir.Expr, ir.Expr], ir.Expr]] = {
    op: functools.partial(predicate, op, sub=lambda a, b: ir.BinOp(ir.ArithOp.SUB, a, b),
                          absolute=lambda d: ir.Call(ir.Func.ABS, (d,)), neg=ir.Neg)
    for op in ir.Cmp}


class Encoder(Builder):
    """A Builder that also encodes formulas: :meth:`term` (memoized per (φ, p, e))."""

    def __init__(self, *args, margin: float | None = None,
                 domain: Mapping[str, np.ndarray] | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.margin = margin
        self.domain = _in_bounds(domain, self.decls) if domain and margin is not None else None
        self._decided: dict[int, float | None] = {}
        self._rhos: dict[int, ir.Expr] = {}
        self._memo: dict[tuple[int, int, int], Lin | float] = {}
        self._keep: list[ir.Formula] = []
        self._horizon: dict[int, float] = {}
        self._negations: dict[tuple[int, int], tuple[ir.Formula, ir.Formula]] = {}
        self._canon: dict[int, ir.Formula] = {}
        self.requirements: list[tuple[Lin, int | None]] = []
        self.impossible = False
        # what each term is, for :meth:`active_atoms`: atoms by id of their Lin, min/max
        # variables by column, merged indicators by column, indicators forced to 0
        self.atoms: dict[int, tuple[ir.Expr, int]] = {}
        self.nodes: dict[int, tuple[str, tuple, tuple[int, ...]]] = {}
        self.merged: dict[int, tuple[int, ...]] = {}
        self.forbidden: list[int] = []
        self.choices: list[tuple[tuple[int, ...], int | None, int]] = []   # Σ z = y, ≥ M·y
        self.deadline: float | None = None    # ``time.perf_counter()``; polled in :meth:`term`
        self._polls = 0

    # the term structure below feeds :meth:`active_atoms` and its kin, which only a
    # satisfaction encoding (margin given) has; a robustness encoding skips recording it
    def min_below(self, terms: Sequence[Lin | float]) -> Lin | float:
        t = super().min_below(terms)
        if self.margin is not None and isinstance(t, Lin) and all(t is not a for a in terms):
            self.nodes[t.cols[0]] = ("min", tuple(terms), ())
        return t

    def max_below(self, terms: Sequence[Lin | float], key: tuple,
                  values: Callable | None = None) -> Lin | float:
        t = super().max_below(terms, key, values)
        if self.margin is not None and isinstance(t, Lin) and all(t is not a for a in terms):
            g = self.groups[-1]
            z = tuple(int(j) for j in g.binaries)
            self.nodes[t.cols[0]] = ("max", tuple(terms[k] for k in g.options), z)
            if len(z) > 1:
                self.choices.append((z, None, 0))
        return t

    def active_atoms(self, fix: Mapping[int, float]) -> dict[int, list[ir.Expr]] | None:
        """The atom instances that must hold (ρ ≥ δ) once the binaries are set to ``fix``.

        With every tree, formula and temporal choice fixed, a satisfaction encoding
        asks exactly this: each requirement whose indicator is 1 walks its min terms
        (all operands) and max terms (the chosen operand) down to atoms, each at one
        sample p; ρ(T) ≥ δ iff all of them hold, given that the fixed values meet the
        choice rows (Σ z = y, Σ z ≥ M·y) and forced-0 indicators, which is checked.
        Returns {p: [ρ expressions]}, or None when some choice on the way is not
        fixed, or a term is not an atom, min or max of this encoder (then the model
        must be solved).  Raises :class:`ValueError` when the fixing is infeasible.
        """
        walked = self._walk(fix, relaxed=False)
        return None if walked is None else walked[0]

    def active_requirements(self, fix: Mapping[int, float], relaxed: bool = False,
                            unknown: list[int] | None = None) -> list | None:
        """The requirements (their terms, in order) whose indicator is 1 under ``fix``.

        Checks the forced-0 indicators and the choice rows on the way (a
        :class:`ValueError` when the fixing breaks one).  A requirement whose
        indicator is still free stops the walk (None), or with ``relaxed`` is left
        out; the first free binary met is appended to ``unknown``.
        """
        value = _Indicators(self, fix)
        wait = _waiter([] if unknown is None else unknown, relaxed)
        if self.impossible:
            raise ValueError("the encoding is infeasible")
        for y in self.forbidden:
            v = value(y)
            if v is None:
                if not wait(value.free(y)):
                    return None
            elif v != 0.0:
                raise ValueError("the fixed choices select an impossible segment")
        for z, y, at_least in self.choices:
            vals = [value(j) for j in z]
            v = value(y)
            if v is None or None in vals:
                if not relaxed:
                    return None
                continue
            if (sum(vals) < at_least * v) if at_least else (sum(vals) != v):
                raise ValueError("the fixed choices break a choice row")
        active = []
        for t, y in self.requirements:
            v = value(y)
            if v is None:
                if not wait(value.free(y)):
                    return None
            elif v >= 0.5:
                active.append(t)
        return active

    def _walk(self, fix: Mapping[int, float], relaxed: bool):
        if self.margin is None:
            return None
        unknown: list[int] = []
        active = self.active_requirements(fix, relaxed, unknown)
        if active is None:
            return None
        out: dict[int, list[ir.Expr]] = {}
        seen: set[int] = set()
        stack: list[Lin | float] = list(active)
        wait = _waiter(unknown, relaxed)
        while stack:
            t = stack.pop()
            if isinstance(t, float):
                if t == -INF:
                    raise ValueError("the fixed choices require a false formula")
                continue
            if id(t) in seen:
                continue
            seen.add(id(t))
            atom = self.atoms.get(id(t))
            if atom is not None:
                out.setdefault(atom[1], []).append(atom[0])
                continue
            node = self.nodes.get(t.cols[0]) if len(t.cols) == 1 else None
            if node is None:
                return None
            kind, kids, z = node
            if kind == "min":
                stack.extend(kids)
                continue
            vals = [fix.get(j) for j in z]
            if None in vals:
                if not wait(next(j for j in z if j not in fix)):
                    return None
                continue
            if len(kids) == 2 and len(z) == 1:
                stack.append(kids[0] if vals[0] >= 0.5 else kids[1])
            else:
                stack.extend(k for k, v in zip(kids, vals) if v >= 0.5)
        return out, (unknown[0] if unknown else None)

    def decided(self, rho: ir.Expr, phi: ir.Formula) -> float | None:
        """±∞ when the atom's requirement ρ ≥ δ holds (fails) at every state of the domain.

        Satisfaction mode only: there ρ(T) ≥ δ is a monotone Boolean function of the
        atoms' "ρ(atom) ≥ δ" (NNF: min/max only), so an atom that is ≥ δ on every state
        the dynamics allows may read +∞ and one that is < δ on all of them −∞, exactly.
        A grid's obstacle atoms are decided so: the dynamics already keeps off them.
        """
        key = id(phi)
        if key not in self._decided:
            self._keep.append(phi)
            self._decided[key] = None
            if self.domain is not None and signals_of(rho) <= self.domain.keys():
                size = len(next(iter(self.domain.values())))
                v = eval_expr(rho, self.domain, size)
                if size and not np.isnan(v).any():
                    if v.min() >= self.margin:
                        self._decided[key] = INF
                    elif v.max() < self.margin:
                        self._decided[key] = -INF
        return self._decided[key]

    def horizon_of(self, phi: ir.Formula) -> float:
        h = self._horizon.get(id(phi))
        if h is None:
            h = self._horizon[id(phi)] = horizon(phi)
            self._keep.append(phi)
        return h

    def term(self, phi: ir.Formula, p: int, e: int) -> Lin | float:
        """L(φ, p, e) ≤ ρ(φ, σ^{[p, e]}), attainable; ±∞ when static."""
        if has_past(phi):          # at the first position of σ^{[p, e]} (encode_past)
            return self.term_at(phi, p, e, p)
        if p > e:
            p, e = 0, -1
        elif p + self.horizon_of(phi) <= e:
            e = self.n - 1
        key = (id(phi), p, e)
        if key not in self._memo:
            self._poll()
            self._keep.append(phi)
            self._memo[key] = _term(phi, self, p, e)
        return self._memo[key]

    def _poll(self) -> None:
        """Raise :class:`~tbtc.milp.deadline.TimeUp` once the deadline passed (checked every
        64 new terms: a term is microseconds, a build of millions of them is not)."""
        self._polls += 1
        if self.deadline is not None and not self._polls & 63 and \
                time.perf_counter() >= self.deadline:
            raise TimeUp("the time limit passed while encoding the tree")

    def term_at(self, phi: ir.Formula, base: int, e: int, q: int) -> Lin | float:
        """L(φ, base, e, q) ≤ ρ(φ, σ^{[base, e]}, q − base), attainable (LANGUAGE.md §11)."""
        if not has_past(phi):
            return self.term(phi, q, e)
        if base > e:
            base, e, q = 0, -1, q - base
        elif q + self.horizon_of(phi) <= e:
            e = self.n - 1
        key = (id(phi), base, e, q)          # four fields: apart from the suffix terms'
        if key not in self._memo:
            self._poll()
            self._keep.append(phi)
            self._memo[key] = past_term(phi, self, base, e, q)
        return self._memo[key]

    def formula_max(self, options: Sequence[Sequence[tuple[ir.Formula, int, int]]],
                    key: tuple) -> Lin | float:
        """L ≤ max over options of min over its atoms (φ, p, e); binaries per option."""
        terms = [self.min_below([self.term(f, q, e) for f, q, e in opt]) for opt in options]
        frozen = tuple(tuple(opt) for opt in options)

        def values(columns: Mapping[str, np.ndarray]) -> np.ndarray:
            return np.array([min((truncated_robustness(f, columns, q, e) for f, q, e in opt),
                                 default=INF) for opt in frozen])

        return self.max_below(terms, key, values)

    def require(self, phi: ir.Formula, l: int, u: int, y: int | None) -> None:
        """ρ(φ, σ^{[l,u]}) ≥ r whenever y = 1 (always when y is None)."""
        t = self.term(phi, l, u)
        if isinstance(t, float):
            if t == -INF:
                self.forbid(y)
            return
        self.requirements.append((t, y))

    def forbid(self, y: int | None) -> None:
        """Indicator y must be 0 (None: the encoding is infeasible)."""
        if y is None:
            self.impossible = True
        else:
            self.row(Lin((y,), (1.0,), 0.0, 0.0, 1.0), -INF, 0.0)
            self.forbidden.append(y)


class _Indicators:
    """Called with an indicator y: its value under a partial fixing (None while undecided).

    A merged indicator y ≥ each parent is the least such value, unless its node's
    choice row Σ z = y pins it (z fixed).
    """

    def __init__(self, enc: Encoder, fix: Mapping[int, float]) -> None:
        self.enc, self.fix = enc, fix
        self.memo: dict[int, float | None] = {}
        self.pinned = {y: z for z, y, at_least in enc.choices
                       if y in enc.merged and not at_least}

    def __call__(self, y: int | None) -> float | None:
        if y is None:
            return 1.0
        if y in self.fix:
            return self.fix[y]
        merged = self.enc.merged
        if y in merged:
            if y not in self.memo:
                parts = [self(j) for j in merged[y]]   # parents precede y
                least = None if None in parts else max(parts)
                if y in self.pinned and least is not None:
                    vals = [self.fix.get(j) for j in self.pinned[y]]
                    least = None if None in vals else max(least, sum(vals))
                self.memo[y] = least
            return self.memo[y]
        return None

    def free(self, y: int) -> int | None:
        """A free binary that y's value waits on."""
        merged = self.enc.merged
        if y in merged:
            for j in merged[y]:
                if self(j) is None:
                    return self.free(j)
            return next((j for j in self.pinned.get(y, ()) if j not in self.fix), None)
        return y


def _waiter(unknown: list[int], relaxed: bool) -> Callable[[int | None], bool]:
    """wait(j): note free binary j (the first one only); whether a walk may go on."""
    def wait(j: int | None) -> bool:
        if j is not None and not unknown:
            unknown.append(j)
        return relaxed
    return wait


def atom_rho(phi: ir.Formula) -> ir.Expr | None:
    """The robustness expression of an atom of NNF (a predicate, a bool signal, or the
    negation of one): ρ(φ) at a sample; None when φ is not an atom."""
    match phi:
        case ir.BoolVar(name=name):
            return ir.BinOp(ir.ArithOp.SUB, ir.BinOp(ir.ArithOp.MUL, ir.Num(2.0), ir.Var(name)),
                            ir.Num(1.0))
        case ir.Compare(op=op, left=a, right=b):
            return _PREDICATE[op](a, b)
        case ir.Not(arg=ir.BoolVar(name=name)):
            return ir.BinOp(ir.ArithOp.SUB, ir.Num(1.0),
                            ir.BinOp(ir.ArithOp.MUL, ir.Num(2.0), ir.Var(name)))
        case ir.Not(arg=ir.Compare(op=op, left=a, right=b)):
            return ir.Neg(_PREDICATE[op](a, b))
    return None


def _in_bounds(domain: Mapping[str, np.ndarray],
               decls: Mapping[str, ir.SignalDecl]) -> dict[str, np.ndarray]:
    """The domain's states that lie inside the declared bounds of its signals."""
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in domain.items() if k in decls}
    if not cols:
        return {}
    keep = np.ones(len(next(iter(cols.values()))), dtype=bool)
    for k, v in cols.items():
        lo, hi = decls[k].bounds or (-INF, INF)
        keep &= (v >= lo) & (v <= hi)
    return {k: v[keep] for k, v in cols.items()}


def _positions(a: int, b: int | None, m: int) -> range:
    """The i of a window on a trace of m samples (LANGUAGE.md §6, as the reference)."""
    if b is None:
        return range(a, m)
    return range(a, min(b, max(a, m)) + 1)


# --------------------------------------------------------------------- formulas
@functools.singledispatch
def _term(phi: ir.Formula, enc: Encoder, p: int, e: int) -> Lin | float:
    raise TypeError(f"not a formula node in NNF: {type(phi).__name__}")


@_term.register
def _(phi: ir.BoolConst, enc: Encoder, p: int, e: int) -> Lin | float:
    return INF if phi.value else -INF


@_term.register(ir.BoolVar)
@_term.register(ir.Compare)
def _(phi, enc: Encoder, p: int, e: int) -> Lin | float:
    return -INF if p > e else _atom(phi, enc, p)


def _atom(phi: ir.Formula, enc: Encoder, p: int) -> Lin | float:
    rho = enc._rhos.get(id(phi))
    if rho is None:        # one object per predicate (caches by identity)
        rho = enc._rhos[id(phi)] = atom_rho(phi)
    decided = enc.decided(rho, phi)
    if decided is not None:
        return decided
    enc.predicate = phi
    try:
        lin = enc.bound(rho, p, Sense.LOWER)
    finally:
        enc.predicate = None
    if enc.margin is not None:
        enc.atoms[id(lin)] = (rho, p)
        enc._keep.append(lin)
    return lin


@_term.register
def _(phi: ir.Not, enc: Encoder, p: int, e: int) -> Lin | float:
    match phi.arg:
        case ir.BoolVar() | ir.Compare():
            return INF if p > e else _atom(phi, enc, p)
        case ir.Until():
            return _release(phi, enc, p, e)
    return enc.term(nnf(phi), p, e)


@_term.register
def _(phi: ir.And, enc: Encoder, p: int, e: int) -> Lin | float:
    return enc.min_below([enc.term(f, p, e) for f in operands(phi, ir.And)])


@_term.register
def _(phi: ir.Or, enc: Encoder, p: int, e: int) -> Lin | float:
    # two-way, nested: one binary per `or`; a flat k-way choice (k binaries, Σ = 1) made
    # max-robustness synthesis 4-6x slower on HiGHS (benchmarks/synthesis.py, T = 50).
    # A long chain is one flat choice all the same: nested, its k − 1 terms recurse k
    # deep and each two-way witness evaluates the rest of the chain (O(k²) per position)
    ops = operands(phi, ir.Or)
    if len(ops) < FLAT_OR:
        ops = [phi.left, phi.right]
    return enc.formula_max([[(f, p, e)] for f in ops], ("or", id(phi), p, e))


def operands(phi: ir.Formula, kind: type) -> list[ir.Formula]:
    """The operands of a chain of ``kind`` (``and``), flattened: one n-ary min instead of
    nested two-way ones (a box is one min variable, not three).  Each distinct operand
    once: min and max are idempotent, and a macro doubled per line (``let a2 = a1 and
    a1``) would otherwise list 2^k copies."""
    out, todo, seen = [], [phi], set()
    while todo:
        f = todo.pop()
        if id(f) in seen:
            continue
        seen.add(id(f))
        if isinstance(f, kind):
            todo += (f.right, f.left)
        else:
            out.append(f)
    return out


@_term.register(ir.Implies)
@_term.register(ir.Iff)
def _(phi, enc: Encoder, p: int, e: int) -> Lin | float:
    return enc.term(nnf(phi), p, e)


@_term.register
def _(phi: ir.Next, enc: Encoder, p: int, e: int) -> Lin | float:
    return enc.term(phi.arg, p + 1, e)


def _canonical(phi: ir.Formula, enc: Encoder) -> ir.Formula:
    """The [0, ∞) window of an unbounded F, G, U or not U (one object each, so terms are shared)."""
    c = enc._canon.get(id(phi))
    if c is None:
        match phi:
            case ir.Eventually() | ir.Always():
                c = type(phi)(0, None, phi.arg, phi.span)
            case ir.Until():
                c = ir.Until(0, None, phi.left, phi.right, phi.span)
            case ir.Not(arg=u):
                c = ir.Not(_canonical(u, enc), phi.span)
        enc._canon[id(phi)] = c
        enc._keep.extend((phi, c))
    return c


def _chain(phi: ir.Formula, enc: Encoder, p: int, e: int,
           step: Callable[[int], Lin | float]) -> Lin | float:
    """term(φ, p, e) of an unbounded window by its recursion ρ(φ, s) = step(ρ(φ, s[1:])).

    The missing terms (q, e), q > p, are made from the end backwards, so each
    costs one step (and the Python stack stays flat).
    """
    q = p + 1
    while q <= e and (id(phi), q, e) not in enc._memo:
        q += 1
    for r in range(q - 1, p, -1):
        enc._memo[(id(phi), r, e)] = step(r)
    return step(p)


def _prefix_step(phi: ir.Formula, enc: Encoder, p: int, e: int) -> bool:
    """Whether to extend the term on [p, e−1]: it exists and φ reads one sample."""
    return e > p and (id(phi), p, e - 1) in enc._memo and enc.horizon_of(phi.arg) == 0


@_term.register
def _(phi: ir.Eventually, enc: Encoder, p: int, e: int) -> Lin | float:
    # flat even when unbounded: Σ z = 1 over the window relaxes far tighter than the
    # chain max(φ(s), F φ(s[1:])), whose nested big-Ms HiGHS branches on for long
    m = e - p + 1
    options = [[(phi.arg, p + i, e)] for i in _positions(phi.lo, phi.hi, m)]
    return enc.formula_max(options, ("F", id(phi), p, e))


@_term.register
def _(phi: ir.Always, enc: Encoder, p: int, e: int) -> Lin | float:
    if phi.hi is not None:
        m = e - p + 1
        return enc.min_below([enc.term(phi.arg, p + i, e)
                              for i in _positions(phi.lo, phi.hi, m)])
    if p > e:
        return INF
    if phi.lo:
        return enc.term(_canonical(phi, enc), p + phi.lo, e)
    if _prefix_step(phi, enc, p, e):
        return enc.min_below([enc.term(phi, p, e - 1), enc.term(phi.arg, e, e)])
    body = operands(phi.arg, ir.And)         # min(φ1 ∧ φ2, G) as one min of φ1, φ2, G
    return _chain(phi, enc, p, e, lambda q: enc.min_below(
        [enc.term(f, q, e) for f in body] + [enc.term(phi, q + 1, e)]))


@_term.register
def _(phi: ir.Until, enc: Encoder, p: int, e: int) -> Lin | float:
    m = e - p + 1
    options = [[(phi.right, p + i, e)] + [(phi.left, p + j, e) for j in range(i)]
               for i in _positions(phi.lo, phi.hi, m)]
    return enc.formula_max(options, ("U", id(phi), p, e))


def _release(neg: ir.Not, enc: Encoder, p: int, e: int) -> Lin | float:
    """ρ(not (φ U ψ)) = min_i max(ρ(¬ψ, s[i:]), max_{j<i} ρ(¬φ, s[j:])).

    Unbounded: not (φ U ψ) (s) = min(¬ψ(s), max(¬φ(s), not (φ U ψ) (s[1:]))), +∞ on ∅.
    """
    phi = neg.arg
    key = (id(phi.left), id(phi.right))
    if key not in enc._negations:      # one object per operand, so terms are shared
        enc._negations[key] = (negate(phi.left), negate(phi.right))
        enc._keep.append(phi)
    left, right = enc._negations[key]
    if phi.hi is not None:
        terms = []
        for i in _positions(phi.lo, phi.hi, e - p + 1):
            options = [[(right, p + i, e)]] + [[(left, p + j, e)] for j in range(i)]
            terms.append(enc.formula_max(options, ("R", id(phi), p, e, i)))
        return enc.min_below(terms)
    if p > e:
        return INF
    if phi.lo:
        options = [[(left, p + j, e)] for j in range(phi.lo)]
        return enc.formula_max(options + [[(_canonical(neg, enc), p + phi.lo, e)]],
                               ("R", id(phi), p, e))
    return _chain(neg, enc, p, e, lambda q: enc.min_below([enc.term(right, q, e), enc.formula_max(
        [[(left, q, e)], [(neg, q + 1, e)]], ("R", id(phi), q, e))]))
