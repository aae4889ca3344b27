"""Landmarks that stall (issue #14): the necessary atoms of a tree and the proof of
infeasibility built on them (tbtc.milp.necessary), a recorded pass put on its other side
(tbtc.milp.convexify's flips), and the full encoding skipped when it cannot be built in its
budget (tbtc.milp.repair.ENCODE_SECONDS)."""
from __future__ import annotations

import itertools
import time

import numpy as np
from budget import examples
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.eval.reference import robustness as reference
from tbtc.milp.encode import DEFAULT_MARGIN
from tbtc.milp.necessary import necessary_atoms, refuted
from tbtc.milp.repair import DEFAULT_SIDES, _problem, repair
from tbtc.models import Dubins, SingleIntegrator

ATOMS = ("x >= 0.5", "y >= 0.5")


@st.composite
def _formulas(draw, depth: int = 3) -> str:
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(ATOMS))
    kind = draw(st.sampled_from(["not", "F", "G", "X", "Fb", "Gb", "and", "or", "U"]))
    a = draw(_formulas(depth - 1))
    if kind in ("and", "or", "U"):
        return f"({a}) {kind} ({draw(_formulas(depth - 1))})"
    return {"not": f"not ({a})", "Fb": f"F[0, 1] ({a})", "Gb": f"G[0, 1] ({a})"}.get(
        kind, f"{kind} ({a})")


@st.composite
def _trees(draw) -> str:
    a, b = draw(_formulas()), draw(_formulas())
    return draw(st.sampled_from([a, f"seq({a}, {b})", f"fallback({a}, {b})",
                                 f"par[1]({a}, {b})", f"par[2]({a}, {b})"]))


@settings(max_examples=examples(60, 20), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(_trees(), st.integers(1, 4))
def test_necessary_atoms_hold_on_every_trace_that_satisfies_the_tree(tree, n):
    """Over every trace of n samples on {0, 1}² (the atoms' truth values): an atom that
    necessary_atoms says holds at t does on each trace the reference evaluator accepts; and
    when the tree's atoms are independent (no atom next to its negation, which the
    automaton reads as another letter), one it does not name fails at t on some accepted
    trace (the condition is exact)."""
    spec = tbtc.loads(f"signal x, y : real in [0, 1]\ntbt main = {tree}\n")
    found = necessary_atoms(spec.tree(), n)
    assert found is not None
    atoms, need = found
    texts = [tbtc.loads(f"signal x, y : real in [0, 1]\ntbt main = {a}\n") for a in ATOMS]
    index = {}
    for j, phi in enumerate(atoms):      # each atom is one of ATOMS (or its negation)
        for k, t in enumerate(texts):
            if phi == t.tree().formula:
                index[j] = k
    accepted = []
    for bits in itertools.product((0.0, 1.0), repeat=2 * n):
        cols = {"x": np.array(bits[:n]), "y": np.array(bits[n:])}
        if reference(spec.tree(), cols) >= DEFAULT_MARGIN:
            accepted.append(cols)
    exact = len(index) == len(atoms)
    for j, k in index.items():
        name = "xy"[k]
        for t in range(n):
            holds = all(c[name][t] >= 0.5 for c in accepted)
            assert holds or not need[t, j], (tree, n, t, ATOMS[k])
            assert holds == need[t, j] or not exact, (tree, n, t, ATOMS[k])


def _reach(centres, goal, v: float, n: int, dt: float = 0.1, steer: float | None = None):
    k = len(centres)
    text = (f"const K = {k}\nsignal x, y : real in [-4, 4]\nsignal hx[K], hy[K] : real\n"
            f"tbt main = par[2](F G (hypot(x - {goal[0]}, y - {goal[1]}) <= 0.3), "
            "G (all i in 0..K - 1: hypot(x - hx[i], y - hy[i]) > 0.2))\n")
    d = {"x": -1.0 + 0.05 * np.arange(n), "y": np.zeros(n), "heading": np.zeros(n)}
    for i, (cx, cy) in enumerate(centres):            # the recording follows either model
        d[f"hx[{i}]"], d[f"hy[{i}]"] = np.full(n, cx), np.full(n, cy)
    model = SingleIntegrator(v=v, dt=dt) if steer is None else Dubins(
        v=v, w=3.0, dt=dt, steer=steer, reverse=True)
    return tbtc.loads(text), d, model


@settings(max_examples=examples(40, 16), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-0.5, 0.5)), min_size=1,
                max_size=2),
       st.tuples(st.floats(-1.5, 1.0), st.floats(-1.0, 1.0)), st.floats(0.5, 3.0),
       st.integers(4, 7), st.sampled_from([None, 0.2, 0.6]))
