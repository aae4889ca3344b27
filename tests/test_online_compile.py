"""tbtc.online.compile: the one-stream float closures agree with the numpy closures."""
from __future__ import annotations

import math
import warnings

import numpy as np
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc import ir
from tbtc.online.compile import compile_atom, is_state

VALUES = st.one_of(st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 2.0, -3.0, 1e300, -1e300, 1.7e308, 9e299]),
                   st.floats(-10, 10, allow_nan=False))


def _exprs() -> st.SearchStrategy[ir.Expr]:
    leaves = st.one_of(st.builds(ir.Var, st.sampled_from(["x", "y"])),
                       st.builds(ir.Num, VALUES))

    def extend(sub):
        unary = [f for f in ir.Func if f.value[1] == 1]
        many = [f for f in ir.Func if f.value[1] != 1]
        return st.one_of(
            st.builds(ir.Neg, sub),
            st.builds(ir.BinOp, st.sampled_from(list(ir.ArithOp)), sub, sub),
            st.builds(lambda f, a: ir.Call(f, (a,)), st.sampled_from(unary), sub),
            st.builds(lambda f, a, b: ir.Call(f, (a, b)), st.sampled_from(many), sub, sub))
    return st.recursive(leaves, extend, max_leaves=6)


def agree(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


@settings(max_examples=examples(2000, 200), deadline=None)
@given(st.sampled_from(list(ir.Cmp)), _exprs(), _exprs(), VALUES, VALUES)
def test_online_float_atoms_equal_numpy_atoms(op, left, right, x, y) -> None:
    atom = ir.Compare(op, left, right)
    scalar, vector = compile_atom(atom, 1), compile_atom(atom, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")               # the float path mutes numpy itself
        got = float(scalar({"x": x, "y": y}))
    with np.errstate(all="ignore"):
        want = vector({"x": np.array([x, x]), "y": np.array([y, y])})
    assert agree(got, float(want[0])), (atom, x, y, got, want)


def test_a_half_power_is_numpys_square_root_on_floats_too() -> None:
    # numpy's power reads a constant exponent of 0.5 as sqrt: (-inf)^0.5 is NaN there and
    # (-0)^0.5 is -0, where libm's pow gives +inf and +0 (found by the law above at x = 0)
    log_x = ir.Call(ir.Func.LOG, (ir.Var("x"),))
    for base, x, want in ((log_x, 0.0, math.nan), (ir.Var("x"), -0.0, -0.0)):
        atom = ir.Compare(ir.Cmp.LT, ir.Num(0.0), ir.BinOp(ir.ArithOp.POW, base, ir.Num(0.5)))
        got = compile_atom(atom, 1)({"x": x, "y": 0.0})
        with np.errstate(all="ignore"):
            vec = compile_atom(atom, 2)({"x": np.array([x, x]), "y": np.zeros(2)})
        assert agree(got, float(vec[0])) and agree(got, want)
        assert math.copysign(1.0, got) == math.copysign(1.0, float(vec[0]))


def _states() -> st.SearchStrategy[ir.Formula]:
    atoms = st.one_of(st.builds(ir.Compare, st.sampled_from(list(ir.Cmp)), _exprs(), _exprs()),
                      st.builds(ir.BoolConst, st.booleans()), st.just(ir.BoolVar("b")))
    return st.recursive(atoms, lambda sub: st.one_of(
        st.builds(ir.Not, sub), *(st.builds(c, sub, sub)
                                  for c in (ir.And, ir.Or, ir.Implies, ir.Iff))), max_leaves=5)


@settings(max_examples=examples(1000, 100), deadline=None)
@given(_states(), VALUES, VALUES, st.sampled_from([0.0, 1.0]))
def test_online_float_state_formulas_equal_numpy_state_formulas(phi, x, y, b) -> None:
    assert is_state(phi)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = float(compile_atom(phi, 1)({"x": x, "y": y, "b": b}))
    with np.errstate(all="ignore"):
        want = compile_atom(phi, 2)({"x": np.array([x, x]), "y": np.array([y, y]),
                                     "b": np.array([b, b])})
    assert agree(got, float(want[0])), (phi, x, y, b, got, want)


def test_online_temporal_formulas_are_not_state_formulas() -> None:
    p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    assert is_state(ir.And(p, ir.Not(p)))
    assert not is_state(ir.And(p, ir.Eventually(0, 2, p))) and not is_state(ir.Next(p))


def test_online_bool_atom_is_two_b_minus_one() -> None:
    atom = ir.BoolVar("b")
    assert compile_atom(atom, 1)({"b": 1.0}) == 1.0
    assert compile_atom(atom, 3)({"b": np.array([0.0, 1.0, 0.0])}).tolist() == [-1.0, 1.0, -1.0]


MAGNITUDES = st.builds(lambda m, e: m * 10.0 ** e, st.floats(-10, 10, allow_nan=False),
                       st.integers(-300, 300))


@settings(max_examples=examples(2000, 300), deadline=None)
@given(MAGNITUDES, MAGNITUDES, MAGNITUDES)
def test_online_float_hypot_is_numpys_to_the_last_bit(x, y, z) -> None:
    """The float path's hypot (libm's through ctypes where it loads) equals np.hypot
    exactly, as the offline evaluator computes it; three arguments fold left to right."""
    for args in ((ir.Var("x"), ir.Var("y")), (ir.Var("x"), ir.Var("y"), ir.Var("z"))):
        atom = ir.Compare(ir.Cmp.GT, ir.Call(ir.Func.HYPOT, args), ir.Num(0.0))
        got = float(compile_atom(atom, 1)({"x": x, "y": y, "z": z}))
        with np.errstate(all="ignore"):
            want = np.hypot(x, y) if len(args) == 2 else np.hypot(np.hypot(x, y), z)
        assert got == float(want), (args, x, y, z, got, want)
