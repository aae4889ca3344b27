"""examples/safety_gym/report.py and study.py: statistics, aggregation and job skipping.

Pure Python: runs in the main .venv (no safety-gymnasium); the end-to-end run of the study is
tests/test_safety_gym_single.py, in .venv-sg.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from examples.safety_gym import report, study


def _run(condition: str, seed: int, success: float, cost_rate: float, steps_to=None) -> dict:
    return dict(condition=condition, seed=seed, steps=1000, command="cmd",
                train=dict(cost_rate=cost_rate, steps_to_success=steps_to),
                eval=dict(success_rate=success, cost_mean=10 * cost_rate))


def test_ci95_is_the_student_t_half_width():
    mean, half = report.ci95([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(4.302652729911275 / math.sqrt(3))     # t_{0.975, 2} · s / √n


def test_ci95_has_no_interval_below_two_values_and_skips_missing_ones():
    assert report.ci95([0.5]) == (0.5, None)
    assert report.ci95([None, 0.5]) == (0.5, None)
    assert math.isnan(report.ci95([])[0])


def test_intervals_differ_only_when_disjoint():
    a = dict(mean=1.0, ci95=0.1)
    assert report.differ(a, dict(mean=0.5, ci95=0.1)) == 1
    assert report.differ(dict(mean=0.5, ci95=0.1), a) == -1
    assert report.differ(a, dict(mean=0.85, ci95=0.1)) == 0
    assert report.differ(a, dict(mean=0.0, ci95=None)) is None


def test_summary_keeps_per_seed_values_in_seed_order():
    runs = [_run("tbt", 2, 0.9, 0.02, 500.0), _run("tbt", 1, 0.7, 0.04, None)]
    s = report.condition_summary(runs)
    assert s["seeds"] == [1, 2]
    assert s["success_rate"]["per_seed"] == [0.7, 0.9]
    assert s["success_rate"]["mean"] == pytest.approx(0.8)
    assert s["steps_to_success"]["per_seed"] == [None, 500.0]
    assert s["steps_to_success"]["seeds_with_value"] == 1
    assert s["steps_to_success"]["ci95"] is None


def test_aggregate_orders_conditions_as_the_study_and_lists_those_not_run():
    runs = [_run(c, s, 0.5, 0.1) for c in ("tbt", "expert") for s in (1, 2)]
    agg = report.aggregate(runs, {"safe_ppo": "not installed"})
    assert list(agg["conditions"]) == ["expert", "tbt"]
    assert agg["not_run"] == {"safe_ppo": "not installed"}


def test_the_verdict_follows_the_intervals_and_a_quick_run_says_it_is_a_smoke_run():
    runs = ([_run("tbt", s, v, 0.01) for s, v in ((1, 1.0), (2, 0.98), (3, 0.99))]
            + [_run("expert", s, v, 0.05) for s, v in ((1, 0.2), (2, 0.25), (3, 0.22))])
    lines = report.verdict(report.aggregate(runs, {}), quick=False)
    assert any("tbt vs expert" in ln and "eval success rate higher than expert's" in ln
               and "training cost rate lower than expert's" in ln for ln in lines)
    assert not any("SMOKE" in ln for ln in lines)
    assert report.verdict(report.aggregate(runs, {}), quick=True)[0].startswith("SMOKE RUN")


def _curve(path: Path, rows: list[tuple[int, int]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("step", "return", "cost", "length", "success"))
        for step, ok in rows:
            w.writerow((step, 0.0, 1.0, 10, ok))


def test_steps_to_success_is_the_first_bin_at_the_level(tmp_path):
    _curve(tmp_path / "c.csv", [(100, 0), (300, 0), (600, 1), (700, 1), (950, 1)])
    curve = report.read_curve(tmp_path / "c.csv")
    assert report.steps_to_success(curve, 1000, level=0.5, bins=10) == 600.0
    assert report.steps_to_success(dict(curve, success=curve["success"] * 0), 1000) is None


def test_results_files_hold_the_table_and_the_plot(tmp_path):
    _curve(tmp_path / "tbt.csv", [(100, 0), (900, 1)])
    runs = [dict(_run("tbt", s, 0.5, 0.1), curve="tbt.csv") for s in (1, 2)]
    assert report.plot_curves(runs, tmp_path, tmp_path / "lc.png")
    results = dict(mode="quick", command="python -m examples.safety_gym single --quick",
                   aggregate=report.aggregate(runs, {"safe_ppo": "why"}), setup=["x"],
                   plot="lc.png")
    report.write_results(results, tmp_path)
    md = (tmp_path / "results.md").read_text()
    assert "| tbt | 2 | 50.0% ± 0.0 |" in md and "| safe_ppo | 0 | not run: why |" in md
    assert "Smoke run" in md
    assert json.loads((tmp_path / "results.json").read_text())["aggregate"]["conditions"]["tbt"]
    assert (tmp_path / "lc.png").stat().st_size > 0


def test_the_plan_names_one_result_file_per_job(tmp_path):
    cfg = study.Config(out=tmp_path, seeds=2)
    stages = study.plan(cfg, "cmd")
    names = [j["name"] for stage in stages for j in stage]
    assert [j["name"] for j in stages[0]] == ["demo_agent", "expert_s1", "expert_s2"]
    assert [j["name"] for j in stages[1]] == ["demos"]
    assert sorted(names) == sorted(["demo_agent", "demos"] + [
        f"{c}_s{s}" for c in study.TRAINED for s in (1, 2)])
    assert len({j["result"] for stage in stages for j in stage}) == len(names)


def test_jobs_with_a_result_file_are_skipped(tmp_path, monkeypatch):
    cfg = study.Config(out=tmp_path, seeds=1)
    (tmp_path / "runs").mkdir()
    jobs = study.plan(cfg, "cmd")[2] + study.plan(cfg, "cmd")[0]
    for j in jobs[1:]:
        Path(j["result"]).write_text("{}")
    assert study.pending(jobs) == jobs[:1]
    Path(jobs[0]["result"]).write_text("{}")

    def no_run(todo, *args):
        raise AssertionError(f"{[j['name'] for j in todo]} ran although their results exist")

    monkeypatch.setattr(study.runner, "run_jobs", no_run)
    lines: list[str] = []
    assert study.run_jobs(jobs, 2, lines.append) == []
    assert lines == [f"  skipping {len(jobs)} finished job(s) (their result files exist)"]


def test_binned_success_carries_the_last_rate_over_empty_bins():
    curve = {"step": np.array([50.0, 60.0]), "success": np.array([1.0, 0.0])}
    ends, rates = report.binned_success(curve, 400, bins=4)
    assert ends.tolist() == [100.0, 200.0, 300.0, 400.0]
    assert rates.tolist() == [0.5, 0.5, 0.5, 0.5]


def test_without_its_environment_the_study_says_so_before_starting_a_job(tmp_path, capsys):
    import importlib.util

    from examples.safety_gym import cli
    if importlib.util.find_spec("safety_gymnasium") is not None:
        pytest.skip("safety_gymnasium is installed here: the study would run")
    assert cli.main(["single", "--quick", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "./run sg-setup" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
