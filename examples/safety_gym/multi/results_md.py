"""results.json and results.md of the multi-agent study, with the paper's claim side by side.

The paper: both methods reach 100% success, the proposed one (tbt) at a 47% lower cost rate
than the expert-reward baseline.  Here the relative difference is 1 − mean(tbt) / mean(expert)
of the training cost rate, and the verdict follows from the 95% intervals of
:mod:`examples.safety_gym.report` (disjoint intervals or no difference claimed).
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from examples.safety_gym import report

__all__ = ["claim", "setup", "markdown", "write", "PAPER_REDUCTION"]

PAPER_REDUCTION = 0.47


def claim(agg: Mapping[str, Any]) -> dict[str, Any]:
    """The cost-rate reduction of tbt against expert and what the intervals say about it."""
    conds = agg["conditions"]
    if "tbt" not in conds or "expert" not in conds:
        return dict(reduction=None, verdict="tbt or expert did not run: no comparison")
    t, e = conds["tbt"]["cost_rate"], conds["expert"]["cost_rate"]
    reduction = None if not e["mean"] or math.isnan(e["mean"]) else 1 - t["mean"] / e["mean"]
    d = report.differ(t, e)
    s = report.differ(conds["tbt"]["success_rate"], conds["expert"]["success_rate"])
    if d is None:
        verdict = "fewer than two seeds per condition: no interval, no verdict"
    elif d < 0:
        verdict = ("tbt's cost rate is lower than expert's (disjoint 95% CIs)"
                   + ("; success rates not distinguishable" if s == 0 else
                      "; but success rates differ" if s else ""))
    elif d > 0:
        verdict = "tbt's cost rate is higher than expert's (disjoint 95% CIs): claim not reproduced"
    else:
        verdict = "cost rates not distinguishable (95% CIs overlap): the 47% reduction is not shown"
    return dict(reduction=reduction, paper_reduction=PAPER_REDUCTION, verdict=verdict)


def setup(cfg: Any, not_run: Mapping[str, str]) -> list[str]:
    ppo = ", ".join(f"{k} {v}" for k, v in cfg.ppo.items())
    return [f"MultiGoalEnv {cfg.env} (examples/safety_gym/multi/env.py): two Point robots, "
            "goal level 1 geometry (±1.5 m), 152-dim observation, joint 4-dim action",
            f"PPO (SB3): {ppo}, [256, 256] ReLU, {cfg.steps} steps per run, {cfg.seeds} "
            f"seed(s); {cfg.demo_episodes} demos from "
            + (f"the demo agent ({cfg.demo_steps} steps)" if cfg.demo_source == "agent" else
               "the scripted controller agents.go_to_goals (--demo-source scripted)"),
            f"potentials: joint pose (x1, y1, x2, y2), α = {cfg.alpha}, β = {cfg.beta}, "
            f"ε = {cfg.eps} m",
            f"evaluation: {cfg.eval_episodes} test episodes per model (deterministic policy, "
            "the same layouts for every model); success = both goals covered, one robot each; "
            "cost rate = training cost / training env steps (cost: robots inside a hazard)",
            *([] if "safe_ppo" in not_run else
              ["safe_ppo: OmniSafe 0.5.0 PPOLag on the same env, the same settings mapped onto "
               "its config (examples/safety_gym/safe_ppo.py), cost limit 25 per episode"]),
            *[f"{c}: not run ({why})" for c, why in not_run.items()]]


def _pct(v: float | None) -> str:
    return "—" if v is None or math.isnan(v) else f"{100 * v:.0f}%"


def markdown(results: Mapping[str, Any]) -> str:
    agg, quick = results["aggregate"], results["mode"] == "quick"
    out = [f"# Two Point robots cover two goals, multi-agent ({results['mode']})", ""]
    if quick:
        out += ["**Smoke run** (`--quick`): tiny budgets, not a measurement.", ""]
    elif results["mode"] != "full":
        out += ["**Reduced run**: budgets below the paper's (see Set-up); it shows the pipeline "
                "at work and what these budgets give, not a test of the paper's claim.", ""]
    out += [f"Command: `{results['command']}`", "", "## Results (mean ± 95% CI over seeds)", ""]
    out += report._table(agg)
    c = results["claim"]
    conds = agg["conditions"]
    fmt = (lambda name, key: report._fmt(conds[name][key], pct=key == "success_rate")
           if name in conds else "not run")
    out += ["", "## The paper's claim, side by side", "",
            "| | paper | here |", "|---|---|---|",
            f"| success (tbt / expert) | 100% / 100% | {fmt('tbt', 'success_rate')} / "
            f"{fmt('expert', 'success_rate')} |",
            f"| cost rate, tbt vs expert | 47% lower | {_pct(c.get('reduction'))} lower "
            f"({fmt('tbt', 'cost_rate')} vs {fmt('expert', 'cost_rate')}) |",
            "", "## Verdict", "", f"- {c['verdict']}"]
    out += [f"- {line}" for line in report.verdict(agg, quick)]
    out += ["", "## Set-up", ""] + [f"- {line}" for line in results.get("setup", [])]
    rep = results.get("repair")
    if rep:
        out += ["", "## Demonstrations and repair", "",
                f"- {rep['demos']} demos, {rep['violating']} violate the spec; statuses "
                f"{rep['status_counts']}; repair time per violating demo median "
                f"{rep['time_median_s']:.2f} s, max {rep['time_max_s']:.2f} s ('time limit': no "
                "repair found within the limit with the recorded headings fixed)",
                f"- model: {rep['model']}"]
    if results.get("plot"):
        out += ["", f"![learning curves]({results['plot']})"]
    return "\n".join(out) + "\n"


def write(results: dict[str, Any], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n",
                                      encoding="utf-8")
    (out / "results.md").write_text(markdown(results), encoding="utf-8")
