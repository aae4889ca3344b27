"""``Dubins(exact=True)``: repair under the car itself, by sequential convexification.

Every repaired trace must be an exact rollout of the car (positions, the heading column,
speeds and turn rate within bounds, the first heading near the recorded one) and satisfy
the tree by the reference evaluator; the projection of a rollout is the rollout.
"""
from __future__ import annotations

import numpy as np
import pytest
from budget import examples
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.errors import EncodingError, UsageError
from tbtc.eval.reference import robustness as reference
from tbtc.milp.encode import DEFAULT_MARGIN
from tbtc.milp.repair import repair
from tbtc.models import Dubins, Product, parse_model

V, W, DT = 1.0, 1.0, 0.1


def _is_rollout(cols: dict, model: Dubins, recorded_heading0: float, names=("x", "y"),
                heading: str = "heading") -> None:
    """Assert that ``cols`` is a rollout of the car ``model`` (see the module)."""
    x, y = (np.asarray(cols[s], float) for s in names)
    th = np.unwrap(np.asarray(cols[heading], float))[:-1]
    dx, dy = np.diff(x), np.diff(y)
    along = dx * np.cos(th) + dy * np.sin(th)
    residual = np.hypot(dx - along * np.cos(th), dy - along * np.sin(th))
    assert residual.max() <= 1e-9                           # each step along its heading
    lo = -model.v if model.reverse else 0.0
    assert (along / model.dt >= lo - 1e-9).all() and (along / model.dt <= model.v + 1e-9).all()
    if th.size > 1:
        assert np.abs(np.diff(th)).max() <= model.w * model.dt + 1e-9
    first = (th[0] - recorded_heading0 + np.pi) % (2 * np.pi) - np.pi
    assert abs(first) <= model.steer + 1e-9
    assert (np.abs(np.asarray(cols[heading])) <= np.pi + 1e-12).all()


SPEC = ("signal x, y : real in [-5, 5]\nsignal heading : real in [-3.1416, 3.1416]\n"
        "tbt main = F G (y >= 1)\n")


def test_a_car_standing_still_turns_and_drives_away_only_when_exact():
    """The recording stands at the origin facing east; the tree wants y >= 1 at the end.
    Linearized around the recording (speed 0, heading 0 ± 0.3) the car can only move along
    x; the exact car turns (at w) and drives there, and its trace is its own rollout."""
    n = 60
    d = {"x": np.zeros(n), "y": np.zeros(n), "heading": np.zeros(n)}
    spec = tbtc.loads(SPEC)
    lin = repair(spec, d, Dubins(V, W, DT, steer=0.3), method="landmark", time_limit=20)
    assert lin.status != "repaired"
    model = Dubins(V, W, DT, steer=0.3, exact=True)
    res = repair(spec, d, model, method="landmark", time_limit=30)
    assert res.status == "repaired", res.message
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    _is_rollout(cols, model, 0.0)
    assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    assert np.abs(np.unwrap(cols["heading"])).max() > 0.3     # it turned beyond steer


