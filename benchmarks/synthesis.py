"""Max-robustness reach-avoid synthesis: tbtc's encoding against stlpy's big-M, both on HiGHS.

    python benchmarks/synthesis.py [--T 20 50 100] [--systems single double]
                                   [--time-limit 60] [--no-stlpy]

The problem is stlpy's ``ReachAvoid`` scenario (its examples/reach_avoid.py): goal box
[7, 8] × [8, 9], obstacle box [3, 5] × [4, 6], φ = G[0,T] ¬obstacle ∧ F[0,T] goal over
T + 1 samples, maximise ρ(φ) from the fixed start (1, 2) (velocity 0), positions in
[0, 10]², inputs |u| ≤ 0.5 and, for the double integrator, velocities |v| ≤ 1 (the bounds
the example states).  Systems: the 2D single integrator p⁺ = p + u and the double
integrator p⁺ = p + v, v⁺ = v + u, both as tbtc ``LTI`` models.

* tbtc: ``encode(tree "synthesis" of specs/reach_avoid.tbt, maximize=True)`` with the
  bounds above as signal bounds, the LTI rows, ``solve_exact`` with HiGHS;
* stlpy: its own ``GurobiMICPSolver`` model (M = 1000, robustness cost, the bounds added
  with ``AddControlBounds``/``AddStateBounds``) built with gurobipy, written as MPS
  (writing needs no licence check; the size-limited licence only refuses to optimise)
  and solved by HiGHS through highspy.  stlpy's code is only imported, never copied.

Both get the same HiGHS options and time limit.  Both maximise the same robustness:
predicates a·y − b, min over conjunctions and G, max over disjunctions and F (stlpy's
``STLTree.robustness``; its MICP finds the largest ρ with which the formula holds when
every predicate must clear ρ, the same number by monotonicity), with one difference:
stlpy bounds ρ ≥ 0, so it reports an unsatisfiable instance as infeasible where tbtc
returns the negative optimum.  Each optimal trajectory is re-evaluated by tbtc's offline
evaluator.  Ratios are printed first (stlpy / tbtc, HiGHS time alone and end to end).
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import tbtc  # noqa: E402
from tbtc import ir  # noqa: E402
from tbtc.eval.offline import evaluate  # noqa: E402
from tbtc.milp.dynamics import LTI  # noqa: E402
from tbtc.milp.encode import encode, solve_exact  # noqa: E402

SPEC = ROOT / "specs" / "reach_avoid.tbt"
GOAL, OBSTACLE = (7.0, 8.0, 8.0, 9.0), (3.0, 5.0, 4.0, 6.0)
START = (1.0, 2.0)
U_MAX, V_MAX, WORKSPACE = 0.5, 1.0, (0.0, 10.0)


@dataclasses.dataclass
class Outcome:
    status: str
    rho: float | None          # the incumbent's robustness (None without one)
    bound: float | None        # the solver's upper bound on ρ
    build: float               # seconds before the solver (encoding, writing, reading)
    solve: float               # HiGHS run time
    size: str
    rho_check: float | None = None   # tbtc's offline evaluator on the trajectory

    @property
    def total(self) -> float:
        return self.build + self.solve


def system(kind: str):
    """(A, B, signal names) of the 2D single or double integrator (state [p; v])."""
    i2, z2 = np.eye(2), np.zeros((2, 2))
    if kind == "single":
        return i2, i2, ("x", "y")
    return np.block([[i2, i2], [z2, i2]]), np.block([[z2], [i2]]), ("x", "y", "vx", "vy")


# ----------------------------------------------------------------------------- tbtc
def run_tbtc(kind: str, T: int, time_limit: float) -> Outcome:
    spec = tbtc.load(SPEC)
    tree = spec.tree("synthesis")
    A, B, names = system(kind)
    decls = [dataclasses.replace(d, lo=WORKSPACE[0], hi=WORKSPACE[1]) for d in spec.signals]
    decls += [ir.SignalDecl(v, ir.SigType.REAL, -V_MAX, V_MAX) for v in names[2:]]
    t0 = time.perf_counter()
    enc = encode(tree, decls, T + 1, maximize=True)
    start = dict(zip(names, ([START[0]], [START[1]], [0.0], [0.0])))
    LTI(A, B, [-U_MAX] * 2, [U_MAX] * 2, names).constrain(
        enc.model, {s: enc.states[s] for s in names}, start, T + 1, free_start=False)
    built = time.perf_counter() - t0
    sol = solve_exact(enc.model, "highs", time_limit=time_limit)
    m = enc.model
    out = Outcome(sol.status.value, None, None, built, sol.runtime,
                  f"{m.num_vars} / {m.num_rows} / {m.num_integer}")
    if sol.x is not None:
        out.rho = enc.value(sol.x)
        trace = enc.trace(sol.x)
        out.rho_check = evaluate(tree, {"x": trace["x"], "y": trace["y"]}).robustness
        out.bound = out.rho if sol.status.value == "optimal" else None
    return out


# ----------------------------------------------------------------------------- stlpy
def stlpy_missing() -> str | None:
    try:
        with contextlib.redirect_stdout(io.StringIO()):      # its import prints warnings
            import stlpy.solvers.gurobi.gurobi_micp  # noqa: F401
            import stlpy.benchmarks  # noqa: F401
    except ImportError as e:
        return f"{(e.name or str(e)).split('.')[0]} is not installed (pip install 'tbtc[bench]')"
    return None


def run_stlpy(kind: str, T: int, time_limit: float, folder: Path) -> Outcome:
    import highspy
    from gurobipy import GRB
    from stlpy.benchmarks import ReachAvoid
    from stlpy.solvers.gurobi.gurobi_micp import GurobiMICPSolver
    from stlpy.systems import LinearSystem

    from tbtc.milp.solvers.highs import _quiet_highs

    scenario = ReachAvoid(GOAL, OBSTACLE, T)
    spec = scenario.GetSpecification()
    if kind == "single":       # output y = [p; 0; u]: the 6 outputs the scenario's spec indexes
        A, B, _ = system(kind)
        C = np.vstack([np.eye(2), np.zeros((4, 2))])
        D = np.vstack([np.zeros((4, 2)), np.eye(2)])
        sys_, x0 = LinearSystem(A, B, C, D), np.array(START)
        x_lo, x_hi = np.array([WORKSPACE[0]] * 2), np.array([WORKSPACE[1]] * 2)
    else:
        sys_, x0 = scenario.GetSystem(), np.array([*START, 0.0, 0.0])
        x_lo = np.array([WORKSPACE[0]] * 2 + [-V_MAX] * 2)
        x_hi = np.array([WORKSPACE[1]] * 2 + [V_MAX] * 2)
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        solver = GurobiMICPSolver(spec, sys_, x0, T, M=1000, robustness_cost=True,
                                  verbose=False)
    solver.AddControlBounds(np.array([-U_MAX] * 2), np.array([U_MAX] * 2))
    solver.AddStateBounds(x_lo, x_hi)
    solver.model.setObjective(solver.cost, GRB.MINIMIZE)    # what Solve() does first
    solver.model.update()
    path = folder / f"stlpy_{kind}_{T}.mps"
    solver.model.write(str(path))
    h = _quiet_highs(highspy)
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", float(time_limit))
    h.readModel(str(path))
    built = time.perf_counter() - t0
    lp = h.getLp()
    size = f"{lp.num_col_} / {lp.num_row_} / {sum(1 for k in lp.integrality_ if int(k))}"
    t1 = time.perf_counter()
    h.run()
    ran = time.perf_counter() - t1
    info = h.getInfo()
    status = h.modelStatusToString(h.getModelStatus()).lower()
    out = Outcome("optimal" if status == "optimal" else status, None,
                  -float(info.mip_dual_bound) if math.isfinite(info.mip_dual_bound) else None,
                  built, ran, size)
    if info.primal_solution_status == 2:
        x = np.asarray(h.getSolution().col_value)
        col = {name: j for j, name in enumerate(lp.col_names_)}
        out.rho = float(x[col["rho[0]"]])
        px = np.array([x[col[f"x[0,{t}]"]] for t in range(T + 1)])
        py = np.array([x[col[f"x[1,{t}]"]] for t in range(T + 1)])
        tree = tbtc.load(SPEC).tree("synthesis")
        out.rho_check = evaluate(tree, {"x": px, "y": py}).robustness
    return out


# ----------------------------------------------------------------------------- report
def _num(v: float | None, fmt: str = ".4f") -> str:
    return "—" if v is None else format(v, fmt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--systems", nargs="+", default=["single", "double"],
                    choices=("single", "double"))
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--no-stlpy", action="store_true", help="run the tbtc side only")
    args = ap.parse_args()
    missing = "skipped (--no-stlpy)" if args.no_stlpy else stlpy_missing()
    if missing:
        print(f"stlpy side skipped: {missing}")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.systems:
            for T in args.T:
                mine = run_tbtc(kind, T, args.time_limit)
                theirs = None if missing else run_stlpy(kind, T, args.time_limit, Path(tmp))
                runs.append((kind, T, mine, theirs))

    print(f"reach-avoid synthesis, max ρ, HiGHS, time limit {args.time_limit:g} s")
    if not missing:
        print("\nratios stlpy / tbtc ('>' where stlpy hit the time limit):")
        print(f"{'system':<8}{'T':>5}{'HiGHS time':>12}{'end to end':>12}")
        for kind, T, mine, theirs in runs:
            lower = ">" if theirs.status != "optimal" else ""
            print(f"{kind:<8}{T:>5}{lower + format(theirs.solve / mine.solve, '.0f') + '×':>12}"
                  f"{lower + format(theirs.total / mine.total, '.0f') + '×':>12}")
    print(f"\n{'system':<8}{'T':>5}  {'encoding':<7}{'status':>12}{'ρ*':>9}{'bound':>9}"
          f"{'ρ check':>9}{'build s':>9}{'HiGHS s':>9}   vars / rows / integer")
    for kind, T, mine, theirs in runs:
        for name, o in (("tbtc", mine), ("stlpy", theirs)):
            if o is None:
                continue
            print(f"{kind:<8}{T:>5}  {name:<7}{o.status:>12}{_num(o.rho):>9}{_num(o.bound):>9}"
                  f"{_num(o.rho_check):>9}{o.build:>9.3f}{o.solve:>9.3f}   {o.size}")
    if not missing:
        for kind, T, mine, theirs in runs:
            if mine.status == theirs.status == "optimal" and abs(mine.rho - theirs.rho) > 1e-5:
                print(f"MISMATCH {kind} T={T}: tbtc ρ* {mine.rho} != stlpy ρ* {theirs.rho}")
    print("\nρ check: tbtc's offline evaluator on the solver's trajectory; bound: the "
          "solver's upper bound on ρ (stlpy: HiGHS's dual bound)")
    target = [m for k, T, m, _ in runs if T == 50]
    if target:
        ok = all(m.status == "optimal" and m.total < 5 for m in target)
        print(f"target (tbtc optimal in < 5 s at T = 50): {'met' if ok else 'missed'}")


if __name__ == "__main__":
    main()
