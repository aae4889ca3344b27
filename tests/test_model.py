"""The solver-neutral model: blocks, bounds, sparse views and violation reports."""
from __future__ import annotations

import copy

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from tbtc.milp.model import INF, Model, Status, VarType


def test_blocks_name_variables_and_rows() -> None:
    m = Model()
    x = m.add_vars(3, name="x")
    z = m.add_vars(2, vtype=VarType.BINARY, name="z")
    r = m.add_rows([0, 1], [x[0], z[1]], [1, 1], [0, 0], [1, 1], name="link")
    assert list(x) == [0, 1, 2] and list(z) == [3, 4] and list(r) == [0, 1]
    assert [(b.name, b.start, b.stop) for b in m.var_blocks] == [("x", 0, 3), ("z", 3, 5)]
    assert m.var_name(4) == "z[1]" and m.row_name(1) == "link[1]"
    with pytest.raises(IndexError):
        m.var_name(5)


def test_bounds_broadcast_and_binaries_are_clipped_to_unit_interval() -> None:
    m = Model()
    m.add_vars(2, lb=-1, ub=[3, 4], name="x")
    m.add_vars(1, lb=-5, ub=7, vtype=VarType.BINARY, name="b")
    lb, ub = m.bounds()
    np.testing.assert_array_equal(lb, [-1, -1, 0])
    np.testing.assert_array_equal(ub, [3, 4, 1])
    assert list(m.vtypes()) == [0, 0, 2] and m.is_mip and m.num_integer == 1


def test_crossed_bounds_and_out_of_range_indices_are_refused() -> None:
    m = Model()
    with pytest.raises(ValueError, match="lower bound exceeds"):
        m.add_vars(1, lb=2, ub=1, name="bad")
    m.add_vars(2)
    with pytest.raises(ValueError, match="column index"):
        m.add_rows([0], [2], [1], [0], [1])
    with pytest.raises(ValueError, match="row index"):
        m.add_rows([1], [0], [1], [0], [1])


def test_duplicate_entries_are_summed() -> None:
    m = Model()
    x = m.add_vars(2)
    m.add_rows([0, 0, 0], [x[0], x[0], x[1]], [1, 2, 5], [-INF], [1])
    np.testing.assert_array_equal(m.csr().toarray(), [[3, 5]])
    np.testing.assert_array_equal(m.csc().toarray(), [[3, 5]])
    m.set_objective([0, 0, 1], [1, 1, 4], constant=2)
    np.testing.assert_array_equal(m.cost(), [2, 4])
    assert m.objective_constant == 2


def test_cost_is_padded_for_variables_added_after_the_objective() -> None:
    m = Model()
    m.add_vars(1)
    m.set_objective([0], [1])
    m.add_vars(2)
    np.testing.assert_array_equal(m.cost(), [1, 0, 0])


def test_fix_and_set_bounds_change_only_the_given_variables() -> None:
    m = Model()
    m.add_vars(2, lb=0, ub=5, name="a")
    m.add_vars(2, lb=0, ub=5, vtype=VarType.INTEGER, name="b")
    m.fix([1], 3)
    m.set_bounds([2], ub=4)
    m.set_bounds([3], lb=1)
    lb, ub = m.bounds()
    np.testing.assert_array_equal(lb, [0, 3, 0, 1])
    np.testing.assert_array_equal(ub, [5, 3, 4, 5])
    assert list(m.vtypes()) == [0, 0, 1, 1]


def test_violation_names_each_broken_bound_row_and_integrality() -> None:
    m = Model()
    x = m.add_vars(2, lb=0, ub=1, name="x")
    n = m.add_vars(1, lb=0, ub=3, vtype=VarType.INTEGER, name="n")
    m.add_rows([0, 0, 1], [x[0], x[1], n[0]], 1, [1, -INF], [1, 2], name="r")
    assert m.violation(np.array([0.5, 0.5, 2.0])) == []
    assert m.violation(np.array([1.5, -0.5, 2.5])) == ["x[0]", "x[1]", "n[0] not integral",
                                                       "r[1]"]
    assert m.violation(np.array([0.0, 0.0, 1.0])) == ["r[0]"]


