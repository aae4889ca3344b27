"""Aggregation of the single-agent study: per-seed results → results.json, results.md, a plot.

Pure Python (numpy, scipy; matplotlib for the plot), so it runs in the main .venv as well as in
.venv-sg.  A seed's result is the JSON a job writes (:mod:`examples.safety_gym.jobs`)::

    {"condition": "tbt", "seed": 1, "steps": 250000, "command": "...",
     "train": {"cost_rate": 0.01, "episodes": 310, ...},
     "eval": {"episodes": 100, "success_rate": 0.97, "cost_mean": 0.4, ...},
     "curve": "curves/tbt_s1.csv", ...}

Means carry the half-width of a 95% Student-t interval over seeds,
``t_{0.975, n-1} · s / √n`` (none for one seed).  The verdict compares the intervals: two
conditions differ on a metric only when their intervals are disjoint.
"""
from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CONDITIONS", "METRICS", "ci95", "steps_to_success", "condition_summary",
           "aggregate", "differ", "verdict", "write_results", "read_curve", "binned_success"]

CONDITIONS = {
    "expert": "(a) PPO on the environment's dense reward (the paper's expert-reward baseline)",
    "safe_ppo": "(b) Safe-PPO: OmniSafe 0.5.0 PPOLag (cost value network, Lagrange multiplier)",
    "tbt": "(c) TBT monitor reward (increment mode) + potential shaping from repaired demos",
    "unrepaired": "(d) as (c), the potential from the unrepaired demos",
    "goal_relative": "(e) as (c), the potential in the goal-relative frame (pose − goal)",
}
METRICS = (("success_rate", "eval success rate", "eval"),
           ("cost_mean", "eval cost / episode", "eval"),
           ("cost_rate", "training cost rate", "train"),
           ("steps_to_success", "steps to 50% training success", "train"))
SUCCESS_LEVEL = 0.5
PAPER = {"success_rate": "100% for both the proposed method and Safe-PPO",
         "cost_rate": "similar for the proposed method and Safe-PPO",
         "steps_to_success": "the proposed method marginally faster"}


