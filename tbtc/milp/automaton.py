"""A TBT at a robustness level δ as a nondeterministic automaton over samples.

Satisfaction at level δ (ρ(T, σ) ≥ δ, δ finite) is Boolean: every operator of
LANGUAGE.md §6 combines its operands by min, max or an order statistic, so
ρ ≥ δ holds exactly when the Boolean reading holds with each NNF atom p read as
[ρ(p) ≥ δ].  That reading is a regular language of finite words whose letters
are the atoms' truth values at a sample, recognised by the automaton built here
(one machine per tree node, composed as the operators compose languages):

* a formula leaf runs *formula progression* (Bacchus & Kabanza): a state is a
  set of obligations (NNF formulas, all of which must hold from the next
  sample on); a letter rewrites each obligation into a disjunction of such sets
  (F[0,b] φ → φ-now or F[0,b−1] φ-next; G[0,b] φ → φ-now and G[0,b−1] φ-next;
  U and its negation, release, likewise), and a segment may end in a state
  whose obligations all hold on the empty suffix (:func:`holds_on_empty`) —
  which is how windows are cut at a segment's end;
* ``seq`` is concatenation (the first child nonempty, the second possibly
  empty), ``fallback`` a wait of any length then one child on the rest,
  ``par[M]`` the product of its children counting the accepting ones,
  ``timeout[t]`` a counter of the first t samples, ``repeat[a,b]`` a counter of
  nonempty pieces (T^k needs exactly k nonempty pieces, so a bound past the
  trace's length counts as the length: exact, not an approximation).

Nondeterminism is kept, not determinised: a shortest path through the product
of a finite-state model's cells and these states (:mod:`tbtc.milp.finite`)
minimises over the choices, which is exactly the MILP's search.  The number of
states depends on the tree (windows, counters, ``par`` products), not on the
trace; :class:`TooLarge` is raised past a budget so that a caller can take
another method instead.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterable

from tbtc import ir
from tbtc.passes import negate, nnf

__all__ = ["TreeAutomaton", "TooLarge", "holds_on_empty", "atoms_of", "is_propositional"]

Conj = frozenset          # a conjunction of obligations
Dnf = tuple               # a disjunction of conjunctions; () is false, (frozenset(),) true
TRUE: Dnf = (frozenset(),)
FALSE: Dnf = ()
PENDING = "pending"       # a child that starts with the next sample
DEAD = "dead"             # a par child with no run left
MAX_TERMS = 256


class TooLarge(Exception):
    """The automaton of a tree exceeds a state or branching budget."""


def holds_on_empty(phi: ir.Formula) -> bool:
    """Whether ρ(φ) ≥ δ on the empty trace, for NNF φ and any finite δ (LANGUAGE.md §6:
    predicates −∞ and their negations +∞; unbounded windows range over nothing)."""
    match phi:
        case ir.BoolConst(value=v):
            return v
        case ir.BoolVar() | ir.Compare():
            return False
        case ir.Not(arg=ir.BoolVar() | ir.Compare()):
            return True
        case ir.Not(arg=ir.Until() as u):
            return not holds_on_empty(u)
        case ir.And(left=a, right=b):
            return holds_on_empty(a) and holds_on_empty(b)
        case ir.Or(left=a, right=b):
            return holds_on_empty(a) or holds_on_empty(b)
        case ir.Next(arg=a):
            return holds_on_empty(a)
        case ir.Eventually(hi=None) | ir.Until(hi=None):
            return False
        case ir.Always(hi=None):
            return True
        case ir.Eventually(arg=a) | ir.Always(arg=a):
            return holds_on_empty(a)
        case ir.Until(lo=lo, left=a, right=b):
            return holds_on_empty(b) and (lo == 0 or holds_on_empty(a))
    raise TypeError(f"not an NNF formula: {type(phi).__name__}")


def is_propositional(phi: ir.Formula) -> bool:
    """Whether φ reads one sample only (no X, F, G, U)."""
    match phi:
        case ir.BoolConst() | ir.BoolVar() | ir.Compare():
            return True
        case ir.Not(arg=a):
            return is_propositional(a)
        case ir.And(left=a, right=b) | ir.Or(left=a, right=b):
            return is_propositional(a) and is_propositional(b)
    return False


def atoms_of(tree: ir.Tree) -> list[ir.Formula]:
    """The letters' questions: every maximal propositional NNF subformula of the leaves
    (an obstacle test ``not (at(2, 2) or at(3, 2) …)`` is one question, not one per
    obstacle), including those that negating an until's operands makes; each once."""
    seen: dict[ir.Formula, None] = {}

    def formula(phi: ir.Formula) -> None:
        if isinstance(phi, ir.BoolConst):
            return
        if is_propositional(phi):
            seen.setdefault(phi)
            return
        match phi:
            case ir.Not(arg=ir.Until(left=a, right=b)):
                for part in (a, b, negate(a), negate(b)):
                    formula(part)
            case ir.And(left=a, right=b) | ir.Or(left=a, right=b) | ir.Until(left=a, right=b):
                formula(a)
                formula(b)
            case ir.Next(arg=a) | ir.Eventually(arg=a) | ir.Always(arg=a):
                formula(a)

    def walk(node: ir.Tree) -> None:
        match node:
            case ir.Leaf(formula=f):
                formula(nnf(f))
            case ir.Sequence(children=kids) | ir.Fallback(children=kids) | \
                    ir.Parallel(children=kids):
                for k in kids:
                    walk(k)
            case ir.Timeout(child=k) | ir.Repeat(child=k):
                walk(k)
    walk(tree)
    return list(seen)


