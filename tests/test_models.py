"""tbtc.models: the Product of dynamics models admits exactly the product of their motions."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples

import tbtc
from tbtc.errors import UsageError
from tbtc.milp.model import Model, Status
from tbtc.milp.repair import repair
from tbtc.milp.solvers import solve
from tbtc.models import Dubins, Product, SingleIntegrator


def _feasible(dyn, trace: dict[str, np.ndarray]) -> bool:
    n = len(next(iter(trace.values())))
    m = Model()
    states = {s: m.add_vars(n, -50.0, 50.0, name=s) for s in trace}
    dyn.constrain(m, states, trace, n, False)
    for s, v in trace.items():
        m.fix(states[s], v)
    sol = solve(m, "highs")
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE), sol
    return sol.status is Status.OPTIMAL


steps = st.lists(st.floats(-0.3, 0.3, allow_nan=False), min_size=2, max_size=6)


@settings(max_examples=examples(30, 10), deadline=None)
@given(dx1=steps, dx2=steps, data=st.data())
def test_product_is_feasible_iff_every_factor_is(dx1, dx2, data):
    n = min(len(dx1), len(dx2))
    a = SingleIntegrator(v=1.0, dt=0.2, signals=("x1",))
    b = Dubins(v=1.0, w=2.0, dt=0.2, signals=("x2", "y2"), heading="heading2")
    x1 = np.cumsum(np.r_[0.0, dx1[:n - 1]])
    speed = np.abs(np.asarray(dx2[:n - 1])) / 0.2       # up to 1.5 m/s: some exceed v = 1
    th = np.linspace(0.0, 0.3, n)
    x2 = np.r_[0.0, np.cumsum(speed * np.cos(th[:-1]) * 0.2)]
    y2 = np.r_[0.0, np.cumsum(speed * np.sin(th[:-1]) * 0.2)]
    t1 = {"x1": x1}
    t2 = {"x2": x2, "y2": y2, "heading2": th}
    both = Product(a, b)
    assert both.signals == ("x1", "x2", "y2")
    assert _feasible(both, {**t1, **t2}) == (_feasible(a, t1) and _feasible(b, t2))


def test_overlapping_signals_and_empty_products_are_refused():
    with pytest.raises(UsageError, match="both govern signal 'x'"):
        Product(SingleIntegrator(1.0, 0.1), Dubins(1.0, 1.0, 0.1))
    with pytest.raises(UsageError, match="at least one model"):
        Product()


SPEC = """
signal x1, y1, x2, y2 : real in [-5, 5]
signal heading1, heading2 : real in [-3.1416, 3.1416]
let reach1 = hypot(x1 - 2, y1) <= 0.3
let reach2 = hypot(x2 + 2, y2) <= 0.3
tbt main = par[2](F G reach1, F G reach2)
"""


def test_one_landmark_lp_repairs_both_robots_within_their_dynamics():
    spec = tbtc.loads(SPEC)
    n, dt = 30, 0.1
    t = np.arange(n)
    # both robots drive the right way but too slowly: each needs a faster repaired speed
    trace = {"x1": 0.03 * t, "y1": np.zeros(n), "heading1": np.zeros(n),
             "x2": -0.03 * t, "y2": np.zeros(n), "heading2": np.full(n, np.pi)}
    assert spec.robustness(trace) < 0
    model = Product(Dubins(1.0, 1.0, dt, ("x1", "y1"), "heading1"),
                    Dubins(1.0, 1.0, dt, ("x2", "y2"), "heading2"))
    res = repair(spec, trace, model, method="landmark")
    assert res.status.value == "repaired"
    out = {k: np.asarray(v) for k, v in res.trace.items()}
    assert spec.robustness(out) > 0
    for j, sign in ((1, 1.0), (2, -1.0)):
        step = np.diff(out[f"x{j}"]) * sign
        assert np.all(step >= -1e-7) and np.all(step <= 1.0 * dt + 1e-7)
        np.testing.assert_allclose(np.diff(out[f"y{j}"]), 0.0, atol=1e-7)
        assert out[f"x{j}"][0] == 0.0
