"""Lower a spec's tree to a standalone Python module (numpy only, no tbtc import).

The module has ``robustness(trace) -> float`` (offline, exact per LANGUAGE.md
§6) and a ``Monitor`` class (``update(sample) -> float``, ``value``,
``reset()``).  The tree is unrolled into one small function per IR node; every
function computes ρ on an absolute segment [lo, hi] by the rule of §6 for its
node and memoizes it, exactly as :mod:`tbtc.eval.reference` does.  Atoms
(comparisons and bool signals) are vectorized: their values on every sample
are computed once with numpy.  Equal sub-formulas (by value) share a function.

Unbounded F, G and U and fallback are emitted as recursions over the segment
start (ρ(F φ, [l,u]) = max(ρ(φ, [l,u]), ρ(F φ, [l+1,u])), −∞ on the empty
segment; G with min and +∞), so all the segments that end at one sample cost
O(k) together instead of O(k²).  The monitor keeps, across updates, only the
values read on segments that end before their parent's (seq's first child,
repeat, timeout; ``ev.keep``); the rest of the memo holds segments that end at
the newest sample and is cleared at each update.  A seq, fallback or par of
such operators at the root thus costs O(k) per update.  A seq whose first child's value
is fixed after K samples (a leaf of horizon K − 1, a timeout) tries only the first K splits
one by one; the later ones are min(that value, a running max of the rest over its
start), so a chain of such children (the ship-deck approach, seq(aligned, G[0, 10] hold,
facing)) costs O(K) per segment, not O(length).  A root whose value is fixed after H + 1
samples (a leaf with a bounded formula of horizon H, a timeout) stops computing then.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real\\ntbt main = seq(G[0, 1] x > 0, F x < 0)")
>>> ns = {}
>>> exec(generate_python(spec), ns)
>>> ns["robustness"]({"x": [1.0, 2.0, -3.0]})
1.0
>>> mon = ns["Monitor"]()
>>> [mon.update({"x": v}) for v in (1.0, 2.0, -3.0)]
[-inf, -inf, 1.0]
"""
from __future__ import annotations

import functools
import math

from tbtc import ir
from tbtc.codegen._prelude import PRELUDE, RUNTIME, rules_source, sample_rules_source
from tbtc.codegen.literals import docstring
from tbtc.eval.facts import horizon
from tbtc.eval.nan import message_parts, predicates
from tbtc.limits import refuse_for_target

__all__ = ["generate_python"]

_ARITH = {ir.ArithOp.ADD: "np.add", ir.ArithOp.SUB: "np.subtract",
          ir.ArithOp.MUL: "np.multiply", ir.ArithOp.DIV: "np.divide",
          ir.ArithOp.POW: "np.power"}
_FUNCS = {ir.Func.ABS: "np.abs", ir.Func.SQRT: "np.sqrt", ir.Func.EXP: "np.exp",
          ir.Func.LOG: "np.log", ir.Func.SIN: "np.sin", ir.Func.COS: "np.cos",
          ir.Func.TAN: "np.tan", ir.Func.ATAN2: "np.arctan2", ir.Func.DEG: "np.degrees",
          ir.Func.RAD: "np.radians", ir.Func.MIN: "np.minimum", ir.Func.MAX: "np.maximum",
          ir.Func.HYPOT: "np.hypot"}
# ρ(e1 ~ e2) from a = e1, b = e2 (LANGUAGE.md §6)
_PREDICATE = {ir.Cmp.GT: "np.subtract({a}, {b})", ir.Cmp.GE: "np.subtract({a}, {b})",
              ir.Cmp.LT: "np.subtract({b}, {a})", ir.Cmp.LE: "np.subtract({b}, {a})",
              ir.Cmp.EQ: "np.negative(np.abs(np.subtract({a}, {b})))",
              ir.Cmp.NE: "np.abs(np.subtract({a}, {b}))"}


def _float(v: float) -> str:
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INF" if v > 0 else "-INF"
    return repr(float(v))


class _Emitter:
    """Collects the generated functions; one per distinct node."""

    def __init__(self) -> None:
        self.atoms: list[str] = []
        self.atom_of: dict[ir.Formula, int] = {}
        self.defs: list[str] = []
        self.names: dict[tuple[str, object], str] = {}
        self.used: set[str] = set()

    def fresh(self, prefix: str) -> str:
        return f"{prefix}{len(self.defs)}"

    def memo(self, kind: str, node: object, make) -> str:
        key = (kind, node)
        if key not in self.names:
            self.names[key] = make()
        return self.names[key]

    def atom(self, text: str) -> int:
        self.atoms.append(text)
        return len(self.atoms) - 1