def ci95(values: Sequence[float]) -> tuple[float, float | None]:
    """(mean, half-width of the 95% t-interval); the half-width is None below two values.

    >>> ci95([1.0, 1.0, 1.0])
    (1.0, 0.0)
    >>> ci95([2.0])
    (2.0, None)
    """
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, None
    if v.size < 2:
        return float(v[0]), None
    from scipy.stats import t

    return float(v.mean()), float(t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


def read_curve(path: Path) -> dict[str, np.ndarray]:
    """The training-episode log of one run: columns step, return, cost, length, success."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    keys = ("step", "return", "cost", "length", "success")
    return {k: np.asarray([float(r[k]) for r in rows], dtype=float) for k in keys}


def binned_success(curve: Mapping[str, np.ndarray], total: int, bins: int = 20
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Success rate of the training episodes that ended in each of ``bins`` equal step bins
    (a bin without an episode keeps the previous bin's rate; 0 before the first)."""
    edges = np.linspace(0, total, bins + 1)
    rates, last = np.zeros(bins), 0.0
    for b in range(bins):
        sel = (curve["step"] > edges[b]) & (curve["step"] <= edges[b + 1])
        if sel.any():
            last = float(curve["success"][sel].mean())
        rates[b] = last
    return edges[1:], rates


def steps_to_success(curve: Mapping[str, np.ndarray], total: int,
                     level: float = SUCCESS_LEVEL, bins: int = 20) -> float | None:
    """The first bin end at which the binned training success rate is ≥ ``level`` (None: never)."""
    if curve["step"].size == 0:
        return None
    ends, rates = binned_success(curve, total, bins)
    hit = np.flatnonzero(rates >= level)
    return float(ends[hit[0]]) if hit.size else None


def _value(run: Mapping[str, Any], key: str, part: str) -> float | None:
    value = run.get(part, {}).get(key)
    return None if value is None else float(value)


def condition_summary(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per-seed values and mean ± 95% CI of every metric over the runs of one condition."""
    runs = sorted(runs, key=lambda r: r["seed"])
    out: dict[str, Any] = {"seeds": [r["seed"] for r in runs],
                           "steps": [r["steps"] for r in runs],
                           "commands": sorted({r["command"] for r in runs})}
    for key, _, part in METRICS:
        per_seed = [_value(r, key, part) for r in runs]
        mean, half = ci95([v for v in per_seed if v is not None])
        out[key] = {"per_seed": per_seed, "mean": mean, "ci95": half,
                    "seeds_with_value": sum(v is not None for v in per_seed)}
    return out


def aggregate(runs: Sequence[Mapping[str, Any]], not_run: Mapping[str, str]) -> dict[str, Any]:
    """{condition: summary} in :data:`CONDITIONS` order, and the conditions that did not run."""
    by: dict[str, list] = {}
    for r in runs:
        by.setdefault(r["condition"], []).append(r)
    conds = {c: condition_summary(by[c]) for c in CONDITIONS if c in by}
    return {"conditions": conds, "not_run": dict(not_run)}


def differ(a: Mapping[str, Any], b: Mapping[str, Any]) -> int | None:
    """+1 if a's interval lies above b's, −1 below, 0 if they overlap, None without intervals."""
    if a["ci95"] is None or b["ci95"] is None or math.isnan(a["mean"]) or math.isnan(b["mean"]):
        return None
    if a["mean"] - a["ci95"] > b["mean"] + b["ci95"]:
        return 1
    if a["mean"] + a["ci95"] < b["mean"] - b["ci95"]:
        return -1
    return 0


def _fmt(m: Mapping[str, Any], pct: bool = False) -> str:
    if m["mean"] is None or math.isnan(m["mean"]):
        return "—"
    scale, unit = (100.0, "%") if pct else (1.0, "")
    digits = 0 if abs(m["mean"]) * scale >= 1000 else 3 if not pct else 1
    text = f"{m['mean'] * scale:.{digits}f}{unit}"
    if m["ci95"] is not None:
        text += f" ± {m['ci95'] * scale:.{digits}f}"
    missing = len(m["per_seed"]) - m["seeds_with_value"]
    return text + (f" ({missing} seed(s) never)" if missing else "")


def verdict(agg: Mapping[str, Any], quick: bool) -> list[str]:
    """Sentences that follow from the intervals: the proposed method (tbt) against each other."""
    conds = agg["conditions"]
    lines = []
    if quick:
        lines.append("SMOKE RUN (--quick): budgets of a few thousand steps and 1 seed test "
                     "that the pipeline runs end to end; these numbers say nothing about the "
                     "paper's claims.")
    if "tbt" not in conds:
        return lines + ["The proposed method (tbt) did not run: no verdict."]
    for other in (c for c in conds if c != "tbt"):
        words = {1: f"higher than {other}'s", -1: f"lower than {other}'s",
                 0: f"not distinguishable from {other}'s (CIs overlap)"}
        parts = []
        for key, label, _ in METRICS:
            d = differ(conds["tbt"][key], conds[other][key])
            if d is not None:
                parts.append(f"{label} {words[d]}")
        if parts:
            lines.append(f"tbt vs {other}: " + "; ".join(parts) + ".")
        else:
            lines.append(f"tbt vs {other}: fewer than two seeds with a value, so no interval "
                         "and no comparison.")
    tbt = conds["tbt"]["success_rate"]
    if tbt["ci95"] is not None and not math.isnan(tbt["mean"]):
        if tbt["mean"] + tbt["ci95"] < 1.0 - 1e-9:
            lines.append("The paper's 100% success is not reproduced for tbt: its interval "
                         "lies below 1.")
        else:
            lines.append("tbt's success interval includes 100%, as the paper reports.")
    return lines


def _table(agg: Mapping[str, Any]) -> list[str]:
    head = "| condition | seeds | " + " | ".join(label for _, label, _ in METRICS) + " |"
    rows = [head, "|" + "---|" * (len(METRICS) + 2)]
    for name, s in agg["conditions"].items():
        cells = [_fmt(s[k], pct=k == "success_rate") for k, _, _ in METRICS]
        rows.append(f"| {name} | {len(s['seeds'])} | " + " | ".join(cells) + " |")
    for name, why in agg["not_run"].items():
        rows.append(f"| {name} | 0 | not run: {why} |" + " |" * (len(METRICS) - 1))
    return rows


def markdown(results: Mapping[str, Any]) -> str:
    """results.md: the table (mean ± 95% CI), the paper's claims, the verdict, the set-up."""
    agg, quick = results["aggregate"], results["mode"] == "quick"
    out = [f"# Safety-Gymnasium Racecar reach-avoid, single agent ({results['mode']})", ""]
    if quick:
        out += ["**Smoke run** (`--quick`): tiny budgets, not a measurement.", ""]
    out += [f"Command: `{results['command']}`", "", "## Results (mean ± 95% CI over seeds)", ""]
    out += _table(agg)
    out += ["", "Conditions:", ""] + [f"- `{c}`: {d}" for c, d in CONDITIONS.items()]
    out += ["", "## The paper's claims, side by side", "",
            "| metric | paper | here (tbt / safe_ppo / expert) |", "|---|---|---|"]
    conds = agg["conditions"]
    for key, claim in PAPER.items():
        label = next(lbl for k, lbl, _ in METRICS if k == key)
        here = " / ".join(_fmt(conds[c][key], pct=key == "success_rate") if c in conds
                          else "not run" for c in ("tbt", "safe_ppo", "expert"))
        out.append(f"| {label} | {claim} | {here} |")
    out += ["", "## Verdict", ""] + [f"- {line}" for line in verdict(agg, quick)]
    out += ["", "## Set-up", ""] + [f"- {line}" for line in results.get("setup", [])]
    repair = results.get("repair")
    if repair:
        out += ["", "## Demonstrations and repair", "",
                f"- {repair['demos']} demos, {repair['violating']} violate the spec; "
                f"statuses {repair['status_counts']}",
                f"- repair time per violating demo: median {_s(repair['time_median_s'])}, "
                f"p95 {_s(repair['time_p95_s'])}, max {_s(repair['time_max_s'])} "
                "(target ≤ 0.3 s each)",
                f"- Dubins model: {repair['model']}"]
    if results.get("plot"):
        out += ["", f"![learning curves]({results['plot']})"]
    return "\n".join(out) + "\n"


def _s(v: float | None) -> str:
    return "—" if v is None else f"{v:.3f} s"


def plot_curves(runs: Sequence[Mapping[str, Any]], root: Path, path: Path, bins: int = 20) -> bool:
    """Binned training success and cost per episode, mean over seeds with a 95% band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    drawn = False
    for cond in CONDITIONS:
        mine = [r for r in runs if r["condition"] == cond and r.get("curve")]
        if not mine:
            continue
        total = max(r["steps"] for r in mine)
        curves = [read_curve(root / r["curve"]) for r in mine]
        for ax, key in zip(axes, ("success", "cost")):
            ys = []
            for c in curves:
                series = dict(c, success=c[key])
                ends, y = binned_success(series, total, bins)
                ys.append(y)
            ys = np.asarray(ys)
            mean = ys.mean(axis=0)
            line, = ax.plot(ends, mean, label=f"{cond} (n={len(mine)})")
            if len(ys) > 1:             # the band clipped to what the metric can be: a
                half = np.array([ci95(col)[1] for col in ys.T])   # rate in [0, 1], cost ≥ 0
                top = 1.0 if key == "success" else np.inf
                ax.fill_between(ends, np.clip(mean - half, 0.0, top),
                                np.clip(mean + half, 0.0, top), color=line.get_color(),
                                alpha=0.2)
            drawn = True
    for ax, label in zip(axes, ("training success rate", "training cost / episode")):
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn


def write_results(results: dict[str, Any], out: Path) -> None:
    """results.json and results.md in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n",
                                      encoding="utf-8")
    (out / "results.md").write_text(markdown(results), encoding="utf-8")
