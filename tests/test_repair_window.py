"""Windowed landmark repair (tbtc.milp.window): a trace repaired on windows round its
violations satisfies the spec per the reference evaluator, follows the dynamics at every
step, changes nothing outside its windows, and costs at least the full program's optimum."""
from __future__ import annotations

import numpy as np
from budget import examples
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tbtc
import tbtc.milp.strategies as strategies
from tbtc.eval.reference import robustness as reference
from tbtc.milp.repair import _problem, repair
from tbtc.milp.window import follows, windows
from tbtc.models import Dubins, SingleIntegrator

MARGIN = 0.01


def _spec(cx: float, cy: float, r: float) -> tbtc.Spec:
    return tbtc.loads("signal x, y : real in [-4, 4]\nsignal heading : real\n"
                      f"tbt main = par[2](F (x >= 1.4), G (hypot(x - {cx}, y - {cy}) > {r}))\n")


def _line(n: int) -> dict:
    return {"x": np.linspace(-1.5, 1.5, n), "y": np.zeros(n), "heading": np.zeros(n)}


def _both(spec, d, model):
    saved = strategies.WINDOWS
    try:
        strategies.WINDOWS = True
        win = repair(spec, d, model, method="landmark", margin=MARGIN, time_limit=30)
        strategies.WINDOWS = False
        full = repair(spec, d, model, method="landmark", margin=MARGIN, time_limit=30)
    finally:
        strategies.WINDOWS = saved
    return win, full


def _check(spec, d, res, step_ok):
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    assert reference(spec.tree(None), cols) >= MARGIN
    assert step_ok(cols)
    if "windows" in res.solver_stats:            # outside the windows: the recording
        changed = np.flatnonzero((np.abs(cols["x"] - d["x"]) > 1e-9)
                                 | (np.abs(cols["y"] - d["y"]) > 1e-9))
        assert changed.size <= res.solver_stats["window_samples"]


def test_a_pass_through_a_disk_is_repaired_on_a_window_only():
    spec, d = _spec(0.0, 0.05, 0.25), _line(240)
    model = SingleIntegrator(v=1.0, dt=0.03)
    win, full = _both(spec, d, model)
    assert win.status == "repaired" == full.status
    assert win.solver_stats["windows"] == 1 and win.solver_stats["window_samples"] < 120
    changed = np.flatnonzero(np.abs(np.asarray(win.trace["y"]) - d["y"]) > 1e-9)
    assert changed.min() > 0 and changed.max() < 239
    assert win.cost >= full.cost - 1e-6 * max(1.0, full.cost)
    _check(spec, d, win, lambda c: _integrator_ok(c, 1.0 * 0.03))


def _integrator_ok(cols, step):
    return all(np.abs(np.diff(cols[s])).max() <= step + 1e-6 for s in ("x", "y"))


def test_a_recording_off_the_model_is_not_windowed():
    """The product promises a trace that follows the model at every step: a recording that
    does not is repaired by the full program, which changes those steps too."""
    spec, d = _spec(0.0, 0.05, 0.25), _line(240)
    d["x"][200] += 0.2                             # one jump the integrator cannot make
    model = SingleIntegrator(v=1.0, dt=0.03)
    win, _ = _both(spec, d, model)
    assert win.status == "repaired" and "windows" not in win.solver_stats
    _check(spec, d, win, lambda c: _integrator_ok(c, 0.03))


def test_windows_merge_and_clip():
    assert windows(np.array([5, 6, 30]), 4, 40) == [(1, 10), (26, 34)]
    assert windows(np.array([0, 12, 39]), 6, 40) == [(0, 18), (33, 39)]


@settings(max_examples=examples(40, 12), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(cx=st.floats(-0.8, 0.8), cy=st.floats(-0.2, 0.2), r=st.floats(0.1, 0.3),
       n=st.integers(150, 320), integrator=st.booleans())
def test_windowed_repairs_satisfy_the_spec_and_the_model_and_cost_no_less(cx, cy, r, n,
                                                                            integrator):
    spec, d = _spec(round(cx, 3), round(cy, 3), round(r, 3)), _line(n)
    dt = 6.0 / n
    model = SingleIntegrator(v=1.0, dt=dt) if integrator else \
        Dubins(v=1.0, w=3.0, dt=dt, steer=0.6, reverse=True)
    win, full = _both(spec, d, model)
    if win.status == "repaired":
        if integrator:
            _check(spec, d, win, lambda c: _integrator_ok(c, dt))
        else:
            base = _problem(spec, d, model, None, "l1", "highs", None,
                                                  MARGIN, False, 8, 8, 0.0)
            _check(spec, d, win, lambda c: follows(base, c))
    if win.status == "repaired" == full.status:
        assert win.cost >= full.cost - 1e-6 * max(1.0, full.cost)


@settings(max_examples=examples(60, 25), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 60), noise=st.floats(0.0, 0.05),
       kind=st.sampled_from(["integrator", "fixed", "steer", "steer-reverse"]))
def test_the_fast_model_check_agrees_with_the_lp(seed, n, noise, kind):
    """:func:`follows` reads integrator and steered Dubins steps off directly; the LP (the
    model's own rows, the samples fixed) is the definition it must agree with."""
    import tbtc.milp.window as window
    rng = np.random.default_rng(seed)
    th = np.cumsum(rng.uniform(-0.05, 0.05, n))
    sp = rng.uniform(-0.3 if kind == "steer-reverse" else 0.0, 1.0, n)
    x = np.concatenate([[0.0], np.cumsum(sp[:-1] * np.cos(th[:-1]) * 0.1)])
    y = np.concatenate([[0.0], np.cumsum(sp[:-1] * np.sin(th[:-1]) * 0.1)])
    d = {"x": x, "y": y, "heading": th}
    model = SingleIntegrator(v=1.0, dt=0.1) if kind == "integrator" else \
        Dubins(v=1.0, w=1.0, dt=0.1, steer=None if kind == "fixed" else 0.2,
               reverse=kind == "steer-reverse")
    spec = _spec(0.0, 0.0, 0.1)
    p = _problem(spec, d, model, None, "l1", "highs", None, MARGIN,
                                       False, 8, 8, 0.0)
    cols = {"x": x + rng.normal(0, noise, n), "y": y + rng.normal(0, noise, n)}
    fast = window._follows(model, cols, p.columns)
    saved = window._follows
    window._follows = lambda *a: None
    try:
        slow = follows(p, cols)
    finally:
        window._follows = saved
    assert fast == slow