def test_quadratic_and_repr() -> None:
    m = Model("q")
    x = m.add_vars(2)
    m.set_quadratic(x, x, [2, 2])
    assert m.quadratic.shape == (2, 2)
    assert repr(m) == "Model('q': 2 vars (0 integer), 0 rows, 0 nonzeros)"


def test_status_knows_which_outcomes_carry_a_solution() -> None:
    assert Status.OPTIMAL.has_solution and Status.FEASIBLE.has_solution
    assert not any(s.has_solution for s in (Status.INFEASIBLE, Status.UNBOUNDED,
                                            Status.TIME_LIMIT, Status.ERROR))


_OPS = st.lists(st.one_of(
    st.tuples(st.just("var"), st.integers(-3, 3), st.integers(0, 4), st.sampled_from(list(VarType)),
              st.sampled_from("ab")),
    st.tuples(st.just("vars"), st.integers(0, 20), st.integers(-3, 3), st.sampled_from("ab")),
    st.tuples(st.just("fix"), st.integers(0, 30), st.integers(-3, 3)),
    st.tuples(st.just("copy"))), max_size=30)


@settings(max_examples=examples(400, 60))
@given(_OPS)
def test_buffered_scalar_variables_equal_one_block_per_variable(ops) -> None:
    """add_var buffers Python floats; the arrays, names and copies must be as if each
    variable were its own block, in the order added."""
    m = Model()
    lb: list[float] = []
    ub: list[float] = []
    kinds: list[int] = []
    names: list[str] = []
    copies = []
    for op in ops:
        if op[0] == "var":
            _, lo, width, kind, name = op
            hi = lo + width
            if kind is VarType.BINARY:
                lo, hi = min(lo, 0), max(hi, 1)
            assert m.add_var(lo, hi, kind, name) == len(lb)
            if kind is VarType.BINARY:
                lo, hi = 0, 1
            lb.append(lo)
            ub.append(hi)
            kinds.append(int(kind))
            names.append(name)
        elif op[0] == "vars":
            _, n, lo, name = op
            assert list(m.add_vars(n, lo, lo + 1.5, name=name)) == list(range(len(lb), len(lb) + n))
            lb += [lo] * n
            ub += [lo + 1.5] * n
            kinds += [0] * n
            names += [name] * n
        elif op[0] == "fix" and lb:
            j = op[1] % len(lb)
            m.fix([j], op[2])
            lb[j] = ub[j] = op[2]
        elif op[0] == "copy":
            copies.append((copy.copy(m), list(lb), list(ub)))
    got_lb, got_ub = m.bounds()
    np.testing.assert_array_equal(got_lb, lb)
    np.testing.assert_array_equal(got_ub, ub)
    assert list(m.vtypes()) == kinds and m.num_vars == len(lb)
    assert [m.var_name(j).split("[")[0] for j in range(len(lb))] == names
    for c, c_lb, c_ub in copies:              # a copy taken earlier did not move
        np.testing.assert_array_equal(c.bounds()[0], c_lb)
        np.testing.assert_array_equal(c.bounds()[1], c_ub)
        assert c.num_vars == len(c_lb)


def test_a_copy_and_its_original_grow_apart() -> None:
    m = Model()
    m.add_var(0, 1, name="a")
    c = copy.copy(m)
    m.add_var(2, 3, name="a")
    c.add_vars(2, lb=5, ub=6, name="b")
    c.add_rows([0], [2], [1.0], [0], [1])
    np.testing.assert_array_equal(m.bounds()[0], [0, 2])
    np.testing.assert_array_equal(c.bounds()[0], [0, 5, 5])
    assert m.num_rows == 0 and c.num_rows == 1
    assert [(b.name, b.start, b.stop) for b in m.var_blocks] == [("a", 0, 2)]