# --------------------------------------------------------------------- DNF algebra
# Obligations are interned formulas, named by small ints, so that states and memo keys
# hash in O(1) whatever the formulas' size.
def _prune(terms: Iterable[Conj]) -> Dnf:
    """Distinct terms without those that contain another (absorption)."""
    unique = sorted(set(terms), key=len)
    if len(unique) > MAX_TERMS:
        raise TooLarge(f"a sample leaves more than {MAX_TERMS} alternatives")
    kept: list[Conj] = []
    for t in unique:
        if not any(k <= t for k in kept):
            kept.append(t)
    return tuple(kept)


def _or(a: Dnf, b: Dnf) -> Dnf:
    return _prune((*a, *b))


def _and(a: Dnf, b: Dnf) -> Dnf:
    if not a or not b:
        return FALSE
    return _prune(x | y for x in a for y in b)


# --------------------------------------------------------------------- formulas
class _Progression:
    """prog(φ, letter): the obligations for the next sample, as a DNF, memoised.

    ``table[letter, j]`` says whether the j-th of ``atoms`` reaches δ under ``letter``.
    """

    def __init__(self, atoms: list[ir.Formula], table) -> None:
        self.formulas: list[ir.Formula] = []
        self.ids: dict[ir.Formula, int] = {}
        self.atom_column: dict[int, int] = {}
        for j, a in enumerate(atoms):
            self.atom_column[self.intern(a)] = j
        self.table = table
        self.memo: dict[tuple[int, int], Dnf] = {}
        self._empty: dict[int, bool] = {}

    def intern(self, phi: ir.Formula) -> int:
        i = self.ids.get(phi)
        if i is None:
            i = self.ids[phi] = len(self.formulas)
            self.formulas.append(phi)
        return i

    def later(self, phi: ir.Formula) -> Dnf:
        """φ as an obligation from the next sample on."""
        if isinstance(phi, ir.BoolConst):
            return TRUE if phi.value else FALSE
        return (frozenset((self.intern(phi),)),)

    def empty(self, i: int) -> bool:
        out = self._empty.get(i)
        if out is None:
            out = self._empty[i] = holds_on_empty(self.formulas[i])
        return out

    def __call__(self, i: int, letter: int) -> Dnf:
        key = (i, letter)
        out = self.memo.get(key)
        if out is None:
            out = self.memo[key] = self._prog(self.formulas[i], i, letter)
        return out

    def sub(self, phi: ir.Formula, letter: int) -> Dnf:
        return self(self.intern(phi), letter)

    def conj(self, term: Conj, letter: int) -> Dnf:
        out = TRUE
        for i in term:
            out = _and(out, self(i, letter))
            if not out:
                break
        return out

    def _prog(self, phi: ir.Formula, i: int, letter: int) -> Dnf:
        column = self.atom_column.get(i)
        if column is not None:
            return TRUE if self.table[letter, column] else FALSE
        sub, later = self.sub, self.later
        match phi:
            case ir.BoolConst(value=v):
                return TRUE if v else FALSE
            case ir.And(left=a, right=b):
                return _and(sub(a, letter), sub(b, letter))
            case ir.Or(left=a, right=b):
                return _or(sub(a, letter), sub(b, letter))
            case ir.Next(arg=a):
                return later(a)
            case ir.Eventually(lo=lo, hi=hi, arg=a):
                if lo > 0:
                    return later(ir.Eventually(lo - 1, _dec(hi), a))
                rest = later(ir.Eventually(0, _dec(hi), a)) if hi is None or hi > 0 else FALSE
                return _or(sub(a, letter), rest)
            case ir.Always(lo=lo, hi=hi, arg=a):
                if lo > 0:
                    return later(ir.Always(lo - 1, _dec(hi), a))
                rest = later(ir.Always(0, _dec(hi), a)) if hi is None or hi > 0 else TRUE
                return _and(sub(a, letter), rest)
            case ir.Until(lo=lo, hi=hi, left=a, right=b):
                if lo > 0:
                    return _and(sub(a, letter), later(ir.Until(lo - 1, _dec(hi), a, b)))
                if hi is not None and hi == 0:
                    return sub(b, letter)
                return _or(sub(b, letter),
                           _and(sub(a, letter), later(ir.Until(0, _dec(hi), a, b))))
            case ir.Not(arg=ir.Until(lo=lo, hi=hi, left=a, right=b)):
                # release: for every i in the window, not b at i or not a somewhere before i
                na, nb = negate(a), negate(b)
                if lo > 0:
                    return _or(sub(na, letter), later(ir.Not(ir.Until(lo - 1, _dec(hi), a, b))))
                rest = _or(sub(na, letter), later(ir.Not(ir.Until(0, _dec(hi), a, b)))) \
                    if hi is None or hi > 0 else TRUE
                return _and(sub(nb, letter), rest)
        raise TypeError(f"not an NNF formula: {type(phi).__name__}")


