"""Step 6: statistics over seeds, learning curves and the results files."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["band", "steps_to", "condition_summary", "plot_curves", "write_results"]

METRICS = (("success_greedy", "success rate (greedy policy)"),
           ("success", "success rate (sampled policy)"),
           ("env_return", "mean episodic env reward (sampled)"))


def band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over axis 0 and the half-width of its 95% t-interval (0 for one seed)."""
    values = np.asarray(values, dtype=float)
    mean = values.mean(axis=0)
    n = values.shape[0]
    if n < 2:
        return mean, np.zeros_like(mean)
    from scipy.stats import t

    return mean, t.ppf(0.975, n - 1) * values.std(axis=0, ddof=1) / math.sqrt(n)


def steps_to(steps: np.ndarray, values: np.ndarray, level: float = 0.9) -> int | None:
    """The first evaluated step at which ``values`` ≥ ``level`` (None: never)."""
    hit = np.flatnonzero(np.asarray(values) >= level - 1e-12)
    return int(steps[hit[0]]) if hit.size else None


def _curves(runs: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    n = min(len(r["curve"]) for r in runs)
    steps = np.array([p["step"] for p in runs[0]["curve"][:n]])
    return steps, np.array([[p[key] for p in r["curve"][:n]] for r in runs])


def _fmt_ci(mean: float, half: float) -> str:
    return f"{mean:.2f} ± {half:.2f}"


def condition_summary(runs: list[dict]) -> dict[str, Any]:
    """Success at budget, steps to 90% success (per seed, and of the seed mean), AUC."""
    out: dict[str, Any] = {"seeds": sorted(r["seed"] for r in runs),
                           "runtime_s": float(sum(r["runtime"] for r in runs))}
    for key, _ in METRICS:
        steps, vals = _curves(runs, key)
        mean, half = band(vals)
        out[f"{key}_at_budget"] = {"mean": float(mean[-1]), "ci95": float(half[-1]),
                                   "per_seed": vals[:, -1].tolist()}
        if key.startswith("success"):
            per_seed = [steps_to(steps, v) for v in vals]
            reached = [s for s in per_seed if s is not None]
            out[f"steps_to_90_{key}"] = {
                "per_seed": per_seed, "of_mean_curve": steps_to(steps, mean),
                "median_of_seeds_that_reached": float(np.median(reached)) if reached else None,
                "seeds_reached": len(reached)}
            out[f"auc_{key}"] = float(np.mean(mean))   # mean over evaluation points
    out["budget_steps"] = int(_curves(runs, "success")[0][-1])
    return out


def plot_curves(groups: dict[str, list[dict]], path: Path, title: str,
                bands: bool = True) -> None:
    """One panel per metric; one line (mean) and its 95% band (``bands``) per condition."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(5 * len(METRICS), 4))
    for ax, (key, label) in zip(axes, METRICS):
        for name, runs in groups.items():
            steps, vals = _curves(runs, key)
            mean, half = band(vals)
            lo, hi = mean - half, mean + half
            if key.startswith("success"):          # a rate: show the band within [0, 1]
                lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
            line, = ax.plot(steps, mean, label=f"{name} (n={len(runs)})")
            if bands:
                ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        if key.startswith("success"):
            ax.set_ylim(-0.05, 1.05)
            ax.axhline(0.9, color="grey", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize="small")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _seed_median(s: dict, key: str) -> float:
    """Median over seeds of the steps to 90% success, a seed that never got there as ∞."""
    return float(np.median([math.inf if v is None else v
                            for v in s[f"steps_to_90_{key}"]["per_seed"]]))


def verdict(sparse: dict, shaped: dict, key: str = "success_greedy") -> str:
    """A plain sentence: does shaped reach 90% success sooner than sparse in this run?

    Three criteria: the step at which the seed-mean curve first reaches 0.9, the
    median over seeds of each seed's first such step (never = ∞) and the area
    under the seed-mean curve.  YES / NO when none disagrees and one decides;
    MIXED when they point different ways; TIE otherwise.
    """
    inf = math.inf
    a = sparse[f"steps_to_90_{key}"]["of_mean_curve"]
    b = shaped[f"steps_to_90_{key}"]["of_mean_curve"]
    crit = {"seed-mean curve reaches 0.9 at": (inf if a is None else a, inf if b is None else b),
            "median over seeds of the first step at 0.9": (_seed_median(sparse, key),
                                                           _seed_median(shaped, key)),
            "area under the seed-mean curve": (-sparse[f"auc_{key}"], -shaped[f"auc_{key}"])}
    votes = [(x > y) - (x < y) for x, y in crit.values()]        # +1: shaped better
    if all(v >= 0 for v in votes) and any(v > 0 for v in votes):
        word = "YES: shaped converges faster than sparse"
    elif all(v <= 0 for v in votes) and any(v < 0 for v in votes):
        word = "NO: shaped does not converge faster than sparse"
    elif any(votes):
        word = "MIXED: the criteria disagree, so no faster convergence is shown"
    else:
        word = "TIE: shaped and sparse converge alike"

    def show(name: str, v: float) -> str:
        if name.startswith("area"):
            return f"{-v:.2f}"
        return "never" if v == inf else f"{v:g}"

    detail = "; ".join(f"{name}: sparse {show(name, x)}, shaped {show(name, y)}"
                       for name, (x, y) in crit.items())
    return f"{word} ({key}, {len(sparse['seeds'])} vs {len(shaped['seeds'])} seeds — {detail})"


def rerender(path: Path) -> dict:
    """Recompute summaries, verdicts, plots and results.md from a results.json's runs."""
    path = Path(path)
    r = json.loads(path.read_text())
    runs = {n: [dict(rr, seed=rr["seed"]) for rr in v] for n, v in r["per_run"].items()}
    r["summary"] = {n: condition_summary(v) for n, v in runs.items()}
    for w in list(r["verdicts"]):
        if f"{w}/shaped" in r["summary"]:
            r["verdicts"][w] = verdict(r["summary"][f"{w}/sparse"], r["summary"][f"{w}/shaped"])
    from examples.gridworld.env import ROOT as root

    for plot in r["plots"]:
        w = "grid10" if plot.endswith("learning_curves.png") else plot.rsplit("_", 1)[-1][:-4]
        main = {n.split("/", 1)[1]: v for n, v in runs.items() if n.startswith(w + "/")}
        if "ablations" not in plot:
            main = {k: v for k, v in main.items() if k in ("sparse", "shaped")}
        else:
            main = {k: v for k, v in main.items() if k != "shaped"}
        seeds = len(next(iter(main.values())))
        abl = "ablations" in plot
        title = (f"{w}: ablations ({seeds} seeds, means)" if abl else
                 f"{w}: sparse vs shaped PPO ({seeds} seeds, 95% bands)")
        plot_curves(main, root / plot if not Path(plot).is_absolute() else Path(plot), title,
                    bands=not abl)
    write_results(r, path.parent)
    return r


def write_results(results: dict, directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "results.json").write_text(json.dumps(results, indent=1, default=_jsonable))
    (directory / "results.md").write_text(_markdown(results))


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(type(v))


def _steps(s: dict) -> str:
    per = ", ".join("—" if v is None else str(v) for v in s["per_seed"])
    mean = s["of_mean_curve"]
    return f"{'not reached' if mean is None else mean} (seeds: {per})"


def _markdown(r: dict) -> str:
    cfg, rep = r["config"], r["repair"]
    lines = [f"# Grid world: TBT-repaired demonstrations → shaped PPO ({r['mode']} mode)", "",
             *([f"**{r['label']}**", ""] if r.get("label") else []),
             f"Command: `{r['command']}` — total wall time {r['wall_time_s']:.0f} s on "
             f"{r['machine']['cpus']} CPU(s), {cfg['workers']} worker process(es).", ""]
    lines += ["## Verdict", ""]
    for world, v in r["verdicts"].items():
        lines.append(f"- **{world}**: {v}")
    lines += ["", "## Setup", "",
              f"- Env: gym-simplegrid, map from {r['env']['map_source']}, start (row, col) = "
              f"{tuple(r['env']['start'])}, goal = {tuple(r['env']['goal'])}, horizon "
              f"{cfg['horizon']} (TimeLimit). {r['env']['reward']}",
              f"- Spec: `{r['env']['spec']}` (`tbt main = par[2](reach, safe)`).",
              f"- Sparse = {r['conditions_doc']['sparse']}",
              f"- Shaped = {r['conditions_doc']['shaped']}",
              f"- PPO: {r['ppo']}; seeds {cfg['seeds']}; budget {cfg['steps']} steps per run "
              "(learn() runs whole 1024-step updates).",
              f"- Evaluation after every update: success_greedy = the deterministic policy's "
              f"one episode reaches the goal with ρ > 0; success / env reward = over "
              f"{cfg['eval_episodes']} sampled episodes. 95% bands: t-interval over seeds.", "",
              "## Demonstrations (step 2)", "",
              f"{r['demos']['count']} demos from the expert PPO (env reward, "
              f"{r['demos']['expert_steps']} steps) at checkpoints "
              f"{r['demos']['checkpoints']} ({r['demos']['per_checkpoint']} episodes each, "
              f"demonstrator {r['demos']['policy']}): {r['demos']['violating']} violate the spec "
              f"({r['demos']['not_reached']} never reach the goal; "
              f"{r['demos']['bumps_total']} bumps into obstacles/walls in all, which "
              "gym-simplegrid blocks, so no trace occupies an obstacle). Expert training "
              f"took {r['demos']['expert_time_s']:.1f} s. CSVs: `{r['demos']['dir']}`"
              + (f"; Minari datasets `{r['demos']['dataset']}` (as recorded) and "
                 f"`{r['demos']['repaired_dataset']}` (repaired, with each demo's status, "
                 f"robustness and cost) in `{r['demos']['datasets_path']}`, read back "
                 "through tbtc.data for the repair and the potentials"
                 if "dataset" in r["demos"] else "") + ".", "",
              "## Repair (step 3)", "",
              f"Available: {rep['available']}{'' if rep['available'] else ' — ' + rep['why']}."
              f" Method {cfg['repair_method']}, time limit {cfg['repair_time_limit']} s per "
              f"demo, metric l1. Status counts: {rep['status_counts']}.",
              f"Repair time over the {rep['attempted']} violating demos: median "
              f"{_num(rep['runtime_median_s'])} s, p95 {_num(rep['runtime_p95_s'])} s, max "
              f"{_num(rep['runtime_max_s'])} s; cost (l1) of repaired ones: median "
              f"{_num(rep['cost_median'])}, p95 {_num(rep['cost_p95'])}. Wall time of the "
              f"step {rep['wall_time_s']:.1f} s (all worlds).", "",
              *[f"- {w}: {v['demos_violating']} of the demos violate; repair statuses "
                f"{v['repair']['status_counts']}, time median "
                f"{_num(v['repair']['runtime_median_s'])} s, p95 "
                f"{_num(v['repair']['runtime_p95_s'])} s." for w, v in r.get("worlds", {}).items()],
              "",
              "## Potentials (step 4)", "",
              f"{r['potential']['doc']} Demo poses cover: " + "; ".join(
                  f"{k}: {v['cells']} of {v['free_cells']} free cells"
                  for k, v in r['potential']['coverage'].items()) + ". Heatmaps: "
              + ", ".join(f"`{p}`" for p in r['potential']['heatmaps']) + ".", "",
              "## Results (steps 5–6)", "",
              "| world | condition | success greedy @ budget | success sampled @ budget | "
              "env reward @ budget | steps to 90% greedy (mean curve; per seed) | "
              "steps to 90% sampled | AUC greedy |",
              "|---|---|---|---|---|---|---|---|"]
    for key, s in r["summary"].items():
        w, c = key.split("/", 1)
        g, p, e = s["success_greedy_at_budget"], s["success_at_budget"], s["env_return_at_budget"]
        lines.append(f"| {w} | {c} | {_fmt_ci(g['mean'], g['ci95'])} | "
                     f"{_fmt_ci(p['mean'], p['ci95'])} | {_fmt_ci(e['mean'], e['ci95'])} | "
                     f"{_steps(s['steps_to_90_success_greedy'])} | "
                     f"{_steps(s['steps_to_90_success'])} | {s['auc_success_greedy']:.2f} |")
    lines += ["", "Learning curves: " + ", ".join(f"`{p}`" for p in r["plots"]) + ".", ""]
    if r.get("notes"):
        lines += ["## Notes", ""] + [f"- {n}" for n in r["notes"]] + [""]
    return "\n".join(lines)


def _num(v: Any) -> str:
    return "n/a" if v is None else f"{v:.3g}"


if __name__ == "__main__":
    import sys

    for p in sys.argv[1:]:
        for w, v in rerender(Path(p))["verdicts"].items():
            print(f"{p}: {w}: {v}")
