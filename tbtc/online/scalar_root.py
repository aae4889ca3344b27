"""One stream on Python floats at the root: operators read at position 0 only.

The root of a one-stream monitor needs ρ(T, σ^{[0, k−1]}) alone.  These are the
algorithms of the numpy first mode (:mod:`tbtc.online.first`, with which they share the
root shapes, :func:`~tbtc.online.first.nested_windows`, and the interval rules of
:mod:`tbtc.online.bounds`) on floats, over the signal-mode float operators of
:mod:`tbtc.online.scalar` (t: the operands' explicit tails)::

    F/G[a,b] φ, F/G[a,∞) φ       running extremum of the final positions + tail   O(t)
      φ a state formula          one generated fold, the atom inline, its values  O(1)
                                 not kept (:class:`~tbtc.online.past_fused.FoldPastRoot`)
    φ U[a,b] ψ, φ U[a,∞) ψ       running max of the final terms + tail            O(t)
    F[a,∞) G[c,∞) φ, G F         the last sample's term                           O(1)
    F F, G G                     one window F/G[a+c,∞)                            O(t)
    not/and/or/->/<->            of the operands' values                          O(1)
    leaf, par[M], timeout[t]     of the children's values, T frozen after t       O(c log c)

So the three shapes of the issue's benchmark — ``G[0,b] p``, ``F[0,b] G[0,c] p`` and
``p U[0,b] q`` — cost O(1) per sample before they settle.  ``settle`` is the prefix
length from which the value is final; the monitor stops stepping a settled root.
Memory: the signal-mode operators keep their final values, O(k) floats as the numpy
operators' buffers are — at most the horizon for a root that settles.

:func:`build_root` returns ``None`` for a tree with seq, fallback or repeat, or with an
unbounded F/G/U anywhere but at the root (those stay on :mod:`tbtc.online.tree`).
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

from tbtc import ir
from tbtc.dag import memo_walk
from tbtc.online import buffer
from tbtc.semantics import empty_robustness, tree_has_past
from tbtc.online.compile import is_state
from tbtc.online.first import nested_windows
from tbtc.online.future import FLOATS, nested_first, until_terms, window_first
from tbtc.online.past_fused import FoldPastRoot
from tbtc.online.share import Shared
from tbtc.online.scalar import (COMBINE, AtomSignal, ConnectiveSignal, Index, NextSignal, Row,
                                Signal, UntilSignal, WindowSignal)

__all__ = ["Root", "WindowRoot", "UntilRoot", "NestedRoot",
           "ConnectiveRoot", "SignalRoot", "ParallelRoot", "TimeoutRoot", "build_root"]

INF = math.inf


class Root:
    """An operator read at position 0: ``step`` returns ρ(φ, σ[0:k]), ``first(k)`` gives
    it again without stepping."""

    node: ir.Formula | ir.Tree
    settle: int | None = None            # the prefix length from which the value is final

    def step(self, k: int, row: Row) -> float:
        raise NotImplementedError

    def first(self, k: int) -> float:
        raise NotImplementedError


class SignalRoot(Root):
    """A signal-mode operator (an atom, X φ, ...) read at position 0."""

    def __init__(self, kid: Signal) -> None:
        self.node, self.kid, self.settle = kid.node, kid, kid.d

    def step(self, k: int, row: Row) -> float:
        self.kid.step(k, row)
        return self.kid.at(0)

    def first(self, k: int) -> float:
        return self.kid.at(0)


class WindowRoot(Root):
    """F/G[a,b] φ (b may be ∞) at position 0: ``acc`` folds the final positions of
    [a, b] as they settle (one per sample), then the operand's tail and ρ(φ, ε)."""

    def __init__(self, node: ir.Eventually | ir.Always, kid: Signal) -> None:
        self.node, self.kid = node, kid
        self.always = isinstance(node, ir.Always)
        self.op: Callable[..., float] = min if self.always else max
        self.acc = INF if self.always else -INF
        self.done = node.lo                 # the next position to fold into acc
        self.hi = None if node.hi is None else node.hi + 1
        self.absorbs = kid.empty == -self.acc
        self.settle = None if node.hi is None else kid.d + node.hi

    def step(self, k: int, row: Row) -> float:
        c = self.kid
        c.step(k, row)
        done = self.done
        if done < c.base + len(c.fin) and (self.hi is None or done < self.hi):
            x, acc = c.fin[done - c.base], self.acc     # position done has settled (one
            self.acc = (x if x < acc else acc) if self.always else (x if x > acc else acc)
            self.done = done = done + 1                 # per sample): the fold's one term
        if not k % buffer.EVERY:
            c.release(done)
        hi = k if self.hi is None else self.hi
        if done < hi and (done < c.end or self.absorbs):   # else acc is the value
            return window_first(FLOATS, self.acc, c, done, hi, c.end, self.op, self.absorbs,
                                c.empty)
        return self.acc

    def first(self, k: int) -> float:
        """acc, then positions done … hi − 1: the operand's tail, then ρ(φ, ε)."""
        return window_first(FLOATS, self.acc, self.kid, self.done,
                            k if self.hi is None else self.hi, self.kid.end, self.op,
                            self.absorbs, self.kid.empty)