@given(st.integers(0, 10_000), st.sampled_from([False, True]))
@settings(max_examples=examples(12), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
def test_exact_repairs_are_rollouts_the_reference_confirms(seed: int, reverse: bool):
    """Random wandering recordings and a disk to avoid plus a goal half-plane: a repaired
    trace is an exact rollout and meets the tree by the reference evaluator."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(20, 50))
    th = np.cumsum(rng.uniform(-W * DT, W * DT, n)) + rng.uniform(-3, 3)
    v = rng.uniform(-0.5 if reverse else 0.0, V, n)
    x = np.r_[0.0, np.cumsum(v[:-1] * DT * np.cos(th[:-1]))]
    y = np.r_[0.0, np.cumsum(v[:-1] * DT * np.sin(th[:-1]))]
    cx, cy = x[n // 2] + rng.uniform(-0.1, 0.1), y[n // 2] + rng.uniform(-0.1, 0.1)
    goal = float(x[-1] + rng.uniform(0.0, 0.8))
    spec = tbtc.loads("signal x, y : real in [-9, 9]\nsignal heading : real in [-3.1416, 3.1416]\n"
                      f"tbt main = par[2](F (x >= {goal}), "
                      f"G (hypot(x - {cx}, y - {cy}) > 0.15))\n")
    d = {"x": x, "y": y, "heading": (th + np.pi) % (2 * np.pi) - np.pi}
    model = Dubins(V, W, DT, steer=0.4, reverse=reverse, exact=True)
    res = repair(spec, d, model, method="landmark", time_limit=10)
    assert res.status in ("repaired", "unchanged", "stalled", "infeasible", "time limit")
    if res.status == "repaired":
        cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
        _is_rollout(cols, model, float(th[0]))
        assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
        assert res.cost == pytest.approx(
            np.abs(cols["x"] - x).sum() + np.abs(cols["y"] - y).sum())


@given(st.integers(0, 10_000))
@settings(max_examples=examples(30), deadline=None)
def test_the_projection_of_a_rollout_is_the_rollout(seed: int):
    """Linearized around a rollout, the rollout's own positions project onto themselves."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    th = np.cumsum(rng.uniform(-W * DT, W * DT, n))
    v = rng.uniform(-V, V, n)
    x = np.r_[0.0, np.cumsum(v[:-1] * DT * np.cos(th[:-1]))]
    y = np.r_[0.0, np.cumsum(v[:-1] * DT * np.sin(th[:-1]))]
    point = {"x": x, "y": y, "heading": (th + np.pi) % (2 * np.pi) - np.pi}
    model = Dubins(V, W, DT, steer=0.3, reverse=True, exact=True).around(point)
    out = model.project({"x": x, "y": y}, point)
    np.testing.assert_allclose(out["x"], x, atol=1e-9)
    np.testing.assert_allclose(out["y"], y, atol=1e-9)
    np.testing.assert_allclose(np.unwrap(out["heading"])[:-1] - np.unwrap(point["heading"])[:-1],
                               0.0, atol=1e-9)


def test_a_product_projects_and_relinearizes_its_exact_factors_only():
    a = Dubins(V, W, DT, ("x1", "y1"), "heading1", steer=0.3, exact=True)
    b = Dubins(V, W, DT, ("x2", "y2"), "heading2", steer=0.3)
    both = Product(a, b)
    assert both.exact and not Product(b).exact
    n = 5
    found = {"x1": np.linspace(0, 0.3, n), "y1": np.zeros(n), "x2": np.ones(n),
             "y2": np.zeros(n)}
    rec = dict(found, heading1=np.zeros(n), heading2=np.zeros(n))
    out = both.project(found, rec)
    np.testing.assert_allclose(out["x1"], found["x1"])
    assert "heading1" in out and "heading2" not in out
    again = both.around(dict(rec, **out))
    assert again.models[1] is b and again.models[0] is not a


def test_exact_needs_steer_a_heading_and_the_heading_column():
    with pytest.raises(UsageError, match="needs steer"):
        Dubins(V, W, DT, exact=True)
    with pytest.raises(UsageError, match="heading column"):
        Dubins(V, W, DT, heading=None, steer=0.3, exact=True)
    spec = tbtc.loads("signal x, y : real in [-5, 5]\ntbt main = F G (y >= 1)\n")
    n = 10
    with pytest.raises(EncodingError, match="heading column 'heading'"):
        repair(spec, {"x": np.zeros(n), "y": np.zeros(n)},
               Dubins(V, W, DT, steer=0.3, exact=True), method="landmark", time_limit=5)


def test_model_strings_take_exact():
    m = parse_model("dubins:v=1,w=2,dt=0.1,steer=0.3,exact=true")
    assert m.exact is True and m.steer == 0.3
    assert parse_model("dubins:v=1,w=2,dt=0.1,steer=0.3,exact=false").exact is False
    with pytest.raises(UsageError, match="exact='maybe' is not true or false"):
        parse_model("dubins:v=1,w=2,dt=0.1,steer=0.3,exact=maybe")


def test_the_full_milp_under_exact_never_claims_a_bug_or_a_proof():
    """The MILP is linearized around the recording: for the standing car it has no solution,
    which says nothing about the car itself (stalled, not infeasible); a solution whose
    rollout misses the margin is not an encoding bug (not failed)."""
    n = 30
    d = {"x": np.zeros(n), "y": np.zeros(n), "heading": np.zeros(n)}
    spec = tbtc.loads(SPEC)
    res = repair(spec, d, Dubins(V, W, DT, steer=0.3, exact=True), method="milp",
                 time_limit=20)
    assert res.status == "stalled" and "proves nothing" in res.message
    moving = {"x": np.linspace(0, 2.9, n), "y": np.zeros(n), "heading": np.zeros(n)}
    model = Dubins(V, W, DT, steer=0.3, exact=True)
    out = repair(spec, moving, model, method="milp", time_limit=20)
    assert out.status in ("repaired", "stalled"), out.message
    if out.status == "repaired":
        cols = {k: np.asarray(out.trace[k]) for k in out.trace.names}
        _is_rollout(cols, model, 0.0)
        assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
