"""Pure-past formulas as one generated step per sample, for one stream and for a batch.

A *pure-past* formula (past operators and connectives over state formulas, no future
operator inside) has, at every real position p, a value that depends on samples 0 … p
only: it is final the moment sample p arrives.  Its step — the value at the newest
position — is written once per operator, :data:`STEPS` (keyed by IR type), and printed
as straight-line Python (as :mod:`tbtc.online.compile` prints state formulas) in two
spellings: Python floats for one stream (:class:`_Float`), numpy arrays over a cohort's
streams for a batch (:class:`_Numpy`).  A sample costs the arithmetic and the state
updates alone, no call per operator::

    state formula     its generated function (floats: a comparison of signals and numbers
                      inline, float subtraction cannot raise)
    not/and/or/...    :data:`tbtc.online.compile.LOGIC`, min and max written as ``min(a,
                      b)``'s own choice, ``b if b < a else a`` (floats), ``np.minimum``
    Y φ               the value kept from the sample before (−∞ at position 0)
    O/H[a,b] φ        the extremum of φ delayed by a over the last b − a + 1 positions:
                      floats a monotone deque (Lemire; one position leaves per sample, so
                      an ``if``), arrays a ring of rows reduced (O(b − a) per stream)
    O/H[a,∞) φ        a running extremum of φ delayed by a
    φ S[a,b] ψ        min(H[0,a−1] φ, (min(φ S ψ, O[0,b−a] ψ)) a positions back), the
                      recursion S[p] = max(ψ[p], min(φ[p], S[p−1])) cut by a once (max and
                      min select, so the identity is exact); its part kept a positions

Uses: :class:`FoldPastRoot`, ``G φ`` / ``F φ`` over a pure-past φ (``G (req -> O[0, 5]
ack)``, the usual past-time property) or ``G/F[a,b]`` over a state formula at the root, with
the fold of the root written into the same function; :func:`past_step`, the float step alone (:class:`tbtc.online.past_float.PastSignal`);
:class:`PastStep`, the numpy step as an operator of :mod:`tbtc.online.past`.  The float
state lives in one :class:`PastState` (floats and deques), the numpy state in the
operator's own arrays (streams on the last axis), so :mod:`tbtc.online.state` saves and
restores either as any operator's.  Memory: O(window lengths), not O(samples).
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from tbtc import ir
from tbtc.online.compile import _PREDICATE, LOGIC, compile_atom, is_state
from tbtc.online.formula import FormulaOp, Row
from tbtc.semantics import empty_robustness, formula_children

__all__ = ["PastState", "FoldPastRoot", "PastStep", "STEPS", "past_step", "pure_past",
           "window_step"]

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
    """Prints the step of a pure-past formula, node by node, children first.  A spelling
    (subclass) writes the primitives the steps use: ``atom(node)`` (an expression of a
    state formula's value), ``choose(how, a, b)`` (of min(a, b), how ``_fmin``, or max),
    ``narrow(out, x, is_max, pad, also)`` (out = max(out, x) or min, ``also`` set too),
    ``field(init)`` (a new state field, one value per stream: its name), ``store(name, x)``
    (x may be a view, or a float), ``delay(x, a, out)`` (x a positions back, valid when
    p ≥ a) and ``window(x, at, w, is_max, out, pad)`` (push x at position ``at``; ``out`` the
    extremum of those pushed at ``at − w + 1 … at``, the identity for none)."""

    def __init__(self) -> None:
        self.scope: dict = {"_INF": INF}
        self.lines: list[str] = []
        self.names: dict[int, str] = {}

    def bind(self, value) -> str:
        name = f"_c{len(self.scope)}"
        self.scope[name] = value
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
            self.emit(f"{out} = {self.atom(node)}")
        elif type(node) in STEPS:
            STEPS[type(node)](self, node, args, out)
        else:
            raise TypeError(f"not a pure-past node: {type(node).__name__}")
        return out

    def connective(self, node: ir.Formula, args: list[str], out: str) -> str:
        """:data:`~tbtc.online.compile.LOGIC`'s text of the connective, its ``_fmin`` and
        ``_fmax`` written by :meth:`choose` (an operand that is not a local is assigned
        first: a float choice reads each operand twice)."""
        temps: list[str] = []

        def local(x: str) -> str:
            if x.isidentifier():
                return x
            temps.append(f"{out}_{len(temps)}")
            self.emit(f"{temps[-1]} = {x}")
            return temps[-1]

        def choose(how: str):
            return lambda a, b: _Text(self.choose(how, local(a), local(b)))
        text = LOGIC[type(node)].format(*(f"_{i}" for i in range(len(args))))
        scope = {"_fmin": choose("_fmin"), "_fmax": choose("_fmax")}
        scope.update((f"_{i}", _Text(a)) for i, a in enumerate(args))
        return eval(text, scope)                    # noqa: S307 - our own table, our names


class _Float(_Writer):
    """Python floats, one stream: fields in a :class:`PastState` bound by name."""

    def __init__(self, index) -> None:
        super().__init__()
        self.index, self.state = index, PastState()
        self.scope["_f"] = self.state.f

    def atom(self, node: ir.Formula) -> str:
        match node:
            case ir.Compare(left=ir.Var() | ir.Num() as l, right=ir.Var() | ir.Num() as r):
                return _PREDICATE[node.op].format(self._leaf(l), self._leaf(r))
        return f"{self.bind(compile_atom(node, 1, self.index))}(row)"

    def _leaf(self, e: ir.Var | ir.Num) -> str:
        return f"row[{self.index[e.name]}]" if isinstance(e, ir.Var) else self.bind(float(e.value))

    def choose(self, how: str, a: str, b: str) -> str:
        # min(a, b) and max(a, b) as CPython picks: a unless b is smaller (larger)
        return f"({b} if {b} {'<' if how == '_fmin' else '>'} {a} else {a})"

    def narrow(self, out: str, x: str, is_max: bool, pad: str = "", also: str = "") -> None:
        self.emit(pad + f"if {x} {'>' if is_max else '<'} {out}:")
        self.emit(pad + f"    {also + ' = ' if also else ''}{out} = {x}")

    def field(self, init: float) -> str:
        self.state.f.append(init)
        return f"_f[{len(self.state.f) - 1}]"

    def store(self, name: str, x: str, pad: str = "") -> None:
        self.emit(pad + f"{name} = {x}")

    def _deque(self) -> str:
        name = f"q{len(vars(self.state))}"
        setattr(self.state, name, deque())
        self.scope[name] = getattr(self.state, name)
        return name

    def delay(self, x: str, a: int, out: str) -> str:
        line = self._deque()                        # a + 1 values once p ≥ a
        self.emit(f"{line}.append({x})")
        self.emit(f"{out} = {line}.popleft() if p >= {a} else 0.0")
        return out

    def window(self, x: str, at: str, w: int, is_max: bool, out: str, pad: str = "") -> None:
        vals, pos = self._deque(), self._deque()    # a monotone deque of (value, position)
        cmp = "<=" if is_max else ">="
        for text in (f"while {vals} and {vals}[-1] {cmp} {x}:", f"    {vals}.pop()",
                     f"    {pos}.pop()", f"{vals}.append({x})", f"{pos}.append({at})",
                     f"if {pos}[0] <= {at} - {w}:", f"    {pos}.popleft()",
                     f"    {vals}.popleft()", f"{out} = {vals}[0]"):
            self.emit(pad + text)


class _Numpy(_Writer):
    """numpy arrays over ``n`` streams: fields are the operator's arrays, read through the
    step's third argument ``s`` (so a copy of the operator steps its own)."""

    def __init__(self, op: "PastStep", n: int) -> None:
        super().__init__()
        self.op, self.n = op, n
        self.scope.update(_min=np.minimum, _max=np.maximum, _own=_own,
                          _rmax=np.maximum.reduce, _rmin=np.minimum.reduce)
        self.count = 0

    def _array(self, shape: tuple[int, ...], init: float) -> str:
        name = f"f{self.count}"
        self.count += 1
        setattr(self.op, name, np.full(shape, init))
        return f"s.{name}"

    def atom(self, node: ir.Formula) -> str:
        return f"{self.bind(compile_atom(node, self.n))}(row)"

    def choose(self, how: str, a: str, b: str) -> str:
        return f"{'_min' if how == '_fmin' else '_max'}({a}, {b})"

    def narrow(self, out: str, x: str, is_max: bool, pad: str = "", also: str = "") -> None:
        self.emit(pad + f"{also + ' = ' if also else ''}{out} = "
                  f"{'_max' if is_max else '_min'}({out}, {x})")

    def field(self, init: float) -> str:
        return self._array((self.n,), init)

    def store(self, name: str, x: str, pad: str = "") -> None:
        self.emit(pad + f"{name} = _own({x}, {self.n})")

    def delay(self, x: str, a: int, out: str) -> str:
        ring = self._array((a + 1, self.n), -INF)   # position q in row q mod (a + 1)
        self.emit(f"{ring}[p % {a + 1}] = {x}")
        self.emit(f"{out} = {ring}[(p - {a}) % {a + 1}]")
        return out

    def window(self, x: str, at: str, w: int, is_max: bool, out: str, pad: str = "") -> None:
        ring = self._array((w, self.n), -INF if is_max else INF)
        self.emit(pad + f"{ring}[{at} % {w}] = {x}")
        self.emit(pad + f"{out} = {'_rmax' if is_max else '_rmin'}({ring}, 0)")


def _own(x, n: int) -> np.ndarray:
    """A field's own copy of a value, one per stream (a ring's row is a view; at n = 1 an
    atom is a float, and a constant is one for all): fields keep streams on their last axis,
    the rule a stream's state rests on (:mod:`tbtc.online.streams`)."""
    return np.full(n, x, dtype=np.float64)


# ----------------------------------------------------------------- the steps, per operator
def _connective(w: _Writer, node: ir.Formula, args: list[str], out: str) -> None:
    w.emit(f"{out} = {w.connective(node, args, out)}")


def _previous(w: _Writer, node: ir.Previous, args: list[str], out: str) -> None:
    last = w.field(-INF)
    w.emit(f"{out} = {last}")
    w.store(last, args[0])


def _past_window(w: _Writer, node: ir.Once | ir.Historically, args: list[str], out: str) -> None:
    a, x, is_max = node.lo, args[0], isinstance(node, ir.Once)
    pad = ""
    if a:
        x = w.delay(x, a, f"d{out}")
        w.emit(f"if p < {a}:")
        w.emit(f"    {out} = {'-_INF' if is_max else '_INF'}")
        w.emit("else:")
        pad = "    "
    if node.hi is None:
        acc = w.field(-INF if is_max else INF)
        w.emit(pad + f"{out} = {acc}")
        w.narrow(out, x, is_max, pad, also=acc)
    else:
        w.window(x, "p" if not a else f"(p - {a})", node.hi - a + 1, is_max, out, pad)


def _since(w: _Writer, node: ir.Since, args: list[str], out: str) -> None:
    (a, b), (x, y) = (node.lo, node.hi), args
    s = w.field(-INF)                                 # φ S[0,∞) ψ at p − 1
    w.emit(f"{out} = {s}")
    w.narrow(out, x, False)
    w.narrow(out, y, True)
    w.store(s, out)
    if b is not None:
        w.window(y, "p", b - a + 1, True, f"o{out}")   # O[0, b − a] ψ
        w.narrow(out, f"o{out}", False)
    if a:
        w.window(x, "p", a, False, f"h{out}")          # H[0, a − 1] φ
        part = w.delay(out, a, f"s{out}")
        w.emit(f"{out} = -_INF if p < {a} else {w.choose('_fmin', part, f'h{out}')}")


STEPS = {ir.Not: _connective, ir.And: _connective, ir.Or: _connective,
         ir.Implies: _connective, ir.Iff: _connective, ir.Previous: _previous,
         ir.Once: _past_window, ir.Historically: _past_window, ir.Since: _since}


def _compiled(w: _Writer, tail: list[str], args: str = "k, row", head: str = "    p = k - 1\n"):
    """The function ``step(args)`` of ``head``, the writer's lines and ``tail``, and its text."""
    source = f"def step({args}):\n{head}" + "\n".join(w.lines + tail) + "\n"
    exec(compile(source, "<tbtc.online.past_fused>", "exec"), w.scope)  # noqa: S102 - ours
    return w.scope["step"], source


def past_step(node: ir.Formula, index):
    """``(step, state, source)``: ``step(k, row)`` is the pure-past ``node``'s value at
    position k − 1 once sample k − 1 (``row``, floats read at ``index[name]``) has arrived,
    called once per k = 1, 2, …; ``state`` its :class:`PastState`."""
    w = _Float(index)
    step, source = _compiled(w, [f"    return {w.value(node)}"])
    return step, w.state, source


def window_step(width: int, is_max: bool):
    """``(step, state)``: ``step(p, x)`` pushes x at position p (p = 0, 1, …) and returns
    the extremum of those pushed at p − width + 1 … p — O/H[0, width − 1]'s step on a
    stream of final values, as :data:`STEPS` writes it (the settling position of a future
    window, :mod:`tbtc.online.future`); ``state`` its :class:`PastState`."""
    w = _Float({})
    w.window("x", "p", width, is_max, "out")
    step, _ = _compiled(w, ["    return out"], "p, x", "")
    return step, w.state


class FoldPastRoot:
    """``G[a,b] φ`` / ``F[a,b] φ`` at position 0 over a φ final when its sample arrives — a
    pure-past φ (b = ∞), or a state formula (b finite too: past a bounded end it is
    ρ(φ, ε) = ±∞, which absorbs the window or is its identity): the extremum ``acc`` of φ at
    positions a … min(b, k − 1), one generated function (see the module docstring); the
    interval rules are :class:`~tbtc.online.scalar_root.WindowRoot`'s."""

    engine = "float, generated past step"      # its state's fields are not WindowRoot's

    def __init__(self, node: ir.Eventually | ir.Always, index) -> None:
        b = node.hi
        if b is not None and not is_state(node.arg):
            raise TypeError("a bounded fold needs a state formula (past the end: ρ(φ, ε))")
        self.node, self.always = node, isinstance(node, ir.Always)
        self.hi = self.settle = None if b is None else b + 1    # final once position b is in
        e = float(empty_robustness(node.arg))
        self.empty = e if b is not None and e == (-INF if self.always else INF) else None
        w = _Float(index)
        acc = w.field(INF if self.always else -INF)        # _f[0]: the root's value
        v = w.value(node.arg)
        self.state = w.state
        ret = acc if self.empty is None else f"({acc} if k >= {self.hi} else {w.bind(e)})"
        fold = [f"    if p < {node.lo}:", f"        return {ret}"] if node.lo else []
        if b is not None:                      # stepped on past b: a sibling has not settled
            fold += [f"    if p > {b}:", f"        return {acc}"]
        fold += [f"    if {v} {'<' if self.always else '>'} {acc}:", f"        {acc} = {v}"]
        fold += [f"        return {v}"] if self.empty is None else []
        self.step, self.source = _compiled(w, fold + [f"    return {ret}"])

    @property
    def acc(self) -> float:
        return self.state.f[0]

    def first(self, k: int) -> float:
        return self.empty if self.empty is not None and k < self.hi else self.state.f[0]


class PastStep(FormulaOp):
    """A pure-past formula over a cohort of ``n`` streams (an operator of
    :mod:`tbtc.online.past` where no reader looks past the end): each position final when
    its sample arrives (``dirty`` 1), the generated numpy step's value."""

    releasable = True

    def __init__(self, node: ir.Formula, n: int) -> None:
        super().__init__(node, n)
        self.empty = float(empty_robustness(node))
        w = _Numpy(self, n)
        self._step, self.source = _compiled(w, [f"    return {w.value(node)}"], "k, row, s")

    def step(self, k: int, row: Row) -> None:
        self.sig.set(k - 1, self._step(k, row, self))