class UntilRoot(Root):
    """φ U[a,b] ψ (b may be ∞) at position 0: ``acc`` is the max of the final terms and
    ``left`` = min φ[0 … done − 1]; the terms on the operands' tails are recomputed, and
    past both tails only the first term can win (min φ only falls)."""

    def __init__(self, node: ir.Until, phi: Signal, psi: Signal) -> None:
        self.node, self.phi, self.psi, self.a, self.b = node, phi, psi, node.lo, node.hi
        self.acc, self.left, self.done = -INF, INF, 0
        self.stop = INF if node.hi is None else node.hi + 1
        self.settle = None if node.hi is None else max(phi.d, psi.d) + node.hi

    def step(self, k: int, row: Row) -> float:
        phi, psi = self.phi, self.psi
        phi.step(k, row)
        psi.step(k, row)
        i = self.done
        if i < phi.nfin and i < psi.nfin and i < self.stop:  # term i has settled (one per sample)
            left, x, y = self.left, phi.fin[i - phi.base], psi.fin[i - psi.base]
            if i >= self.a:
                t = y if y < left else left
                if t > self.acc:
                    self.acc = t
            self.left = x if x < left else left
            self.done = i + 1
        if not k % buffer.EVERY:
            phi.release(self.done)
            psi.release(self.done)
        return self.first(k)

    def first(self, k: int) -> float:
        phi, psi, a = self.phi, self.psi, self.a
        top = k - 1 if self.b is None else self.b          # the last term
        best, left, i = self.acc, self.left, self.done
        if i > top:
            return best
        g = max(phi.end, psi.end)
        if i < g:                                      # the terms on the operands' tails
            g = g if g <= top else top + 1
            best, left = until_terms(FLOATS, best, left, phi.values(i, g), psi.values(i, g),
                                     a - i if a > i else 0)
            i = g
        j = max(i, a)
        if j <= top:
            if j > i:
                left = min(left, phi.empty)
            best = max(best, min(psi.empty, left))
        return best


class NestedRoot(Root):
    """F[a,∞) G[c,∞) φ (or G F): :func:`~tbtc.online.future.nested_first`."""

    def __init__(self, node: ir.Eventually | ir.Always, kid: Signal) -> None:
        self.node, self.kid = node, kid
        self.none = float(empty_robustness(node))
        self.inner = INF if isinstance(node.arg, ir.Always) else -INF

    def step(self, k: int, row: Row) -> float:
        self.kid.step(k, row)
        if not k % buffer.EVERY:
            self.kid.release(k - 1)         # only the newest position is read
        return self.first(k)

    def first(self, k: int) -> float:
        return nested_first(self.node, self.kid, k, self.none, self.inner)


class ConnectiveRoot(Root):
    """not/and/or/->/<-> of operands read at position 0."""

    def __init__(self, node: ir.Formula, kids: tuple[Root, ...]) -> None:
        self.node, self.children, self.f = node, kids, COMBINE[type(node)]
        ds = [c.settle for c in kids]
        self.settle = None if None in ds else max(ds)

    def step(self, k: int, row: Row) -> float:
        return self.f(*[c.step(k, row) for c in self.children])

    def first(self, k: int) -> float:
        return self.f(*[c.first(k) for c in self.children])


class ParallelRoot(Root):
    """par[M]: the M-th largest of the children's values."""

    def __init__(self, node: ir.Parallel, kids: tuple[Root, ...]) -> None:
        self.node, self.children = node, kids
        ds = [c.settle for c in kids]
        self.settle = None if None in ds else max(ds)
        m, n = node.m, len(kids)
        self.pick: Callable[[list[float]], float] = max if m == 1 else min if m == n \
            else (lambda vs: sorted(vs)[n - m])

    def step(self, k: int, row: Row) -> float:
        return self.pick([c.step(k, row) for c in self.children])

    def first(self, k: int) -> float:
        return self.pick([c.first(k) for c in self.children])