def test_a_refutation_is_confirmed_by_the_full_milp(centres, goal, v, n, steer):
    """A goal the integrator (or the reversing Dubins car, its heading within ``steer`` of
    the recording's) may or may not reach in n steps, past disks: whenever :func:`refuted`
    proves the tree unsatisfiable, the full MILP finds no trace either; and whenever the
    MILP repairs the trace, nothing was refuted."""
    spec, d, model = _reach(centres, goal, v, n, steer=steer)
    p = _problem(spec, d, model, None, "l1", "highs", 30.0, DEFAULT_MARGIN, False,
                 DEFAULT_SIDES, 8, time.perf_counter())
    why = refuted(p)
    exact = repair(spec, d, model, method="milp", time_limit=30)
    if why is not None:
        assert exact.status == "infeasible", why
        assert "no trace under the model, within the signals' declared bounds" in why
    if exact.status == "repaired":
        assert why is None
    res = repair(spec, d, model, method="landmark", time_limit=30)
    if res.status == "repaired":
        cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
        assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    if res.solver_stats.get("refuted"):
        assert res.status == "infeasible" and exact.status == "infeasible"


def test_an_unreachable_goal_is_proven_infeasible_not_stalled():
    """The goal is 2.5 m away and the car makes 1 m: status "infeasible", with the necessary
    atom (the goal at the last sample) in the message, at once and without the fallback."""
    spec, d, model = _reach([(-0.5, 0.0)], (2.0, 0.0), v=1.0, n=11)
    res = repair(spec, d, model, method="landmark", time_limit=30)
    assert res.status == "infeasible" and res.solver_stats.get("refuted")
    assert "at sample 10" in res.message and "no trace under the model" in res.message
    assert "fallback" not in res.solver_stats
    auto = repair(spec, d, model, time_limit=30)
    assert auto.status == "infeasible" and auto.solver_stats.get("refuted")


def _wall() -> tuple:
    """A straight recording through a disk just below it (its own tilt: round the top),
    and a ceiling y <= 0.12 that the top side breaks: only the other side is a repair."""
    n = 60
    text = ("signal x, y : real in [-4, 4]\nsignal hx, hy : real\n"
            "tbt main = par[3](F (x >= 1.4), G (y <= 0.12), G (hypot(x - hx, y - hy) > 0.2))\n")
    d = {"x": np.linspace(-1.5, 1.5, n), "y": np.zeros(n), "heading": np.zeros(n),
         "hx": np.zeros(n), "hy": np.full(n, -0.05)}
    return tbtc.loads(text), d, Dubins(v=2.0, w=3.0, dt=3.0 / n, steer=0.6)


def test_a_pass_blocked_on_its_own_side_is_repaired_round_the_other(monkeypatch):
    import tbtc.milp.convexify as convexify

    spec, d, model = _wall()
    res = repair(spec, d, model, method="landmark", time_limit=30)
    assert res.status == "repaired" and res.solver_stats.get("flips", 0) >= 1
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    assert cols["y"][np.argmin(np.abs(cols["x"]))] < -0.2       # below the disk's centre
    monkeypatch.setattr(convexify, "FLIPS", 0)
    import tbtc.milp.repair as repair_module
    monkeypatch.setattr(repair_module, "FALLBACK", 0.0)
    stuck = repair(spec, d, model, method="landmark", time_limit=30)
    assert stuck.status == "stalled"                # without the flip: the blocked side


def test_the_full_encoding_is_skipped_when_it_cannot_be_built_in_its_budget(monkeypatch):
    """A stalled landmark whose full encoding's predicted build time exceeds FALLBACK of the
    limit: status "stalled" with that reason, and no full-encoding landmark is tried."""
    import tbtc.milp.repair as repair_module

    calls = []
    real = repair_module.Landmarks.apply
    monkeypatch.setattr(repair_module.Landmarks, "apply", staticmethod(
        lambda p, skip_first=False: calls.append(1) or real(p, skip_first=skip_first)))
    monkeypatch.setattr(repair_module, "ENCODE_SECONDS", 1e3)     # any build is too long
    spec = tbtc.loads("const K = 1\nsignal x, y : real in [-4, 4]\nsignal hx[K], hy[K] : real\n"
                      "tbt main = par[2](F (x >= 1.4), G (all i in 0..K - 1: "
                      "hypot(x - hx[i], y - hy[i]) > 0.2))\n")
    n = 30
    d = {"x": np.linspace(-1.5, 1.5, n), "y": np.zeros(n), "heading": np.zeros(n),
         "hx[0]": np.zeros(n), "hy[0]": np.zeros(n)}
    res = repair(spec, d, Dubins(v=2.0, w=3.0, dt=0.1), method="landmark", time_limit=60)
    assert res.status == "stalled" and not calls
    assert res.solver_stats["fallback"] == "skipped"
    assert "the full encoding was not tried" in res.message
