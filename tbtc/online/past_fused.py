"""One stream of ``G φ`` / ``F φ`` over a pure-past φ as one generated function per sample.

``G (req -> O[0, 5] ack)`` is the usual past-time property: a running extremum (the root,
position 0 read over a prefix) of a pure-past formula (:mod:`tbtc.online.past_float`) whose
value at the newest position is final at once.  :mod:`tbtc.online.past_float` steps it as a
chain of objects, one method call per operator and sample; here the chain is printed once
as straight-line Python (the way :mod:`tbtc.online.compile` prints state formulas), so a
sample costs the arithmetic and the deque operations alone::

    state formula     its generated float function (a comparison of signals and numbers
                      is written inline: float subtraction cannot raise)
    not/and/or/...    ``b if b < a else a`` — ``min(a, b)``'s own choice, as
                      :data:`tbtc.online.scalar.COMBINE` makes it
    Y φ               the value kept from the sample before (−∞ at position 0)
    O/H[a,b] φ        a monotone deque of (value, position) over φ delayed by a: at most one
                      position leaves the window per sample, so an ``if``, not a loop
    O/H[a,∞) φ        a running extremum of φ delayed by a
    φ S[a,b] ψ        :class:`tbtc.online.past_float._Since`'s recursion, its part kept a
                      positions (a delay line, not the whole history)

The comparisons are those of :mod:`tbtc.online.past_float`, in the same order, so every
value is the same float.  The state lives in one :class:`PastState` (floats and deques),
read from it every sample, so :mod:`tbtc.online.state` saves and restores it as any
operator's.  Memory: O(window lengths), not O(samples).
"""
from __future__ import annotations

import math
from collections import deque

from tbtc import ir
from tbtc.online.compile import _PREDICATE, compile_atom, is_state
from tbtc.online.scalar_root import WindowRoot
from tbtc.semantics import formula_children

__all__ = ["PastState", "FoldPastRoot"]

INF = math.inf
# min(a, b) and max(a, b) as CPython picks: the first argument unless the second is smaller
# (larger); the past operators' own comparisons are written out where they are used
_CHOOSE = {"min": "{b} if {b} < {a} else {a}", "max": "{b} if {b} > {a} else {a}"}
_LOGIC = {ir.And: ("min", False), ir.Or: ("max", False), ir.Implies: ("max", True)}


class PastState:
    """The fields of one generated step: ``f`` its floats, ``q<i>`` its deques.  The step
    holds these very containers, so setting a field (a restore, :mod:`tbtc.online.state`)
    refills the container in place."""

    def __init__(self) -> None:
        self.f: list[float] = []

    def __setattr__(self, name: str, value) -> None:
        old = self.__dict__.get(name)
        if type(old) is deque and isinstance(value, deque):
            old.clear()
            old.extend(value)
        elif type(old) is list and isinstance(value, list):
            old[:] = value
        else:
            object.__setattr__(self, name, value)


