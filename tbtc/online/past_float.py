"""One stream of past-time operators on Python floats: O(1) amortized per sample.

A *pure-past* formula (past operators and connectives over state formulas, no future
operator inside) has, at every real position p, a value that depends on samples 0 … p
only: it is final the moment sample p arrives.  Here it is one chain of float operators,
each giving its value at the newest position (``push``) and keeping its values::

    state formula           the generated float function of :mod:`tbtc.online.compile`
    not/and/or/->/<->       the connective on the operands' new values
    Y φ                     φ one position back (−∞ at position 0)
    O/H[a,b] φ              a monotone deque (Lemire) over φ at p − b … p − a: O(1) amortized
    O/H[a,∞) φ              a running extremum of φ at 0 … p − a
    φ S[a,b] ψ              min(H[0,a−1] φ, (min(φ S ψ, O[0,b−a] ψ)) a positions back), the
                            recursion S[p] = max(ψ[p], min(φ[p], S[p−1])) cut by a once
                            (max and min select, so the identity is exact)

It enters the float engine (:mod:`tbtc.online.scalar_root`) as a signal of ``d = 1`` whose
positions are all real: a pure-past formula past the end is not ρ(φ, ε) (its windows still
see the real samples), so this path takes only the trees that read its real positions —
a leaf formula (or par/timeout of them) whose pure-past subformulas sit under connectives
and an unbounded F/G at the top (``G (req -> O[0, 5] ack)``), or at the top themselves.
Any other tree with past operators runs on the numpy engine (:mod:`tbtc.online.past`).
An unbounded F/G over a pure-past formula (``G (req -> O[0, 5] ack)``) is printed as one
generated function instead (:mod:`tbtc.online.past_fused`: the same comparisons, no call per
operator, O(windows) memory).
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from tbtc import ir
from tbtc.online import scalar as _scalar
from tbtc.online import scalar_root as sr
from tbtc.online.compile import is_state, compile_atom
from tbtc.online.past_fused import FoldPastRoot
from tbtc.online.scalar import COMBINE, ConnectiveSignal, Row, Signal
from tbtc.semantics import formula_children, has_past, tree_has_past

__all__ = ["build_root", "build_past_root", "pure_past", "PastSignal"]

INF = math.inf
_FUTURE = (ir.Next, ir.Eventually, ir.Always, ir.Until, ir.Release)


def pure_past(phi: ir.Formula) -> bool:
    """Past operators and connectives over state formulas only (iterative)."""
    stack = [phi]
    while stack:
        node = stack.pop()
        if isinstance(node, _FUTURE):
            return False
        if not is_state(node):
            stack.extend(formula_children(node))
    return True


class _Op:
    """Value at the newest position p (``push``, once per sample); ``vals`` holds those at
    positions ``base …``, the newest ``keep`` at least (what its readers look back: a
    reader at p − a sets it to a + 1), and drops the older ones as it goes (amortized
    O(1)), but for the root, which its signal's reader releases (:class:`PastSignal`)."""

    def __init__(self) -> None:
        self.vals: list[float] = []
        self.base, self.keep, self.held = 0, 1, False

    def push(self, p: int, row: Row) -> float:
        vals = self.vals
        if self.base + len(vals) > p:           # shared: already pushed for p
            return vals[p - self.base]
        v = self.value(p, row)
        vals.append(v)
        if not self.held and len(vals) > 2 * self.keep + _scalar.SLACK:
            dead = len(vals) - self.keep
            del vals[:dead]
            self.base += dead
        return v

    def at(self, q: int) -> float:
        return self.vals[q - self.base]

    def reads(self, kid: "_Op", a: int) -> "_Op":
        """``kid``, which this operator reads ``a`` positions back."""
        kid.keep = max(kid.keep, a + 1)
        return kid


class _Atom(_Op):
    def __init__(self, f) -> None:
        super().__init__()
        self.value = lambda p, row: f(row)