class TimeoutRoot(Root):
    """timeout[t](T) = T on the first t samples, frozen from then on."""

    def __init__(self, node: ir.Timeout, kid: Root) -> None:
        self.node, self.children, self.out = node, (kid,), kid.first(0)
        self.settle = node.t if kid.settle is None else min(node.t, kid.settle)

    def step(self, k: int, row: Row) -> float:
        if k <= self.node.t:
            self.out = self.children[0].step(k, row)
        return self.out

    def first(self, k: int) -> float:
        return self.out


# --------------------------------------------------------------------- construction
class _Unsupported(Exception):
    """An operand of infinite dirty, or a tree operator without a float form."""


@functools.singledispatch
def _rule(node: ir.Formula, index: Index) -> Signal:
    raise TypeError(f"not a formula node: {type(node).__name__}")


def _signal(node: ir.Formula, index: Index) -> Signal:
    """A subformula with several parents gets one operator (:mod:`tbtc.online.share`)."""
    return _memo_signal(node, index if isinstance(index, _Index) else _Index(index))


class _Index(dict):
    """The index as a memo key: one per build, compared by identity."""

    __hash__ = object.__hash__
    __eq__ = object.__eq__


_memo_signal = memo_walk(lambda node, index: _rule(node, index), Shared)


@_rule.register(ir.BoolConst)
@_rule.register(ir.BoolVar)
@_rule.register(ir.Compare)
@_rule.register(ir.Not)
@_rule.register(ir.And)
@_rule.register(ir.Or)
@_rule.register(ir.Implies)
@_rule.register(ir.Iff)
def _(node: ir.Formula, index: Index) -> Signal:
    if is_state(node):                   # one generated function for the whole subtree
        return AtomSignal(node, index)
    kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
    return ConnectiveSignal(node, tuple(_signal(c, index) for c in kids))


@_rule.register
def _(node: ir.Next, index: Index) -> Signal:
    return NextSignal(node, _signal(node.arg, index))


@_rule.register(ir.Eventually)
@_rule.register(ir.Always)
def _(node: ir.Eventually | ir.Always, index: Index) -> Signal:
    if node.hi is None:
        raise _Unsupported(node)
    return WindowSignal(node, _signal(node.arg, index))


@_rule.register
def _(node: ir.Until, index: Index) -> Signal:
    if node.hi is None:
        raise _Unsupported(node)
    return UntilSignal(node, _signal(node.left, index), _signal(node.right, index))


def _first(node: ir.Formula, index: Index) -> Root:
    """The operator for ``node`` read at position 0."""
    pair = nested_windows(node)
    if pair is not None:
        shape, nested = pair
        return (NestedRoot if nested else WindowRoot)(shape, _signal(node.arg.arg, index))
    match node:
        case ir.Eventually() | ir.Always() if is_state(node.arg):   # one generated fold
            return FoldPastRoot(node, index)
        case ir.Eventually() | ir.Always():
            return WindowRoot(node, _signal(node.arg, index))
        case ir.Until():
            return UntilRoot(node, _signal(node.left, index), _signal(node.right, index))
        case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff() if not is_state(node):
            parts = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
            return ConnectiveRoot(node, tuple(_first(c, index) for c in parts))
    return SignalRoot(_signal(node, index))


def _root(node: ir.Tree, index: Index, first=_first) -> Root:
    """The root of ``node``, its leaves' operators made by ``first``."""
    match node:
        case ir.Leaf(formula=phi):
            return first(phi, index)
        case ir.Parallel(children=kids):
            return ParallelRoot(node, tuple(_root(c, index, first) for c in kids))
        case ir.Timeout(child=kid):
            return TimeoutRoot(node, _root(kid, index, first))
    raise _Unsupported(node)


def build_root(tree: ir.Tree, names: Sequence[str]) -> Root | None:
    """The float root of ``tree`` over rows of floats in ``names`` order (``step(k, row)``
    for k = 1, 2, …), or ``None`` where an operator has no float form (see above)."""
    if tree_has_past(tree):              # past operators: tbtc.online.past_float's roots
        return None
    try:
        return _root(tree, _Index({name: i for i, name in enumerate(names)}))
    except _Unsupported:
        return None
