"""The time limit holds end to end: the full encoding's build polls the deadline, and a
repair whose budget is gone ends with the "time limit" status before any solve.  No timed
assertions: an expired deadline, or a clock that advances one second per reading."""
from __future__ import annotations

import time

import numpy as np
import pytest

import tbtc
from tbtc.milp import encode_stl
from tbtc.milp.encode import encode
from tbtc.milp.finite import TimeUp
from tbtc.milp.repair import repair
from tbtc.models import Dubins

SPEC = "signal x, y : real in [-5, 5]\ntbt main = G (F[0, 4] (x >= 1))\n"


def _decls():
    return tbtc.loads(SPEC).signals


def _formula():
    return tbtc.loads(SPEC).tree(None)


class _Clock:
    """A perf_counter that advances one second per reading."""

    def __init__(self, start: float) -> None:
        self.now = start

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now


def test_an_expired_deadline_stops_the_build_before_any_row():
    with pytest.raises(TimeUp, match="before the tree was encoded"):
        encode(_formula(), _decls(), 200, margin=0.1, deadline=time.perf_counter() - 1.0)


def test_the_build_polls_the_deadline_while_it_encodes(monkeypatch):
    full = encode(_formula(), _decls(), 200, margin=0.1)
    deadline = time.perf_counter() + 3600.0
    clock = _Clock(deadline - 2.5)
    monkeypatch.setattr(encode_stl, "time", clock)
    # encode's own first check reads the real clock (an hour left); the encoder reads the
    # fake one, 2.5 s before the deadline: the third poll is past it
    with pytest.raises(TimeUp, match="while encoding the tree"):
        encode(_formula(), _decls(), 200, margin=0.1, deadline=deadline)
    assert full.model.num_rows > 0 and clock.now == deadline + 0.5


def _violating(n: int = 120) -> dict:
    t = np.arange(n) * 0.05
    return {"x": np.full(n, -1.0), "y": 0.1 * t, "heading": np.zeros(n)}


@pytest.mark.parametrize("method", ["milp", "auto", "landmark"])
def test_a_spent_budget_ends_with_the_time_limit_status_and_no_solve(method):
    spec = tbtc.loads(SPEC + "signal heading : real\n")
    d = _violating()
    res = repair(spec, d, Dubins(v=2.0, w=3.0, dt=0.05, steer=0.3), method=method,
                 time_limit=0)
    assert res.status == "time limit"
    assert "time limit" in res.message
    assert "solve_time" not in res.solver_stats
    assert np.array_equal(res.trace["x"], d["x"])