class _Conn(_Op):
    def __init__(self, node: ir.Formula, kids: tuple[_Op, ...]) -> None:
        super().__init__()
        self.f, self.kids = COMBINE[type(node)], kids

    def value(self, p: int, row: Row) -> float:
        return self.f(*[c.push(p, row) for c in self.kids])


class _Window:
    """max (or min) of the values pushed at positions ≥ p − w + 1 (a monotone deque)."""

    def __init__(self, w: int, is_max: bool) -> None:
        self.w, self.is_max = w, is_max
        self.pos: deque[int] = deque()
        self.val: deque[float] = deque()

    def push(self, q: int, x: float) -> None:
        val, pos = self.val, self.pos
        if self.is_max:
            while val and val[-1] <= x:
                val.pop()
                pos.pop()
        else:
            while val and val[-1] >= x:
                val.pop()
                pos.pop()
        val.append(x)
        pos.append(q)

    def at(self, p: int) -> float:
        """The extremum over positions p − w + 1 … p (those pushed); the identity if none."""
        pos, val = self.pos, self.val
        while pos and pos[0] <= p - self.w:
            pos.popleft()
            val.popleft()
        return val[0] if val else (-INF if self.is_max else INF)


class _Shift(_Op):
    def __init__(self, kid: _Op, a: int) -> None:
        super().__init__()
        self.kid, self.a = self.reads(kid, a), a

    def value(self, p: int, row: Row) -> float:
        self.kid.push(p, row)
        return self.kid.at(p - self.a) if p >= self.a else -INF


class _PastWindow(_Op):
    """O/H[a,b] φ: the extremum of φ at max(0, p − b) … p − a."""

    def __init__(self, kid: _Op, a: int, b: int, is_max: bool) -> None:
        super().__init__()
        self.kid, self.a = self.reads(kid, a), a
        self.win = _Window(b - a + 1, is_max)

    def value(self, p: int, row: Row) -> float:
        self.kid.push(p, row)
        q = p - self.a
        if q < 0:
            return self.win.at(q)
        self.win.push(q, self.kid.at(q))
        return self.win.at(q)


class _Prefix(_Op):
    """O/H[a,∞) φ: the extremum of φ at 0 … p − a."""

    def __init__(self, kid: _Op, a: int, is_max: bool) -> None:
        super().__init__()
        self.kid, self.a, self.is_max = self.reads(kid, a), a, is_max
        self.acc = -INF if is_max else INF

    def value(self, p: int, row: Row) -> float:
        self.kid.push(p, row)
        q = p - self.a
        if q >= 0:
            x, acc = self.kid.at(q), self.acc
            self.acc = (x if x > acc else acc) if self.is_max else (x if x < acc else acc)
        return self.acc


class _Since(_Op):
    """φ S[a,b] ψ (b may be ∞), see the module docstring."""

    def __init__(self, phi: _Op, psi: _Op, a: int, b: int | None) -> None:
        super().__init__()
        self.phi, self.psi, self.a = phi, psi, a
        self.s = -INF                                      # φ S[0,∞) ψ at p − 1
        self.once = None if b is None else _Window(b - a + 1, True)
        self.head = _Window(a, False) if a > 0 else None   # H[0,a−1] φ
        self.part: list[float] = []                       # the newest a + 1 at least

    def value(self, p: int, row: Row) -> float:
        x, y = self.phi.push(p, row), self.psi.push(p, row)
        s = self.s
        s = x if x < s else s
        self.s = s = y if y > s else s
        if self.once is not None:
            self.once.push(p, y)
            o = self.once.at(p)
            s = o if o < s else s
        if self.head is None:
            return s
        part = self.part
        part.append(s)
        if len(part) > 2 * self.a + 2 + _scalar.SLACK:
            del part[:len(part) - self.a - 1]
        self.head.push(p, x)
        if p < self.a:
            return -INF
        h, s = self.head.at(p), part[-1 - self.a]
        return h if h < s else s