def _dec(hi: int | None) -> int | None:
    return None if hi is None else hi - 1


# --------------------------------------------------------------------- trees
class _Machine:
    """A tree node's language of nonempty segments: ``init`` states (before the
    segment's first sample), ``step`` (the states after one more sample), ``accept``
    (the segment may end here; asked only of states that ``step`` returned) and
    ``empty`` (the node's value on the empty segment is ≥ δ)."""

    empty: bool

    def init(self) -> list:
        raise NotImplementedError

    def step(self, state, letter: int) -> list:
        raise NotImplementedError

    def accept(self, state) -> bool:
        raise NotImplementedError


class _LeafMachine(_Machine):
    def __init__(self, phi: ir.Formula, prog: _Progression) -> None:
        self.phi, self.prog = phi, prog
        self.empty = holds_on_empty(phi)

    def init(self) -> list:
        return list(self.prog.later(self.phi))

    def step(self, state: Conj, letter: int) -> list:
        return list(self.prog.conj(state, letter))

    def accept(self, state: Conj) -> bool:
        return all(self.prog.empty(i) for i in state)


class _SeqMachine(_Machine):
    """seq(A, B): A on a nonempty prefix, then B on the rest (possibly empty)."""

    def __init__(self, a: _Machine, b: _Machine) -> None:
        self.a, self.b = a, b
        self.empty = False

    def init(self) -> list:
        return [(0, s) for s in self.a.init()]

    def step(self, state, letter: int) -> list:
        part, s = state
        if part == 1:
            starts = self.b.init() if s == PENDING else [s]
            return [(1, t) for s0 in starts for t in self.b.step(s0, letter)]
        out = []
        for t in self.a.step(s, letter):
            out.append((0, t))
            if self.a.accept(t):
                out.append((1, PENDING))
        return out

    def accept(self, state) -> bool:
        part, s = state
        if part == 1:
            return s != PENDING and self.b.accept(s)
        return self.a.accept(s) and self.b.empty


class _FallbackMachine(_Machine):
    """fallback(T1..Tk): any child on a nonempty suffix of the segment."""

    WAIT = ("wait",)

    def __init__(self, kids: list[_Machine]) -> None:
        self.kids = kids
        self.empty = False

    def init(self) -> list:
        return [self.WAIT]

    def step(self, state, letter: int) -> list:
        if state == self.WAIT:
            out = [self.WAIT]
            for j, kid in enumerate(self.kids):
                out.extend((j, t) for s0 in kid.init() for t in kid.step(s0, letter))
            return out
        j, s = state
        return [(j, t) for t in self.kids[j].step(s, letter)]

    def accept(self, state) -> bool:
        return state != self.WAIT and self.kids[state[0]].accept(state[1])


class _ParMachine(_Machine):
    """par[M](T1..Tk): every child on the same segment, at least M of them accepting."""

    def __init__(self, m: int, kids: list[_Machine]) -> None:
        self.m, self.kids = m, kids
        self.empty = sum(k.empty for k in kids) >= m

    def _alive(self, states: tuple) -> bool:
        return sum(s != DEAD for s in states) >= self.m

    def init(self) -> list:
        options = [k.init() or [DEAD] for k in self.kids]
        return [s for s in itertools.product(*options) if self._alive(s)]

    def step(self, state: tuple, letter: int) -> list:
        options = [[DEAD] if s == DEAD else (k.step(s, letter) or [DEAD])
                   for k, s in zip(self.kids, state)]
        count = 1
        for o in options:
            count *= len(o)
        if count > MAX_TERMS:
            raise TooLarge(f"par[{self.m}] of {len(self.kids)} children branches {count} ways")
        return [s for s in itertools.product(*options) if self._alive(s)]

    def accept(self, state: tuple) -> bool:
        return sum(s != DEAD and k.accept(s) for k, s in zip(self.kids, state)) >= self.m