class _Writer:
    """Prints the step of a pure-past formula, node by node, children first."""

    def __init__(self, index) -> None:
        self.index, self.state = index, PastState()
        self.scope: dict = {"_INF": INF, "_f": self.state.f}
        self.lines: list[str] = []
        self.names: dict[int, str] = {}

    def bind(self, value) -> str:
        name = f"_c{len(self.scope)}"
        self.scope[name] = value
        return name

    def field(self, kind: str, init) -> str:
        """A state field: ``q`` a new deque (``init``: ignored), ``f`` a float ``init``."""
        if kind == "f":
            self.state.f.append(init)
            return f"_f[{len(self.state.f) - 1}]"
        name = f"q{len(vars(self.state))}"
        setattr(self.state, name, deque())
        self.scope[name] = getattr(self.state, name)
        return name

    def emit(self, text: str) -> None:
        self.lines.append("    " + text)

    def value(self, node: ir.Formula) -> str:
        """The local that holds ``node``'s value at position p (iterative, shared once)."""
        stack = [(node, False)]
        while stack:
            n, ready = stack.pop()
            if id(n) in self.names:
                continue
            kids = () if is_state(n) else formula_children(n)
            if ready or not kids:
                self.names[id(n)] = self._node(n, [self.names[id(c)] for c in kids])
                continue
            stack.append((n, True))
            stack.extend((c, False) for c in kids if id(c) not in self.names)
        return self.names[id(node)]

    def _node(self, node: ir.Formula, args: list[str]) -> str:
        out = f"v{len(self.names)}"
        if is_state(node):
            self.emit(f"{out} = {self._atom(node)}")
            return out
        match node:
            case ir.Not():
                self.emit(f"{out} = -{args[0]}")
            case ir.And() | ir.Or() | ir.Implies():
                how, neg = _LOGIC[type(node)]
                a = args[0]
                if neg:
                    self.emit(f"n{out} = -{a}")
                    a = f"n{out}"
                self.emit(f"{out} = " + _CHOOSE[how].format(a=a, b=args[1]))
            case ir.Iff():
                x, y = args
                self.emit(f"l{out} = {x} if {x} > -{y} else -{y}")   # max(-y, x)
                self.emit(f"r{out} = {y} if {y} > -{x} else -{x}")   # max(-x, y)
                self.emit(f"{out} = l{out} if l{out} < r{out} else r{out}")
            case ir.Previous():
                last = self.field("f", -INF)
                self.emit(f"{out} = {last}")
                self.emit(f"{last} = {args[0]}")
            case ir.Once() | ir.Historically():
                self._window(node, args[0], out, isinstance(node, ir.Once))
            case ir.Since():
                self._since(node, args[0], args[1], out)
            case _:
                raise TypeError(f"not a pure-past node: {type(node).__name__}")
        return out

    def _atom(self, node: ir.Formula) -> str:
        match node:
            case ir.Compare(left=ir.Var() | ir.Num() as l, right=ir.Var() | ir.Num() as r):
                return _PREDICATE[node.op].format(self._leaf(l), self._leaf(r))
        return f"{self.bind(compile_atom(node, 1, self.index))}(row)"

    def _leaf(self, e: ir.Var | ir.Num) -> str:
        return f"row[{self.index[e.name]}]" if isinstance(e, ir.Var) else self.bind(float(e.value))

    def _delay(self, x: str, a: int, out: str) -> str:
        """``x`` a positions back, in ``out`` (valid when p ≥ a): a deque of a + 1 values."""
        line = self.field("q", deque())
        self.emit(f"{line}.append({x})")
        self.emit(f"{out} = {line}.popleft() if p >= {a} else 0.0")
        return out

    def _push(self, x: str, at: str, w: int, is_max: bool, out: str, pad: str = "") -> None:
        """Push value ``x`` at position ``at`` into a monotone window of w positions (its
        extremum in ``out``): :class:`tbtc.online.past_float._Window`'s comparisons."""
        vals, pos = self.field("q", deque()), self.field("q", deque())
        cmp = "<=" if is_max else ">="
        for text in (f"while {vals} and {vals}[-1] {cmp} {x}:", f"    {vals}.pop()",
                     f"    {pos}.pop()", f"{vals}.append({x})", f"{pos}.append({at})",
                     f"if {pos}[0] <= {at} - {w}:", f"    {pos}.popleft()",
                     f"    {vals}.popleft()", f"{out} = {vals}[0]"):
            self.emit(pad + text)

    def _window(self, node: ir.Once | ir.Historically, x: str, out: str, is_max: bool) -> None:
        a, ident = node.lo, "-_INF" if is_max else "_INF"
        pad = ""
        if a:
            x = self._delay(x, a, f"d{out}")
            self.emit(f"if p < {a}:")
            self.emit(f"    {out} = {ident}")
            self.emit("else:")
            pad = "    "
        if node.hi is None:
            acc = self.field("f", -INF if is_max else INF)
            cmp = ">" if is_max else "<"
            self.emit(pad + f"{out} = {acc}")
            self.emit(pad + f"if {x} {cmp} {out}:")
            self.emit(pad + f"    {acc} = {out} = {x}")
        else:
            self._push(x, "p" if not a else f"(p - {a})", node.hi - a + 1, is_max, out, pad)

    def _since(self, node: ir.Since, x: str, y: str, out: str) -> None:
        a, b = node.lo, node.hi
        s = self.field("f", -INF)
        self.emit(f"{out} = {s}")
        self.emit(f"if {x} < {out}:")
        self.emit(f"    {out} = {x}")
        self.emit(f"if {y} > {out}:")
        self.emit(f"    {out} = {y}")
        self.emit(f"{s} = {out}")
        if b is not None:
            self._push(y, "p", b - a + 1, True, f"o{out}")
            self.emit(f"if o{out} < {out}:")
            self.emit(f"    {out} = o{out}")
        if a:
            self._push(x, "p", a, False, f"h{out}")            # H[0, a − 1] φ
            part = self._delay(out, a, f"s{out}")
            self.emit(f"{out} = -_INF if p < {a} else h{out} if h{out} < {part} else {part}")


class FoldPastRoot(WindowRoot):
    """``G[a,∞) φ`` / ``F[a,∞) φ`` over a pure-past φ at position 0: the extremum ``acc`` of
    φ at positions a … k − 1, each final when its sample arrives (see the module
    docstring).  A :class:`~tbtc.online.scalar_root.WindowRoot` to the interval rules."""

    engine = "float, generated past step"      # its state's fields are not past_float's

    def __init__(self, node: ir.Eventually | ir.Always, index) -> None:
        self.node, self.hi, self.settle = node, None, None
        self.always = isinstance(node, ir.Always)
        w = _Writer(index)
        acc = w.field("f", INF if self.always else -INF)        # _f[0]: the root's value
        v = w.value(node.arg)
        self.state = w.state
        cmp = "<" if self.always else ">"
        fold = [f"    if {v} {cmp} {acc}:", f"        {acc} = {v}", f"        return {v}",
                f"    return {acc}"]
        if node.lo:
            fold = [f"    if p < {node.lo}:", f"        return {acc}"] + fold
        source = "def step(k, row):\n    p = k - 1\n" + "\n".join(w.lines + fold) + "\n"
        exec(compile(source, "<tbtc.online.past_fused>", "exec"), w.scope)  # noqa: S102 - ours
        self.step = w.scope["step"]
        self.source = source

    @property
    def acc(self) -> float:
        return self.state.f[0]

    def first(self, k: int) -> float:
        return self.state.f[0]
