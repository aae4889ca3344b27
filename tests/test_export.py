"""MPS / LP export: a file read back by HiGHS has the in-memory model's optimum."""
from __future__ import annotations

import os
from pathlib import Path

import highspy
import numpy as np
import pytest
from test_solvers import (Reference, lp_0, lp_eq_free, milp_integer, milp_knapsack,
                          qp_projection)

from tbtc.errors import UsageError
from tbtc.milp.export import write_model
from tbtc.milp.model import Model, VarType
from tbtc.milp.solvers import solve

PROBLEMS = {f.__name__: f for f in (lp_0, lp_eq_free, milp_knapsack, milp_integer,
                                    qp_projection)}


def read_and_solve(path: Path) -> tuple[float, highspy.Highs]:
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    assert h.readModel(str(path)) != highspy.HighsStatus.kError
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return h.getInfo().objective_function_value, h


@pytest.mark.parametrize("fmt", ["mps", "lp"])
@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_round_trip_keeps_the_optimum(tmp_path: Path, problem: str, fmt: str) -> None:
    ref: Reference = PROBLEMS[problem]()
    out = write_model(ref.model, tmp_path / f"{problem}.{fmt}")
    assert out.exists()
    objective, _ = read_and_solve(out)
    assert objective == pytest.approx(ref.objective, abs=1e-6)
    assert solve(ref.model).objective == pytest.approx(objective, abs=1e-6)


def test_names_come_from_blocks_and_are_sanitized(tmp_path: Path) -> None:
    m = Model("my model")
    x = m.add_vars(2, lb=0, ub=4, name="pos[x]")
    e = m.add_vars(1, lb=0, ub=1, vtype=VarType.BINARY, name="e1")
    m.add_rows([0, 0, 0], [x[0], x[1], e[0]], 1, [1], [3], name="sum x")
    m.set_objective(np.r_[x, e], [1, 1, 1])
    for fmt in ("mps", "lp"):
        out = write_model(m, tmp_path / f"m.{fmt}")
        _, h = read_and_solve(out)
        names = [h.getColName(j)[1] for j in range(3)]
        assert names == ["pos_x__0", "pos_x__1", "x_e1_0"]
        assert "sum_x_0" in out.read_text()            # LP splits a ranged row: sum_x_0lo/hi
    assert h.getRowName(0)[1].startswith("sum_x_0")


def test_format_follows_the_suffix_and_defaults_to_mps(tmp_path: Path) -> None:
    m = lp_0().model
    assert "ROWS" in write_model(m, tmp_path / "a.mps").read_text()
    assert "ROWS" in write_model(m, tmp_path / "a.model").read_text()
    assert "\nst\n" in write_model(m, tmp_path / "b.txt", fmt="lp").read_text()


def test_write_is_atomic_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    target = tmp_path / "m.mps"
    target.write_text("old")
    write_model(lp_0().model, target)
    assert "ROWS" in target.read_text()
    assert os.listdir(tmp_path) == ["m.mps"]


def test_bad_format_or_directory_is_a_usage_error(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="unknown model format"):
        write_model(lp_0().model, tmp_path / "m.mps", fmt="xlsx")
    with pytest.raises(UsageError, match="does not exist"):
        write_model(lp_0().model, tmp_path / "none" / "m.mps")
