"""State formulas compiled once over the newest sample: one generated function.

A state formula (predicates under not/and/or/->/<->) is listed children first
(:func:`tbtc.dag.walk`) and printed as one function ``def value(row)``: a subformula
with two parents is assigned once (``let a1 = a0 and a0`` does not double per
level), and no expression nests deeper than Python's parser allows.  The one program has two spellings (:class:`Spelling`):

* ``NUMPY``, for a cohort of N > 1 streams: the row holds ``(N,)`` arrays and the steps
  are the ufuncs of :mod:`tbtc.eval.reference` (``ARITH``, ``FUNCS``).
* ``FLOAT``, for one stream: the row holds Python floats (a numpy call on a 1-element
  array costs about a microsecond, a float operation tens of nanoseconds).  It keeps the
  float64 semantics: + − × / are IEEE either way, ``_fmin``/``_fmax`` propagate NaN as
  ``np.minimum``/``np.maximum`` do, sqrt is correctly rounded in both, the other
  functions are numpy's own on scalars, and whatever Python would raise on (x / 0, pow
  overflow or a negative base, sqrt of a negative) is recomputed by the numpy spelling,
  which returns inf/NaN instead.

The connectives are written once, :data:`LOGIC` (ρ of not/and/or/->/<-> as source over
the operands' ρ); :func:`connective` makes the callables of the temporal engines from it.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.dag import node_fact, walk
from tbtc.online.expr import ARITH, FUNCS
from tbtc.semantics import predicate

__all__ = ["compile_atom", "is_state", "connective", "LOGIC"]

Compiled = Callable[[Mapping[str, object]], object]
Key = Callable[[str], object]         # a signal's name -> its key in a row

# ρ of each connective over its operands' ρ {0}, {1} (LANGUAGE.md §6)
LOGIC: dict[type, str] = {
    ir.Not: "(-{0})", ir.And: "_fmin({0}, {1})", ir.Or: "_fmax({0}, {1})",
    ir.Implies: "_fmax(-{0}, {1})", ir.Iff: "_fmin(_fmax(-{0}, {1}), _fmax(-{1}, {0}))"}


def connective(kind: type, fmin: Callable, fmax: Callable) -> Callable:
    """The connective ``kind`` of :data:`LOGIC` as a function, min and max spelt by
    ``fmin``/``fmax`` (``np.minimum`` for arrays, ``min`` for NaN-free floats)."""
    body = LOGIC[kind].format("a", "b")
    if body in ("_fmin(a, b)", "_fmax(a, b)"):
        return fmin if body.startswith("_fmin") else fmax
    args = "a" if kind is ir.Not else "a, b"
    return eval(f"lambda {args}: {body}", {"_fmin": fmin, "_fmax": fmax})   # noqa: S307 - ours


# On a tie these return b, as np.minimum / np.maximum do: min(0.0, -0.0) is -0.0 in both
# spellings, so atan2(0, min(x, y)) cannot be 0 here and π in numpy.
def _fmin(a: float, b: float) -> float:
    return a if a < b else b if b <= a else math.nan


def _fmax(a: float, b: float) -> float:
    return a if a > b else b if b >= a else math.nan


def _fpow(a: float, b: float) -> float:
    """a ^ b on floats as numpy's power computes it for a constant exponent: b = 0.5 is
    its square root ((−∞)^0.5 is NaN and (−0)^0.5 is −0 there, +∞ and +0 in libm's pow);
    where math raises (a negative base, an overflow) the caller falls back to numpy."""
    return math.sqrt(a) if b == 0.5 else math.pow(a, b)


def _quiet(f: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
    def call(*args):
        with np.errstate(all="ignore"):
            return float(f(*args))
    return call


def _libm_hypot() -> Callable[[float, float], float] | None:
    """The C library's ``hypot`` through ctypes, or ``None``.  numpy's hypot on float64 calls
    that same function, so it gives the offline evaluator's values to the last bit (checked
    here on probes against ``np.hypot``; ``None`` where they differ or no libm loads) at a
    third of the cost of a numpy call on two floats, and sets no floating-point flags."""
    f = None
    for load in (lambda: ctypes.CDLL(None), lambda: ctypes.CDLL(ctypes.util.find_library("m"))):
        try:                # the process's own symbols first: no library search, no subprocess
            f = load().hypot
            break
        except (OSError, AttributeError, TypeError):
            continue
    if f is None:
        return None
    f.restype, f.argtypes = ctypes.c_double, (ctypes.c_double, ctypes.c_double)
    rng = np.random.default_rng(0)
    probes = np.concatenate([rng.standard_normal((256, 2)) * 10.0 ** rng.integers(-8, 8, (256, 2)),
                             [[0.0, -0.0], [3.0, 4.0], [1e308, 1e308], [5e-324, 1e-310],
                              [math.inf, 1.0], [-math.inf, -math.inf], [1e-200, 1e200]]])
    with np.errstate(all="ignore"):
        want = np.hypot(probes[:, 0], probes[:, 1])
    return f if all(f(a, b) == w for (a, b), w in zip(probes.tolist(), want.tolist())) else None


def _hypot(quiet: Callable[..., float]) -> Callable[..., float]:
    """hypot on floats with numpy's values (the offline evaluator's, to the last bit): libm's
    own function where it loads (:func:`_libm_hypot`), else numpy's, called outside
    np.errstate where no argument can overflow it (the common case: 3x faster), else ``quiet``."""
    libm = _libm_hypot()
    if libm is not None:
        return lambda *args: libm(*args) if len(args) == 2 else quiet(*args)
    np_hypot = np.hypot

    def call(*args):
        if len(args) == 2 and -1e300 < args[0] < 1e300 and -1e300 < args[1] < 1e300:
            return float(np_hypot(args[0], args[1]))
        return quiet(*args)
    return call


@dataclass(frozen=True)
class Spelling:
    """How the steps of a state formula are written: for arrays, or for floats."""

    arith: Mapping[ir.ArithOp, str]          # format strings over {0}, {1}
    funcs: Mapping[ir.Func, Callable]
    scope: Mapping[str, object]
    const: Callable[[float], object]


NUMPY = Spelling({op: f"_{op.name.lower()}({{0}}, {{1}})" for op in ir.ArithOp}, FUNCS,
                 {"_fmin": np.minimum, "_fmax": np.maximum,
                  **{f"_{op.name.lower()}": f for op, f in ARITH.items()}}, np.float64)
# one-stream cohorts are stepped outside np.errstate, so numpy calls on floats mute here
FLOAT = Spelling({ir.ArithOp.ADD: "({0} + {1})", ir.ArithOp.SUB: "({0} - {1})",
                  ir.ArithOp.MUL: "({0} * {1})", ir.ArithOp.DIV: "({0} / {1})",
                  ir.ArithOp.POW: "_pow({0}, {1})"},
                 {**{func: _quiet(f) for func, f in FUNCS.items()}, ir.Func.ABS: abs,
                  ir.Func.SQRT: math.sqrt,
                  ir.Func.HYPOT: _hypot(_quiet(FUNCS[ir.Func.HYPOT])),
                  ir.Func.MIN: lambda *a: functools.reduce(_fmin, a),
                  ir.Func.MAX: lambda *a: functools.reduce(_fmax, a)},
                 {"_fmin": _fmin, "_fmax": _fmax, "_pow": _fpow}, float)
# ρ(e1 ~ e2) as a format string of {0} = e1, {1} = e2 (the rule: tbtc.semantics); on
# arrays - and abs are np.subtract and np.abs
_PREDICATE = {op: predicate(op, "{0}", "{1}", sub=lambda a, b: f"({a} - {b})",
                            absolute=lambda d: f"abs({d})", neg=lambda d: f"(-{d})")
              for op in ir.Cmp}


@node_fact
def is_state(phi: ir.Formula) -> bool:
    """No temporal operator: ρ on a non-empty trace depends on its first sample only."""
    match phi:
        case ir.BoolConst() | ir.BoolVar() | ir.Compare():
            return True
        case ir.Not(arg=a):
            return is_state(a)
        case ir.And() | ir.Or() | ir.Implies() | ir.Iff():
            return is_state(phi.left) and is_state(phi.right)
    return False


def _kids(node: ir.Node) -> tuple[ir.Node, ...]:
    match node:
        case ir.Neg(arg=a) | ir.Not(arg=a):
            return (a,)
        case ir.BinOp(left=l, right=r) | ir.Compare(left=l, right=r) | ir.And(left=l, right=r) \
                | ir.Or(left=l, right=r) | ir.Implies(left=l, right=r) | ir.Iff(left=l, right=r):
            return (l, r)
        case ir.Call(args=args):
            return args
    return ()


def _step(node: ir.Node, args: list[str], bind: Callable[[object], str], key: Key,
          spelling: Spelling) -> str:
    match node:
        case ir.Num(value=v):
            return bind(spelling.const(v))
        case ir.BoolConst(value=v):
            return bind(math.inf if v else -math.inf)
        case ir.Var(name=name):
            return f"row[{bind(key(name))}]"
        case ir.BoolVar(name=name):
            return f"(2.0 * row[{bind(key(name))}] - 1.0)"
        case ir.Neg():
            return f"(-{args[0]})"
        case ir.BinOp(op=op):
            return spelling.arith[op].format(*args)
        case ir.Compare(op=op):
            return _PREDICATE[op].format(*args)
        case ir.Call(func=func):
            return f"{bind(spelling.funcs[func])}({', '.join(args)})"
    return LOGIC[type(node)].format(*args)


_NEST = 32      # deeper than this, an expression is assigned (Python's parser stops at ~200)


def _program(atom: ir.Formula, key: Key, spelling: Spelling, fallback: Callable | None):
    """``value(row)``: a node read once is written inside its parent's expression, one
    read twice (a shared subformula) or nested deeper than ``_NEST`` is assigned once;
    with ``fallback``, the rows where float arithmetic raises go to it."""
    order = list(walk(atom))
    parents: dict[int, int] = {}
    for node in order:
        reads = 2 if isinstance(node, ir.Iff) else 1       # iff writes each operand twice
        for c in _kids(node):
            parents[id(c)] = parents.get(id(c), 0) + reads
    scope = dict(spelling.scope, _numpy=fallback)

    def bind(value: object) -> str:
        name = f"_{len(scope)}"
        scope[name] = value
        return name

    pad = " " * (8 if fallback else 4)
    text: dict[int, tuple[str, int]] = {}         # id → (expression or name, its depth)
    lines: list[str] = []
    for node in order:
        args = [text[id(c)] for c in _kids(node)]
        expr = _step(node, [a for a, _ in args], bind, key, spelling)
        depth = 1 + max((d for _, d in args), default=0)
        if node is not atom and (parents[id(node)] > 1 or depth > _NEST):
            lines.append(f"{pad}v{len(lines)} = {expr}")
            expr, depth = f"v{len(lines) - 1}", 0
        text[id(node)] = (expr, depth)
    body = "".join(line + "\n" for line in lines) + f"{pad}return {text[id(atom)][0]}\n"
    source = "def value(row):\n" + (
        "    try:\n" + body + "    except (ArithmeticError, ValueError):\n"
        "        return _numpy(row)\n" if fallback else body)
    exec(compile(source, "<tbtc.online.compile>", "exec"), scope)   # noqa: S102 - ours
    return scope["value"]


def compile_atom(atom: ir.Formula, n: int,
                 index: Mapping[str, int] | None = None) -> Compiled:
    """ρ of a state formula (:func:`is_state`: a predicate, or predicates under
    not/and/or/->/<->) on a trace starting at the newest sample: a float (n = 1, a row
    of floats) or an ``(n,)`` array (a row of arrays).  The row maps signal names to
    values, or with ``index`` is a sequence read at ``index[name]``.  The functions hold
    no state, so a monitor's ``reset()`` reuses them (generating one costs ~50 µs)."""
    return _compiled(atom, n, None if index is None else tuple(index.items()))


@functools.lru_cache(maxsize=4096)
def _compiled(atom: ir.Formula, n: int, index: tuple[tuple[str, int], ...] | None) -> Compiled:
    if n > 1:
        vector = _vector(atom, index)

        def batched(row):
            out = np.empty(n)
            out[:] = vector(row)
            return out
        return batched

    def numpy(row):         # generated on the first row that needs it: most never do
        with np.errstate(all="ignore"):
            return float(_vector(atom, index)(row))
    return _program(atom, _key(index), FLOAT, numpy)


def _key(index: tuple[tuple[str, int], ...] | None) -> Key:
    return (lambda name: name) if index is None else dict(index).__getitem__


@functools.lru_cache(maxsize=4096)
def _vector(atom: ir.Formula, index: tuple[tuple[str, int], ...] | None) -> Compiled:
    """The numpy spelling, whatever the cohort's size (a batch's cohorts have many)."""
    return _program(atom, _key(index), NUMPY, None)
