"""Pure IR → IR passes: negation normal form (duals from :mod:`tbtc.semantics`, which also
has the horizon, re-exported here), signals read.

Negation normal form (NNF) pushes every ``not`` down to the atoms so that a
backend sees only monotone operators (min, max over windows), which is what
lets the MILP encoding of :mod:`tbtc.milp.encode` need no binaries for
conjunctions (Raman et al., "Model predictive control with signal temporal
logic specifications", CDC 2014).  The rewrite preserves robustness *exactly*
on every trace (LANGUAGE.md §6), not only satisfaction::

    ρ(not true) = −∞ = ρ(false)
    ρ(not (φ and ψ)) = −min(a, b) = max(−a, −b)                 (De Morgan, and dually)
    ρ(φ -> ψ) = max(−a, b) = ρ(not φ or ψ)
    ρ(φ iff ψ) = min(max(−a, b), max(−b, a))
    ρ(not X φ) = ρ(X not φ)   ρ(not F[a,b] φ) = ρ(G[a,b] not φ)   (same index sets,
                                                                   so max ∅ / min ∅ swap too)

Three negations stay.  A negated atom is an atom of its own: on a non-empty
trace ρ(not (e1 > e2)) = e2 − e1, the value of ``e1 <= e2``, but on the empty
trace every predicate is −∞ and its negation +∞, so rewriting ``not (e1 > e2)``
to ``e1 <= e2`` would change ρ wherever a window reaches past the end of a
(sub-)trace (``G[0,3] not p`` on two samples).  So ``not`` stays on
comparisons and on bool signals (ρ = 1 − 2b, +∞ on the empty trace), and on
``not (φ U ψ)`` (the *release* of the negations; its operands are in NNF and the
encoder treats the pair as one operator).  So NNF writes release as that pair,
ρ(φ R ψ) = ρ(not (not φ U not ψ)) by definition, and ρ(not (φ R ψ)) = ρ(not φ U not ψ):
no backend that reads NNF needs a rule for release.

:func:`core` writes out every operator that :mod:`tbtc.semantics` defines by others
(release), for backends that read the IR as it is: the same ρ on every trace.

>>> from tbtc import ir
>>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(1.0))
>>> nnf(ir.Not(ir.Always(0, None, p))) == ir.Eventually(0, None, ir.Not(p))
True
>>> horizon(ir.Eventually(0, 3, ir.Next(p)))
4
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

from tbtc import ir
from tbtc.dag import children, node_fact
from tbtc.semantics import DUAL, FORMULAS, horizon

__all__ = ["nnf", "negate", "core", "horizon", "is_nnf", "signals_of"]

# --------------------------------------------------------------------- nnf
def nnf(phi: ir.Formula) -> ir.Formula:
    """The negation normal form of φ: ``not`` only on atoms and on until.

    ρ(nnf(φ), s) = ρ(φ, s) on every trace s (see the module docstring).
    """
    return _push(phi, False)


def negate(phi: ir.Formula) -> ir.Formula:
    """nnf(not φ): ρ(negate(φ), s) = −ρ(φ, s)."""
    return _push(phi, True)


@functools.lru_cache(maxsize=1 << 17)     # a shared subformula is rewritten once (tbtc.dag)
def _push(phi: ir.Formula, neg: bool) -> ir.Formula:
    """nnf(φ), or nnf(not φ) when ``neg``: one rewrite, with the duals swapped under not."""
    match phi:
        case ir.BoolConst(value=v):
            return ir.BoolConst(not v, phi.span) if neg else phi
        case ir.BoolVar() | ir.Compare():
            return ir.Not(phi, phi.span) if neg else phi
        case ir.Not(arg=a):
            return _push(a, not neg)
        case ir.And() | ir.Or():
            kind = DUAL[type(phi)] if neg else type(phi)
            return kind(_push(phi.left, neg), _push(phi.right, neg), phi.span)
        case ir.Implies():                   # φ -> ψ = not φ or ψ; negated: φ and not ψ
            kind = ir.And if neg else ir.Or
            return kind(_push(phi.left, not neg), _push(phi.right, neg), phi.span)
        case ir.Iff():
            left, right = _push(phi.left, False), _push(phi.right, False)
            nleft, nright = _push(phi.left, True), _push(phi.right, True)
            if neg:
                return ir.Or(ir.And(left, nright, phi.span), ir.And(right, nleft, phi.span),
                             phi.span)
            return ir.And(ir.Or(nleft, right, phi.span), ir.Or(nright, left, phi.span), phi.span)
        case ir.Next(arg=a):
            return ir.Next(_push(a, neg), phi.span)
        case ir.Eventually() | ir.Always():
            kind = DUAL[type(phi)] if neg else type(phi)
            return kind(phi.lo, phi.hi, _push(phi.arg, neg), phi.span)
        case ir.Until() | ir.Release():
            # φ R ψ is kept as not (not φ U not ψ), so under not the operands flip once more
            flip = (DUAL[type(phi)] if neg else type(phi)) is ir.Release
            until = ir.Until(phi.lo, phi.hi, _push(phi.left, neg != flip),
                             _push(phi.right, neg != flip), phi.span)
            return ir.Not(until, phi.span) if flip else until
        case ir.Since():
            since = ir.Since(phi.lo, phi.hi, nnf(phi.left), nnf(phi.right), phi.span)
            return ir.Not(since, phi.span) if neg else since
        case ir.Once() | ir.Historically():
            kind = DUAL[type(phi)] if neg else type(phi)
            return kind(phi.lo, phi.hi, _push(phi.arg, neg), phi.span)
        case ir.Previous(arg=a):
            prev = ir.Previous(nnf(a), phi.span)
            return ir.Not(prev, phi.span) if neg else prev
    raise TypeError(f"not a formula node: {type(phi).__name__}")


# --------------------------------------------------------------------- core
def core(root: ir.Node) -> ir.Node:
    """``root`` with each operator that has a ``definition`` in :data:`tbtc.semantics.FORMULAS`
    written out (``φ R ψ`` as ``not (not φ U not ψ)``); the same object when it has none.

    ρ(core(T), s) = ρ(T, s) on every trace s.  O(1) without such an operator
    (:attr:`tbtc.ir.Node.sugared`); else only the nodes above one are rebuilt, each
    once (a shared node is one), iteratively: a 10⁵-deep spec needs no deep stack.
    """
    return _written_out(root) if root.sugared else root


@functools.lru_cache(maxsize=256)       # a tree with release is written out once per root
def _written_out(root: ir.Node) -> ir.Node:
    out: dict[int, ir.Node] = {}
    stack: list[tuple[ir.Node, bool]] = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in out:
            continue
        if not ready:
            stack.append((node, True))
            stack.extend((c, False) for c in children(node) if c.sugared and id(c) not in out)
            continue
        fields = {f.name: _rebuilt(getattr(node, f.name), out) for f in dataclasses.fields(node)}
        new = type(node)(**fields)
        define = _definition(new)
        out[id(node)] = define(new) if define else new
    return out[id(root)]


def _definition(node: ir.Node) -> Callable[[ir.Formula], ir.Formula] | None:
    return FORMULAS[type(node)].definition if node.DEFINED else None


def _rebuilt(value: object, out: dict[int, ir.Node]) -> object:
    if isinstance(value, ir.Node):
        return out.get(id(value), value)
    if isinstance(value, tuple) and any(isinstance(x, ir.Node) for x in value):
        new = tuple(out.get(id(x), x) if isinstance(x, ir.Node) else x for x in value)
        return value if all(a is b for a, b in zip(new, value)) else new
    return value


# --------------------------------------------------------------------- facts
@node_fact
def is_nnf(phi: ir.Formula) -> bool:
    """Whether φ is in negation normal form (no implies/iff; not only on atoms and until)."""
    return _is_nnf(phi)


@functools.singledispatch
def _is_nnf(phi: ir.Formula) -> bool:
    raise TypeError(f"not a formula node: {type(phi).__name__}")


@_is_nnf.register(ir.BoolConst)
@_is_nnf.register(ir.BoolVar)
@_is_nnf.register(ir.Compare)
def _(phi) -> bool:
    return True


@_is_nnf.register
def _(phi: ir.Not) -> bool:
    return isinstance(phi.arg, (ir.BoolVar, ir.Compare)) or (
        isinstance(phi.arg, (ir.Until, ir.Since, ir.Previous)) and is_nnf(phi.arg))


@_is_nnf.register(ir.Implies)
@_is_nnf.register(ir.Iff)
@_is_nnf.register(ir.Release)
def _(phi) -> bool:
    return False


@_is_nnf.register(ir.And)
@_is_nnf.register(ir.Or)
@_is_nnf.register(ir.Until)
@_is_nnf.register(ir.Since)
def _(phi) -> bool:
    return is_nnf(phi.left) and is_nnf(phi.right)


@_is_nnf.register(ir.Next)
@_is_nnf.register(ir.Eventually)
@_is_nnf.register(ir.Always)
@_is_nnf.register(ir.Previous)
@_is_nnf.register(ir.Once)
@_is_nnf.register(ir.Historically)
def _(phi) -> bool:
    return is_nnf(phi.arg)


@node_fact
def signals_of(node: ir.Tree | ir.Formula | ir.Expr) -> frozenset[str]:
    """The names of the signals a tree, formula or expression reads.

    >>> sorted(signals_of(ir.Leaf(ir.Or(ir.BoolVar("b"), ir.Compare(ir.Cmp.GT, ir.Var("x"),
    ...                                                             ir.Num(0.0))))))
    ['b', 'x']
    """
    match node:
        case ir.Var(name=name) | ir.BoolVar(name=name):
            return frozenset((name,))
        case ir.Num() | ir.BoolConst():
            return frozenset()
        case ir.Leaf(formula=phi):
            return signals_of(phi)
        case ir.Sequence(children=kids) | ir.Fallback(children=kids) | ir.Parallel(children=kids):
            return frozenset().union(*(signals_of(k) for k in kids))
        case ir.Timeout(child=kid) | ir.Repeat(child=kid):
            return signals_of(kid)
        case ir.Call(args=args):
            return frozenset().union(*(signals_of(a) for a in args))
        case ir.Neg(arg=a) | ir.Not(arg=a) | ir.Next(arg=a) | ir.Eventually(arg=a) | \
                ir.Always(arg=a) | ir.Previous(arg=a) | ir.Once(arg=a) | ir.Historically(arg=a):
            return signals_of(a)
        case ir.BinOp(left=l, right=r) | ir.Compare(left=l, right=r) | ir.And(left=l, right=r) | \
                ir.Or(left=l, right=r) | ir.Implies(left=l, right=r) | ir.Iff(left=l, right=r) | \
                ir.Until(left=l, right=r) | ir.Release(left=l, right=r) | \
                ir.Since(left=l, right=r):
            return signals_of(l) | signals_of(r)
    raise TypeError(f"not an IR node: {type(node).__name__}")