class _TimeoutMachine(_Machine):
    """timeout[t](T): T on the first min(t, length) samples; the rest is free."""

    DONE = ("done",)

    def __init__(self, t: int, kid: _Machine) -> None:
        self.t, self.kid = t, kid
        self.empty = kid.empty

    def init(self) -> list:
        return [(0, s) for s in self.kid.init()]

    def step(self, state, letter: int) -> list:
        if state == self.DONE:
            return [self.DONE]
        k, s = state
        nxt = self.kid.step(s, letter)
        if k + 1 < self.t:
            return [(k + 1, u) for u in nxt]
        return [self.DONE] if any(self.kid.accept(u) for u in nxt) else []

    def accept(self, state) -> bool:
        return state == self.DONE or self.kid.accept(state[1])


class _RepeatMachine(_Machine):
    """repeat[a,b](T): k ∈ [max(a, 1), b] nonempty pieces of T (on a nonempty segment).

    The piece count saturates where it stops mattering: at ``a`` when no upper bound
    can be reached (b = inf, or b at least the trace's length)."""

    def __init__(self, lo: int, hi: int | None, kid: _Machine) -> None:
        self.lo, self.hi, self.kid = lo, hi, kid
        self.empty = lo == 0
        self.cap = max(lo, 1) if hi is None else hi

    def init(self) -> list:
        return [] if self.hi == 0 else [(1, s) for s in self.kid.init()]

    def step(self, state, letter: int) -> list:
        k, s = state
        starts = self.kid.init() if s == PENDING else [s]
        out = []
        for s0 in starts:
            for u in self.kid.step(s0, letter):
                out.append((k, u))
                if self.kid.accept(u) and (self.hi is None or k < self.hi):
                    out.append((min(k + 1, self.cap), PENDING))
        return out

    def accept(self, state) -> bool:
        k, s = state
        return s != PENDING and k >= self.lo and self.kid.accept(s)


class TreeAutomaton:
    """The automaton of ``tree`` at a level δ over traces of ``length`` samples.

    A letter is an int naming one valuation of the NNF ``atoms`` (:func:`atoms_of`):
    ``table[letter, j]`` says whether atom j reaches δ.  States are numbered as
    :meth:`explore` meets them; state 0 is the start (before the first sample).
    """

    def __init__(self, tree: ir.Tree, length: int, atoms: list[ir.Formula], table,
                 max_states: int = 20000) -> None:
        self.prog = _Progression(atoms, table)
        self.length = length
        self.max_states = max_states
        self.root = self._build(tree)

    def _build(self, node: ir.Tree) -> _Machine:
        match node:
            case ir.Leaf(formula=f):
                return _LeafMachine(nnf(f), self.prog)
            case ir.Sequence(children=kids):
                machines = [self._build(k) for k in kids]
                out = machines[-1]
                for m in reversed(machines[:-1]):
                    out = _SeqMachine(m, out)
                return out
            case ir.Fallback(children=kids):
                return _FallbackMachine([self._build(k) for k in kids])
            case ir.Parallel(m=m, children=kids):
                return _ParMachine(m, [self._build(k) for k in kids])
            case ir.Timeout(t=t, child=k):
                return _TimeoutMachine(t, self._build(k))
            case ir.Repeat(lo=lo, hi=hi, child=k):
                if hi is not None and hi >= self.length:
                    hi = None            # k pieces need k samples: a bound never reached
                return _RepeatMachine(lo, hi, self._build(k))
        raise TypeError(f"not a tree node: {type(node).__name__}")

    def explore(self, letters: Iterable[int]) -> tuple[list[dict[int, tuple[int, ...]]],
                                                         list[bool]]:
        """Every state reachable under ``letters`` (any order of them): the transitions
        ``edges[q][letter] = successor states`` and whether each state accepts.  State 0
        is the start; it never accepts (the trace is not empty)."""
        letters = tuple(letters)
        START = ("start",)
        index: dict[object, int] = {START: 0}
        states: list[object] = [START]
        edges: list[dict[int, tuple[int, ...]]] = []
        accepting: list[bool] = [False]
        root = self.root
        inits = root.init()
        q = 0
        while q < len(states):
            state = states[q]
            out: dict[int, tuple[int, ...]] = {}
            for letter in letters:
                if state is START:
                    nxt = [t for s0 in inits for t in root.step(s0, letter)]
                else:
                    nxt = root.step(state, letter)
                ids = []
                for t in nxt:
                    j = index.get(t)
                    if j is None:
                        if len(states) >= self.max_states:
                            raise TooLarge(f"the tree's automaton has more than "
                                           f"{self.max_states} states")
                        j = index[t] = len(states)
                        states.append(t)
                        accepting.append(root.accept(t))
                    ids.append(j)
                out[letter] = tuple(sorted(set(ids)))
            edges.append(out)
            q += 1
        return edges, accepting