def _memoized(name: str, body: str, comment: str, empty_is_one: bool) -> str:
    """A function of (ev, lo, hi) caching ``body`` under (name, lo, hi)."""
    norm = "    if lo > hi:\n        lo, hi = 0, -1\n" if empty_is_one else ""
    return (f"def {name}(ev, lo, hi):\n    # {comment}\n{norm}"
            f"    key = ({name!r}, lo, hi)\n    v = ev.memo.get(key)\n    if v is None:\n"
            f"        v = ev.memo[key] = {body}\n    return v\n")


def _short(node: object, limit: int = 70) -> str:
    text = type(node).__name__
    label = getattr(node, "label", None)
    return text + (f" {label}" if label else "")


# --------------------------------------------------------------------- expressions
@functools.singledispatch
def _expr(node: ir.Expr, em: _Emitter) -> str:
    raise TypeError(f"not an expression node: {type(node).__name__}")


@_expr.register
def _(node: ir.Num, em: _Emitter) -> str:
    return f"np.float64({_float(node.value)})"


@_expr.register
def _(node: ir.Var, em: _Emitter) -> str:
    em.used.add(node.name)
    return f"C[{node.name!r}]"


@_expr.register
def _(node: ir.Neg, em: _Emitter) -> str:
    return f"np.negative({_expr(node.arg, em)})"


@_expr.register
def _(node: ir.BinOp, em: _Emitter) -> str:
    return f"{_ARITH[node.op]}({_expr(node.left, em)}, {_expr(node.right, em)})"


@_expr.register
def _(node: ir.Call, em: _Emitter) -> str:
    args = [_expr(a, em) for a in node.args]
    if node.func in (ir.Func.MIN, ir.Func.MAX, ir.Func.HYPOT):
        out = args[0]
        for a in args[1:]:                      # left fold, as functools.reduce
            out = f"{_FUNCS[node.func]}({out}, {a})"
        return out
    return f"{_FUNCS[node.func]}({', '.join(args)})"


# --------------------------------------------------------------------- formulas
@functools.singledispatch
def _formula(node: ir.Formula, em: _Emitter) -> str:
    raise TypeError(f"not a formula node: {type(node).__name__}")


def _atom_function(em: _Emitter, node: ir.Formula, text: str) -> str:
    k = em.atom(text)
    em.atom_of.setdefault(node, k)
    name = em.fresh("f")
    em.defs.append(f"def {name}(ev, lo, hi):\n    # {type(node).__name__}: atom {k}\n"
                   f"    return -INF if lo > hi else ev.p[{k}][lo]\n")
    return name


def _define(em: _Emitter, node: object, prefix: str, body: str, empty_is_one: bool) -> str:
    name = em.fresh(prefix)
    em.defs.append(_memoized(name, body, _short(node), empty_is_one))
    return name


@_formula.register
def _(node: ir.BoolConst, em: _Emitter) -> str:
    name = em.fresh("f")
    em.defs.append(f"def {name}(ev, lo, hi):\n    return {'INF' if node.value else '-INF'}\n")
    return name


@_formula.register
def _(node: ir.BoolVar, em: _Emitter) -> str:
    em.used.add(node.name)
    return _atom_function(em, node, f"np.subtract(np.multiply(2.0, C[{node.name!r}]), 1.0)")


@_formula.register
def _(node: ir.Compare, em: _Emitter) -> str:
    text = _PREDICATE[node.op].format(a=_expr(node.left, em), b=_expr(node.right, em))
    return _atom_function(em, node, text)


def _sub(node: ir.Formula, em: _Emitter) -> str:
    return em.memo("f", node, lambda: _formula(node, em))


@_formula.register
def _(node: ir.Not, em: _Emitter) -> str:
    return _define(em, node, "f", f"-{_sub(node.arg, em)}(ev, lo, hi)", True)


def _binary(template: str):
    def emit(node, em: _Emitter) -> str:
        a, b = _sub(node.left, em), _sub(node.right, em)
        return _define(em, node, "f", template.format(a=f"{a}(ev, lo, hi)",
                                                      b=f"{b}(ev, lo, hi)"), True)
    return emit


_formula.register(ir.And, _binary("_min2({a}, {b})"))
_formula.register(ir.Or, _binary("_max2({a}, {b})"))
_formula.register(ir.Implies, _binary("_max2(-{a}, {b})"))
_formula.register(ir.Iff, _binary("(lambda a, b: _min2(_max2(-a, b), _max2(-b, a)))({a}, {b})"))


@_formula.register
def _(node: ir.Next, em: _Emitter) -> str:
    return _define(em, node, "f", f"{_sub(node.arg, em)}(ev, lo + 1, hi)", True)


