"""The witness walk (tbtc.milp.witness) against the encoder it stands in for, and the
reference evaluator.

Laws, on generated trees and traces with the trace's witness segmentation:
the atoms the walk requires are exactly those the full satisfaction encoding
requires once its binaries are fixed by the same landmark (``active_atoms``);
the smallest of their values on the trace is ρ(T) (the witness of a max-min);
and a repair that takes the walk's program costs what the fully encoded
landmark costs.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from budget import examples
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

import tbtc
from tbtc.errors import EncodingError
from tbtc.eval.expr import eval_expr
from tbtc.eval.offline import evaluate
from tbtc.eval.reference import tree_robustness
from tbtc.milp.dynamics import Dubins, SingleIntegrator
from tbtc.milp.encode import encode, solve_exact
from tbtc.milp.encode_landmark import fixings, witnesses
from tbtc.milp.repair import CUSHION, _constrain, repair
from tbtc.milp.witness import Infeasible, witness_atoms
from tbtc.testing import signals, traces, trees

MARGIN = 0.25

_SIGNALS = signals(max_real=2, max_int=1, max_bool=1)
_CASES = _SIGNALS.flatmap(lambda s: st.tuples(
    st.just(s), trees(s, max_depth=3, formula_depth=2), traces(s, min_len=1, max_len=9)))


def _walk(tree, sigs, cols):
    segs = evaluate(tree, cols, segments=True).segments
    try:
        return witness_atoms(tree, sigs, cols, segs), segs
    except Infeasible:
        return Infeasible, segs


def _pairs(atoms) -> set:
    return {(rho, int(p)) for _, rho, samples in atoms.values() for p in samples}


@settings(max_examples=examples(240, 60), deadline=None)
@given(_CASES)
def test_the_walk_requires_the_atoms_of_the_fixed_encoding(case):
    sigs, tree, cols = case
    note(repr(tree))
    n = len(next(iter(cols.values())))
    walked, segs = _walk(tree, sigs, cols)
    try:
        enc = encode(tree, sigs, n, margin=MARGIN)
    except EncodingError:
        return
    fix = fixings(enc.groups, segs, witnesses(enc.groups, cols))
    if walked is None:
        assert fix is None
        return
    assert fix is not None
    try:
        want = enc.encoder.active_atoms(fix)
    except ValueError:
        assert walked is Infeasible
        return
    assume(want is not None)
    if enc.encoder.collapsed:     # a choice decided by bounds: the walk may pick its twin
        assert walked is not Infeasible
        return
    assert walked is not Infeasible
    assert _pairs(walked) == {(rho, p) for p, rhos in want.items() for rho in rhos}


@settings(max_examples=examples(240, 60), deadline=None)
@given(_CASES)
def test_the_least_required_atom_on_the_trace_is_its_robustness(case):
    sigs, tree, cols = case
    note(repr(tree))
    n = len(next(iter(cols.values())))
    want = tree_robustness(tree, cols, 0, n - 1)
    walked, _ = _walk(tree, sigs, cols)
    if want == -math.inf:
        assert walked is Infeasible or walked is None
        return
    assert walked is not Infeasible and walked is not None
    values = [float(eval_expr(rho, cols, n)[p]) for rho, p in _pairs(walked)]
    assert min(values, default=math.inf) == want


# --------------------------------------------------------------------- the repair program
_XY = """signal x, y : real in [-1, 11]
let box(a, b, c, d) = x >= a and x <= b and y >= c and y <= d
"""
_SPECS = st.sampled_from([
    "tbt main = par[2](F box(4, 6, 4, 6), G not box(2.5, 3.5, 1, 3))",
    "tbt main = seq(F[0, 3] box(2, 4, 2, 4), G x <= 9)",
    "tbt main = fallback(G[0, 4] y >= 6, F (box(0, 2, 8, 10) and X x >= 1))",
    "tbt main = par[1](F[2, 5] abs(x - y) <= 1, (x <= 4) U[0, 6] (y >= 5))",
    "tbt main = G ((x >= 5) or (y <= 2) or not (x + y >= 8))",
    "tbt main = timeout[6](not ((x <= 4) U (y >= 3)))",
])


def _full_landmark_cost(spec, d, model, metric: str) -> float | None:
    node = spec.tree("main")
    n = len(d["x"])
    enc = encode(node, spec.signals, n, margin=MARGIN + CUSHION)
    _constrain(enc, model, ("x", "y"), d, n, False, metric)
    fix = fixings(enc.groups, evaluate(node, d, segments=True).segments,
                  witnesses(enc.groups, d))
    if fix is None:
        return None
    if fix:
        enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    sol = solve_exact(enc.model)
    return sol.objective if sol.status.has_solution else None


@settings(max_examples=examples(60, 15), deadline=None)
@given(_SPECS, st.integers(4, 12), st.integers(0, 2**32 - 1), st.sampled_from(["l1", "linf"]),
       st.booleans())
def test_the_witness_program_costs_what_the_encoded_landmark_costs(text, n, seed, metric,
                                                                   dubins):
    spec = tbtc.loads(_XY + text)
    rng = np.random.default_rng(seed)
    d = {"x": np.cumsum(rng.uniform(-1, 1.5, n)) + 2, "y": np.cumsum(rng.uniform(-1, 1.5, n)) + 2}
    d = {k: np.clip(v, -1, 11) for k, v in d.items()}
    model = Dubins(2.0, 3.0, 0.5) if dubins else SingleIntegrator(1.5, 1.0)
    res = repair(spec, d, model, method="landmark", metric=metric, margin=MARGIN)
    assume(res.status != "unchanged")
    want = _full_landmark_cost(spec, d, model, metric)
    if res.solver_stats.get("landmark") == "witness atoms":
        assert res.robustness_after >= MARGIN
        assert want is not None and res.cost == pytest.approx(want, rel=1e-6, abs=1e-6)
    else:             # the first landmark failed: so does its full encoding
        assert want is None


def test_a_long_dubins_repair_takes_the_witness_program():
    spec = tbtc.load(Path(__file__).resolve().parent.parent / "specs" / "reach_avoid.tbt")
    t = np.linspace(0, 0.6, 400)                  # towards the goal, above the obstacle,
    d = {"x": 1 + 6.5 * t, "y": 6.5 + 2 * t}      # stopping short of it
    res = repair(spec, d, Dubins(1.0, 1.5, 20 / 400), method="landmark")
    assert res.status == "repaired" and res.robustness_after >= 1e-3
    assert res.solver_stats["landmark"] == "witness atoms" and res.landmarks_tried == 1
    assert res.solver_stats["num_integer"] == 0


@pytest.mark.parametrize("seed", range(6))
def test_a_recorded_signal_the_model_does_not_govern_enters_as_data(seed):
    """z is recorded, not repaired: its atoms read its column (rows per sample, not a
    template), in the witness program as in the full encoding."""
    spec = tbtc.loads("signal x, y, z : real in [-1, 11]\ntbt main = par[2](F (x + z >= 6 "
                      "and y >= 4), G (abs(x - z) <= 4 or y >= 3))")
    rng = np.random.default_rng(seed)
    n = 15
    d = {s: np.clip(np.cumsum(rng.uniform(-0.5, 1, n)), -1, 11) for s in ("x", "y")}
    d["z"] = rng.uniform(0, 5, n)
    model = SingleIntegrator(1.0, 1.0)
    res = repair(spec, d, model, method="landmark")
    node = spec.tree("main")
    enc = encode(node, spec.signals, n, margin=1e-3 + CUSHION, fixed={"z": d["z"]})
    _constrain(enc, model, ("x", "y"), d, n, False, "l1")
    fix = fixings(enc.groups, evaluate(node, d, segments=True).segments,
                  witnesses(enc.groups, d))
    enc.model.fix(np.fromiter(fix, dtype=np.int64), np.fromiter(fix.values(), dtype=float))
    sol = solve_exact(enc.model)
    if res.solver_stats.get("landmark") == "witness atoms":
        assert np.array_equal(res.trace["z"], d["z"])
        assert res.cost == pytest.approx(sol.objective, rel=1e-6, abs=1e-6)
    else:
        assert res.status == "unchanged" or not sol.status.has_solution


_DISKS = """signal x, y : real in [-3, 3]
signal hx, hy : real
tbt main = par[2](F (x >= 1.5), G (hypot(x - hx, y - hy) > 0.3 and sqrt((x - 0.5)^2 + y^2) < 2.5))
"""


@pytest.mark.parametrize("seed", range(4))
def test_a_disk_obstacle_landmark_is_an_lp_that_verifies_and_costs_at_least_the_milp(seed):
    """Outside a disk is one tangent row at the recorded point, inside one the inscribed
    K-gon: no integer variable, a verified repair, never below the MILP's optimum."""
    spec = tbtc.loads(_DISKS)
    rng = np.random.default_rng(seed)
    n = 10
    d = {"x": np.linspace(0.0, 1.2, n), "y": rng.uniform(-0.05, 0.05, n),
         "hx": np.full(n, 0.6 + rng.uniform(-0.1, 0.1)), "hy": np.full(n, rng.uniform(-0.1, 0.1))}
    model = SingleIntegrator(1.0, 1.0)
    res = repair(spec, d, model, method="landmark", margin=MARGIN)
    assert res.status == "repaired"
    assert res.solver_stats["landmark"] == "witness atoms"
    assert res.solver_stats["num_integer"] == 0
    assert evaluate(spec.tree("main"), res.trace).robustness >= MARGIN
    best = repair(spec, d, model, method="milp", margin=MARGIN)
    assert best.status == "repaired"
    assert res.cost >= best.cost - 1e-6
