"""One stream of pure-past formulas as one generated function per sample.

A *pure-past* formula (past operators and connectives over state formulas, no future
operator inside) has, at every real position p, a value that depends on samples 0 … p
only: it is final the moment sample p arrives.  Its step — the value at the newest
position — is printed once as straight-line Python (the way :mod:`tbtc.online.compile`
prints state formulas), so a sample costs the arithmetic and the deque operations alone,
no call per operator::

    state formula     its generated float function (a comparison of signals and numbers
                      is written inline: float subtraction cannot raise)
    not/and/or/...    :data:`tbtc.online.compile.LOGIC`, min and max written as ``min(a,
                      b)``'s own choice, ``b if b < a else a`` (as
                      :data:`tbtc.online.scalar.COMBINE` computes them)
    Y φ               the value kept from the sample before (−∞ at position 0)
    O/H[a,b] φ        a monotone deque (Lemire) of (value, position) over φ delayed by a:
                      at most one position leaves the window per sample, so an ``if``
    O/H[a,∞) φ        a running extremum of φ delayed by a
    φ S[a,b] ψ        min(H[0,a−1] φ, (min(φ S ψ, O[0,b−a] ψ)) a positions back), the
                      recursion S[p] = max(ψ[p], min(φ[p], S[p−1])) cut by a once (max and
                      min select, so the identity is exact); its part kept a positions

Two uses: :class:`FoldPastRoot`, ``G φ`` / ``F φ`` over a pure-past φ (``G (req -> O[0, 5]
ack)``, the usual past-time property) with the fold of the root written into the same
function, and :func:`past_step`, the step alone, for the signal of
:class:`tbtc.online.past_float.PastSignal`.  The state lives in one :class:`PastState`
(floats and deques), read from it every sample, so :mod:`tbtc.online.state` saves and
restores it as any operator's.  Memory: O(window lengths), not O(samples).
"""
from __future__ import annotations

import math
from collections import deque

from tbtc import ir
from tbtc.online.compile import _PREDICATE, LOGIC, compile_atom, is_state
from tbtc.online.scalar_root import WindowRoot
from tbtc.semantics import formula_children

__all__ = ["PastState", "FoldPastRoot", "past_step"]

INF = math.inf
# min(a, b) and max(a, b) as CPython picks: the first argument unless the second is smaller
# (larger); the past operators' own comparisons are written out where they are used
_CHOOSE = {"_fmin": "({b} if {b} < {a} else {a})", "_fmax": "({b} if {b} > {a} else {a})"}


class _Text(str):
    """Source text; ``-x`` of it is the text of its negation."""

    def __neg__(self) -> "_Text":
        return _Text(f"-{self}")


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
            case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                self.emit(f"{out} = {self._connective(node, args, out)}")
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

    def _connective(self, node: ir.Formula, args: list[str], out: str) -> str:
        """:data:`~tbtc.online.compile.LOGIC`'s text of the connective, its ``_fmin`` and
        ``_fmax`` written as :data:`_CHOOSE` (an operand that is not a local is assigned
        first: the choice reads each operand twice)."""
        temps: list[str] = []

        def local(x: str) -> str:
            if x.isidentifier():
                return x
            temps.append(f"{out}_{len(temps)}")
            self.emit(f"{temps[-1]} = {x}")
            return temps[-1]

        def choose(how: str):
            return lambda a, b: _Text(_CHOOSE[how].format(a=local(a), b=local(b)))
        text = LOGIC[type(node)].format(*(f"_{i}" for i in range(len(args))))
        scope = {"_fmin": choose("_fmin"), "_fmax": choose("_fmax")}
        scope.update((f"_{i}", _Text(a)) for i, a in enumerate(args))
        return eval(text, scope)                    # noqa: S307 - our own table, our names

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
        extremum in ``out``): a monotone deque, at most one position leaving per sample."""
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


def _compiled(w: _Writer, tail: list[str]):
    """The function ``step(k, row)`` of the writer's lines and then ``tail``, and its text."""
    source = "def step(k, row):\n    p = k - 1\n" + "\n".join(w.lines + tail) + "\n"
    exec(compile(source, "<tbtc.online.past_fused>", "exec"), w.scope)  # noqa: S102 - ours
    return w.scope["step"], source


def past_step(node: ir.Formula, index):
    """``(step, state, source)``: ``step(k, row)`` is the pure-past ``node``'s value at
    position k − 1 once sample k − 1 (``row``, floats read at ``index[name]``) has arrived,
    called once per k = 1, 2, …; ``state`` its :class:`PastState`."""
    w = _Writer(index)
    step, source = _compiled(w, [f"    return {w.value(node)}"])
    return step, w.state, source


class FoldPastRoot(WindowRoot):
    """``G[a,∞) φ`` / ``F[a,∞) φ`` over a pure-past φ at position 0: the extremum ``acc`` of
    φ at positions a … k − 1, each final when its sample arrives (see the module
    docstring).  A :class:`~tbtc.online.scalar_root.WindowRoot` to the interval rules."""

    engine = "float, generated past step"      # its state's fields are not WindowRoot's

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
        self.step, self.source = _compiled(w, fold)

    @property
    def acc(self) -> float:
        return self.state.f[0]

    def first(self, k: int) -> float:
        return self.state.f[0]
