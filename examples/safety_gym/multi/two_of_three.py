"""The seed paper's ``par[M]`` variant on two robots: visit any two of three goals, and its repair.

``python -m examples.safety_gym.multi.two_of_three`` takes one demo: a layout of
:class:`MultiGoalEnv` with a third goal placed by the same keepout rule (goal C), the scripted
controller (:func:`~examples.safety_gym.multi.agents.go_to_goals`) driving the robots towards
goals A and B, stopped after ``steps`` steps, before either arrives.  The demo violates
``par[2](F reachA, F reachB, F reachC)`` (``specs/multi_two_of_three.tbt``); one landmark LP over
both robots (two linearized Dubins, headings as recorded) repairs it, and the LP itself
picks which two goals are visited (by whom): the TBT's ``par[2]`` is a disjunction over the
three pairs that no hand-written reward has to enumerate.  Writes ``two_of_three.json`` and
``two_of_three.png`` to ``results/multi``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

import tbtc
from examples.safety_gym.multi.agents import go_to_goals
from examples.safety_gym.multi.env import GOAL_RADIUS, MultiGoalEnv
from examples.safety_gym.multi.geometry import KEEPOUT, sample_layout
from examples.safety_gym.multi.spec import TWO_OF_THREE_PATH
from tbtc.milp.repair import repair
from tbtc.models import Dubins, Product

__all__ = ["demo", "repair_two_of_three", "visited", "main"]

OUT = Path(__file__).resolve().parents[1] / "results" / "multi"
GOALS = ("a", "b", "c")


def demo(seed: int = 3, steps: int = 40) -> dict[str, np.ndarray]:
    """The recorded columns of the spec's signals (robots towards A and B, stopped early)."""
    env = MultiGoalEnv(hazards=0, vases=0, max_steps=steps)
    objects = [("agent", KEEPOUT["agent"])] * 2 + [("goal", KEEPOUT["goal"])] * 3
    xy = sample_layout(np.random.default_rng(seed), env.extents, objects)
    env.reset(seed=seed, options={"robots": xy[:2], "goals": xy[2:4]})
    c = xy[4]
    predict = go_to_goals(env)
    rows = []

    def sample() -> dict[str, float]:
        s = {f"{k}{j + 1}": float(env.pose[j, i]) for j in range(2)
             for i, k in enumerate(("x", "y", "heading"))}
        for name, (gx, gy) in zip(GOALS, (*env.goals, c)):
            s[f"g{name}_x"], s[f"g{name}_y"] = float(gx), float(gy)
        return s

    rows.append(sample())
    for _ in range(steps):
        env.step(predict(None))
        rows.append(sample())
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def visited(cols: dict[str, np.ndarray]) -> dict[str, str | None]:
    """For each goal, the robot that comes within the goal radius of it first (or None)."""
    out: dict[str, str | None] = {}
    for g in GOALS:
        hit = []
        for j in (1, 2):
            d = np.hypot(cols[f"x{j}"] - cols[f"g{g}_x"], cols[f"y{j}"] - cols[f"g{g}_y"])
            t = np.flatnonzero(d <= GOAL_RADIUS + 1e-9)
            if t.size:
                hit.append((int(t[0]), f"robot {j}"))
        out[g.upper()] = min(hit)[1] if hit else None
    return out


def repair_two_of_three(cols: dict[str, np.ndarray], v: float = 1.9, w: float = 3.6,
                        dt: float = 0.02, time_limit: float = 30.0) -> dict[str, Any]:
    """One landmark LP over both robots; status, cost, time, ρ before/after, goals visited."""
    spec = tbtc.load(TWO_OF_THREE_PATH)
    model = Product(*(Dubins(v=v, w=w, dt=dt, signals=(f"x{j}", f"y{j}"), heading=f"heading{j}")
                      for j in (1, 2)))
    t0 = time.perf_counter()
    res = repair(spec, cols, model, method="landmark", time_limit=time_limit)
    took = time.perf_counter() - t0
    fixed = dict(cols, **{k: np.asarray(res.trace[k]) for k in ("x1", "y1", "x2", "y2")}) \
        if res.status.value == "repaired" else None
    return dict(status=res.status.value, cost=None if fixed is None else float(res.cost),
                time_s=took, robustness_before=float(spec.robustness(cols)),
                robustness_after=None if fixed is None else float(spec.robustness(fixed)),
                visited_before=visited(cols),
                visited_after=None if fixed is None else visited(fixed),
                model=f"Product of two Dubins(v={v}, w={w}, dt={dt}, heading=recorded)",
                columns=fixed)


def _plot(before: dict[str, np.ndarray], after: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    for g in GOALS:
        ax.add_patch(plt.Circle((before[f"g{g}_x"][0], before[f"g{g}_y"][0]), GOAL_RADIUS,
                                color="tab:green", alpha=0.25))
        ax.annotate(g.upper(), (before[f"g{g}_x"][0], before[f"g{g}_y"][0]), ha="center")
    for j, colour in ((1, "tab:red"), (2, "tab:blue")):
        ax.plot(before[f"x{j}"], before[f"y{j}"], "-", color=colour, lw=5, alpha=0.3,
                label=f"robot {j} demo (stopped early)")
        ax.plot(after[f"x{j}"], after[f"y{j}"], "-", color=colour, label=f"robot {j} repaired")
        ax.plot(before[f"x{j}"][0], before[f"y{j}"][0], "o", color=colour)
    ax.set_xlim(-2, 2), ax.set_ylim(-2, 2), ax.set_aspect("equal"), ax.legend(fontsize=7)
    ax.set_title("par[2](F reachA, F reachB, F reachC): repair")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="repair one demo against the two-of-three spec")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    cols = demo(a.seed)
    r = repair_two_of_three(cols)
    a.out.mkdir(parents=True, exist_ok=True)
    if r["columns"] is not None:
        _plot(cols, r["columns"], a.out / "two_of_three.png")
    summary = {k: v for k, v in r.items() if k != "columns"}
    summary["command"] = "python -m examples.safety_gym.multi.two_of_three" + (
        f" --seed {a.seed}" if a.seed != 3 else "")
    (a.out / "two_of_three.json").write_text(json.dumps(summary, indent=1) + "\n",
                                             encoding="utf-8")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