def _op(node: ir.Formula, index, memo: dict) -> _Op:
    hit = memo.get(id(node))
    if hit is not None:
        return hit[1]
    if is_state(node):
        op: _Op = _Atom(compile_atom(node, 1, index))
    else:
        match node:
            case ir.Not(arg=a):
                op = _Conn(node, (_op(a, index, memo),))
            case ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                op = _Conn(node, (_op(node.left, index, memo), _op(node.right, index, memo)))
            case ir.Previous(arg=a):
                op = _Shift(_op(a, index, memo), 1)
            case ir.Once(arg=a) | ir.Historically(arg=a):
                kid, is_max = _op(a, index, memo), isinstance(node, ir.Once)
                op = _Prefix(kid, node.lo, is_max) if node.hi is None else \
                    _PastWindow(kid, node.lo, node.hi, is_max)
            case ir.Since():
                op = _Since(_op(node.left, index, memo), _op(node.right, index, memo),
                            node.lo, node.hi)
            case _:
                raise TypeError(f"not a pure-past node: {type(node).__name__}")
    memo[id(node)] = (node, op)
    return op


class PastSignal(Signal):
    """A pure-past formula as a signal of the float engine: every real position final at once
    (``d = 1``); nothing is claimed past the end (see the module docstring)."""

    releasable = True

    def __init__(self, node: ir.Formula, index) -> None:
        super().__init__(node)
        self.op = _op(node, index, {})
        self.op.held = True                    # released by the reader of this signal
        self.fin = self.op.vals                # the operator's own list: no copy

    def step(self, k: int, row: Row) -> None:
        self.op.push(k - 1, row)
        self.end = k

    def release(self, p: int) -> None:
        op = self.op                           # the operator's own readers look back too
        op_p = min(p, op.base + len(op.vals) - op.keep)
        dead = op_p - op.base
        if dead > _scalar.SLACK and 2 * dead > len(op.vals):
            del op.vals[:dead]
            op.base += dead
        self.base = op.base


# --------------------------------------------------------------------- construction
class _No(Exception):
    """No float form: the numpy engine runs the tree."""


def _signal(node: ir.Formula, index) -> Signal:
    """A signal read at real positions only."""
    if not has_past(node):
        try:
            return sr._signal(node, index)
        except sr._Unsupported:
            raise _No from None
    if pure_past(node):
        return PastSignal(node, index)
    if isinstance(node, (ir.Not, ir.And, ir.Or, ir.Implies, ir.Iff)):
        kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
        return ConnectiveSignal(node, tuple(_signal(c, index) for c in kids))
    raise _No


def _first(node: ir.Formula, index):
    if not has_past(node):
        return sr._first(node, index)
    match node:
        case ir.Eventually(hi=None) | ir.Always(hi=None) if sr.nested_windows(node) is None:
            if pure_past(node.arg):             # one generated function per sample
                return FoldPastRoot(node, index)
            return sr.WindowRoot(node, _signal(node.arg, index))
        case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff() if not pure_past(node):
            kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
            return sr.ConnectiveRoot(node, tuple(_first(c, index) for c in kids))
    if pure_past(node):
        return sr.SignalRoot(PastSignal(node, index))
    raise _No


def _root(node: ir.Tree, index):
    match node:
        case ir.Leaf(formula=phi):
            return _first(phi, index)
        case ir.Parallel(children=kids):
            return sr.ParallelRoot(node, tuple(_root(c, index) for c in kids))
        case ir.Timeout(child=kid):
            return sr.TimeoutRoot(node, _root(kid, index))
    raise _No


def build_past_root(tree: ir.Tree, names: Sequence[str]):
    """The float root of a tree with past operators, or ``None`` (the numpy engine)."""
    try:
        return _root(tree, sr._Index({name: i for i, name in enumerate(names)}))
    except (_No, sr._Unsupported):
        return None


def build_root(tree: ir.Tree, names: Sequence[str]):
    """:func:`tbtc.online.scalar_root.build_root`, and this module's roots for past operators."""
    if tree_has_past(tree):
        return build_past_root(tree, names)
    return sr.build_root(tree, names)