def _suffix_call(em: _Emitter, node: ir.Formula, kind: str, body: str, lo: int,
                 empty: str) -> str:
    """The function of an unbounded operator: a recursion over the suffix start
    (``body`` with ``{name}``), shifted by ``lo`` when the window starts past 0."""
    def make() -> str:
        name = em.fresh("f")
        em.defs.append(f"def {name}(ev, lo, hi):\n    # {kind}: recursion over the suffix "
                       f"start\n    return {body.format(name=repr(name))}\n")
        return name

    key = node.arg if isinstance(node, (ir.Eventually, ir.Always)) else (node.left, node.right)
    tail = em.memo(kind, key, make)
    if lo == 0:
        return tail
    name = em.fresh("f")
    em.defs.append(f"def {name}(ev, lo, hi):\n    # {_short(node)}[{lo}, inf]\n"
                   f"    return {tail}(ev, lo + {lo}, hi) if lo <= hi else {empty}\n")
    return name


def _window(reduce: str):
    def emit(node, em: _Emitter) -> str:
        a = _sub(node.arg, em)
        if node.hi is None:                     # O(1) amortized per (start, end)
            best, empty = ("_max2", "-INF") if reduce == "_max" else ("_min2", "INF")
            return _suffix_call(em, node, f"{type(node).__name__}[0, inf]",
                                f"_suffix({{name}}, {a}, {best}, ev, lo, hi, {empty})",
                                node.lo, empty)
        body = (f"{reduce}({a}(ev, lo + i, hi) for i in "
                f"_positions({node.lo}, {node.hi!r}, hi - lo + 1))")
        return _define(em, node, "f", body, True)
    return emit


_formula.register(ir.Eventually, _window("_max"))
_formula.register(ir.Always, _window("_min"))


@_formula.register
def _(node: ir.Until, em: _Emitter) -> str:
    a, b = _sub(node.left, em), _sub(node.right, em)
    if node.hi is None:
        tail = _suffix_call(em, ir.Until(0, None, node.left, node.right), "Until[0, inf]",
                            f"_until_suffix({{name}}, {a}, {b}, ev, lo, hi)", 0, "-INF")
        if node.lo == 0:
            return tail
        return _define(em, node, "f", f"_until_from({a}, {tail}, ev, lo, hi, {node.lo})", True)
    return _define(em, node, "f", f"_until({a}, {b}, ev, lo, hi, {node.lo}, {node.hi!r})", True)


# --------------------------------------------------------------------- trees
@functools.singledispatch
def _tree(node: ir.Tree, em: _Emitter) -> str:
    raise TypeError(f"not a tree node: {type(node).__name__}")


def _subtree(node: ir.Tree, em: _Emitter) -> str:
    return em.memo("t", node, lambda: _tree(node, em))


def _kept(node: ir.Tree, em: _Emitter) -> str:
    """``node``'s function through ``ev.keep``: for reads on segments that end before
    their parent's (seq's first child, repeat, timeout), kept across monitor updates."""
    def make() -> str:
        child = _subtree(node, em)
        name = em.fresh("k")
        em.defs.append(f"def {name}(ev, lo, hi):\n    # {_short(node)}, kept\n"
                       f"    key = ({name!r}, lo, hi)\n    v = ev.keep.get(key)\n"
                       f"    if v is None:\n        v = ev.keep[key] = {child}(ev, lo, hi)\n"
                       f"    return v\n")
        return name
    return em.memo("k", node, make)


@_tree.register
def _(node: ir.Leaf, em: _Emitter) -> str:
    return _sub(node.formula, em)


@_tree.register
def _(node: ir.Sequence, em: _Emitter) -> str:
    kids = [_kept(c, em) for c in node.children[:-1]] + [_subtree(node.children[-1], em)]
    rest = kids[-1]
    for child, first in reversed(list(zip(node.children, kids[:-1]))):   # nests to the right
        k = _freeze(child)
        if k is None:
            rest = _define(em, node, "t", f"_seq({first}, {rest}, ev, lo, hi)", False)
        else:           # T1's value is fixed after k samples: the later splits are one max
            name = em.fresh("s")
            rest = _define(em, node, "t", f"_seq_fixed({first}, {rest}, {k}, {name!r}, ev, lo, "
                           "hi)", False)
    return rest


@_tree.register
def _(node: ir.Fallback, em: _Emitter) -> str:
    kids = ", ".join(f"{_subtree(c, em)}(ev, lo, hi)" for c in node.children)
    item = em.fresh("t") + "_at"
    em.defs.append(f"def {item}(ev, lo, hi):\n    # max_j ρ(Tj, [lo, hi])\n"
                   f"    return _max(({kids},))\n")
    name = em.fresh("t")
    em.defs.append(f"def {name}(ev, lo, hi):\n    # {_short(node)}: max over the start, "
                   f"as a recursion over it\n"
                   f"    return _suffix({name!r}, {item}, _max2, ev, lo, hi, -INF)\n")
    return name


@_tree.register
def _(node: ir.Parallel, em: _Emitter) -> str:
    values = ", ".join(f"{_subtree(c, em)}(ev, lo, hi)" for c in node.children)
    return _define(em, node, "t", f"_par({node.m}, ({values},))", False)


@_tree.register
def _(node: ir.Timeout, em: _Emitter) -> str:
    child = _kept(node.child, em)
    name = em.fresh("t")
    em.defs.append(f"def {name}(ev, lo, hi):\n    # Timeout[{node.t}]\n"
                   f"    return {child}(ev, lo, min(hi, lo + {node.t - 1}))\n")
    return name


@_tree.register
def _(node: ir.Repeat, em: _Emitter) -> str:
    child = _kept(node.child, em)
    power = em.fresh("t") + "_pow"
    em.defs.append(
        f"def {power}(ev, k, lo, hi):\n"
        f"    # T^0 = +inf on the empty segment, -inf otherwise; T^k = seq(T, T^(k-1))\n"
        f"    if k == 0:\n        return INF if lo > hi else -INF\n"
        f"    key = ({power!r}, k, lo, hi)\n    v = ev.memo.get(key)\n    if v is None:\n"
        f"        v = ev.memo[key] = _seq({child}, lambda ev, l, u: {power}(ev, k - 1, l, u), "
        f"ev, lo, hi)\n    return v\n")
    body = (f"_max({power}(ev, k, lo, hi) for k in "
            f"_repeat_counts({node.lo}, {node.hi!r}, lo, hi))")
    return _define(em, node, "t", body, False)


# --------------------------------------------------------------------- the module
@functools.singledispatch
def _freeze(node: ir.Tree) -> int | None:
    """k such that ρ(T, [0, u]) = ρ(T, [0, k−1]) for every u ≥ k − 1, if known."""
    return None


@_freeze.register
def _(node: ir.Leaf) -> int | None:
    h = horizon(node.formula)
    return None if h is None else h + 1


@_freeze.register
def _(node: ir.Timeout) -> int | None:
    inner = _freeze(node.child)
    return node.t if inner is None else min(node.t, inner)


@_freeze.register
def _(node: ir.Parallel) -> int | None:
    ks = [_freeze(c) for c in node.children]
    return None if any(k is None for k in ks) else max(ks)  # type: ignore[type-var]


def _nan_checks(tree: ir.Tree, em: _Emitter) -> tuple[tuple[int, str, str], ...]:
    """(atom, text before the sample, text after) of each predicate, in the order of the
    NaN rule (:mod:`tbtc.eval.nan`), so the module raises tbtc's own message."""
    return tuple((em.atom_of[a],) + message_parts(a) for a in predicates(tree))


def generate_python(spec: ir.Spec, tree: str | None = None) -> str:
    """The source of a standalone module evaluating ``spec.tree(tree)`` (numpy only).

    Exports ``SIGNALS`` (declared, in order), ``USED`` (read by the tree),
    ``robustness(trace, length=None) -> float``, ``Monitor`` and ``NanPredicateError``
    (a ``ValueError``: a predicate NaN at a sample, tbtc's message).
    """
    name = tree or spec.default_tree_name()
    root_node = spec.tree(name)
    refuse_for_target("python", root_node, name)
    em = _Emitter()
    root = _subtree(root_node, em)
    atoms = ",\n        ".join(em.atoms)
    freeze = _freeze(root_node)
    header = (docstring(f"ρ of TBT `{name}` from {spec.file or 'a spec'}, generated by tbtc; "
                        "do not edit.\n\nLANGUAGE.md §6: robustness(trace) offline, Monitor "
                        "online (after k updates,\nits value is ρ of the k-sample prefix).\n")
              + "\nfrom __future__ import annotations\n")
    consts = (f"__all__ = ['SIGNALS', 'USED', 'robustness', 'Monitor', 'NanPredicateError']\n\n"
              f"SIGNALS = {tuple(spec.signal_names)!r}\n"
              f"USED = {tuple(sorted(em.used))!r}\n"
              f"RULES = {rules_source(spec.signals)}\n"
              f"N_ATOMS = {len(em.atoms)}\nFREEZE = {freeze!r}\n"
              f"NAN_CHECKS = {_nan_checks(root_node, em)!r}\n")
    atom_fn = ("\n\ndef _atoms(C):\n    \"\"\"ρ of every atom on each sample of C "
               "(arrays or one sample's scalars).\"\"\"\n"
               f"    return [\n        {atoms}{',' if em.atoms else ''}\n    ]\n")
    body = "\n\n".join(em.defs)
    return (header + PRELUDE + "\n\n" + sample_rules_source() + "\n\n" + consts + atom_fn +
            "\n\n" + body + f"\n\nROOT = {root}\n" + RUNTIME)
