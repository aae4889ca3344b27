"""examples/safety_gym/runner.py: the studies' jobs through tbtc's engines (``--engine``).

A fake job set (a jobs module written here, run by the study's own ``jobs.main``: result file
last, Ctrl-C leaving none) goes through the Ray engine on a local Ray instance (``ray.init``
on 127.0.0.1, 2 CPUs, started for this file and shut down after it) and through the local
engine: the same result files, the progress lines the jobs print reach this process, a
failed job is reported while the others finish, a second run skips the finished ones.  The
``--quick``-size study through Ray needs safety-gymnasium and Ray in one environment.
Needs Ray (the main .venv has it; .venv-sg only once ./run sg-setup installed the lock's).
"""
from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from examples.safety_gym import cli, runner, study

os.environ.setdefault("RAY_DEDUP_LOGS", "0")          # as runner.engine does, before the import
RAY_PIN = "ray==2.61.0"

FAKE = '''
import sys
from examples.safety_gym import jobs

def fake(job):
    for k in (1, 2):
        print(f"[{job['name']}] {k * 100}/200 steps, 1000 steps/s, ETA 0 s", flush=True)
    if job.get("fail"):
        raise RuntimeError("this job fails")
    if job.get("wait"):                       # until the test removes the file
        open(job["pid"], "w").write(str(__import__("os").getpid()))
        while __import__("os").path.exists(job["wait"]):
            __import__("time").sleep(0.05)
    return dict(name=job["name"], seed=job["seed"], steps=200)

if __name__ == "__main__":
    sys.exit(jobs.main(sys.argv[1:], {"fake": fake}))
'''


@pytest.fixture(scope="module")
def fake_module(tmp_path_factory):
    """The fake jobs module's name; its folder on PYTHONPATH (the job processes inherit it)."""
    folder = tmp_path_factory.mktemp("fakejobs")
    (folder / "sg_fake_jobs.py").write_text(FAKE, encoding="utf-8")
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(folder), old]))
    yield "sg_fake_jobs"
    if old is None:
        os.environ.pop("PYTHONPATH")
    else:
        os.environ["PYTHONPATH"] = old


@pytest.fixture(scope="module")
def ray(fake_module):
    ray = pytest.importorskip("ray", reason="Ray is not installed in this Python (the main .venv "
                              "has it; ./run sg-setup installs requirements/safety_gym.lock's "
                              "into .venv-sg)")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1")
    yield ray
    ray.shutdown()


def test_an_address_where_nothing_answers_is_one_error_line(tmp_path, capsys, monkeypatch):
    ray = pytest.importorskip("ray", reason="Ray is not installed in this Python")
    if ray.is_initialized():
        pytest.skip("a Ray instance runs in this process: the engine would use it")
    monkeypatch.setattr(importlib.util, "find_spec", _fake_find_spec(
        {"safety_gymnasium", "mujoco", "stable_baselines3"}, set()))
    assert cli.main(["single", "--quick", "--engine", "ray", "--address", "127.0.0.1:1",
                     "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Ray cluster at '127.0.0.1:1'" in err and "ray start" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def _jobs(out: Path, module: str, fail: str | None = None) -> list[dict]:
    (out / "runs").mkdir(parents=True, exist_ok=True)
    return [dict(kind="fake", module=module, name=name, seed=seed, fail=name == fail,
                 result=str(out / "runs" / f"{name}.json"))
            for seed, name in enumerate(("tbt_s1", "tbt_s2", "unrepaired_s1"), 1)]


def _seen(capfd, wanted: list[str], bound: float = 60.0) -> str:
    """This process's output until every line of ``wanted`` is in it (Ray forwards the
    workers' output a moment after they print it), or ``bound`` seconds."""
    text, end = "", time.monotonic() + bound
    while True:
        text += capfd.readouterr().out
        if all(w in text for w in wanted) or time.monotonic() > end:
            return text
        time.sleep(0.2)


def test_ray_runs_the_jobs_reports_a_failure_and_forwards_progress(ray, fake_module,
                                                                   tmp_path, capfd):
    jobs = _jobs(tmp_path, fake_module, fail="tbt_s2")
    lines: list[str] = []
    assert study.run_jobs(jobs, 2, lines.append, "ray") == ["tbt_s2"]
    assert [line.split()[0] for line in lines if not line.startswith("  queued")] == \
        ["done", "FAILED", "done"]
    assert any(line.startswith("  FAILED tbt_s2 (exit 1)") for line in lines), lines
    assert not Path(jobs[1]["result"]).exists()
    for job in (jobs[0], jobs[2]):
        assert json.loads(Path(job["result"]).read_text()) == dict(
            name=job["name"], seed=job["seed"], steps=200)
    wanted = [f"[{j['name']}] 200/200 steps, 1000 steps/s, ETA 0 s" for j in jobs]
    out = _seen(capfd, wanted)
    assert all(w in out for w in wanted), out

    # the rerun skips the finished jobs and runs the failed one again
    jobs[1]["fail"] = False
    lines.clear()
    assert study.run_jobs(jobs, 2, lines.append, "ray") == []
    assert lines[0] == "  skipping 2 finished job(s) (their result files exist)"
    assert [line for line in lines if line.startswith("  queued")] == ["  queued tbt_s2"]
    assert Path(jobs[1]["result"]).exists()


@pytest.mark.parametrize("parallel", [1, 2])
def test_the_local_engine_writes_the_same_results(ray, fake_module, tmp_path, parallel):
    by_ray, local = _jobs(tmp_path / "ray", fake_module), _jobs(tmp_path / "local", fake_module)
    assert study.run_jobs(by_ray, 2, print, "ray") == []
    assert study.run_jobs(local, parallel, print, "local") == []
    for a, b in zip(by_ray, local):
        assert Path(a["result"]).read_bytes() == Path(b["result"]).read_bytes()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_job_ends_with_the_worker_that_started_it(fake_module, tmp_path):
    job = _jobs(tmp_path, fake_module)[0]
    job.update(wait=str(tmp_path / "wait"), pid=str(tmp_path / "pid"))
    Path(job["wait"]).touch()
    runner.job_file(job).write_text(json.dumps(job))
    work = f"runner.JobProcess({{'tbt_s1': ({fake_module!r}, {str(runner.job_file(job))!r})}})"
    worker = subprocess.Popen([sys.executable, "-c", "from examples.safety_gym import runner; "
                               "from tbtc.engine import Episode; "
                               f"{work}(Episode(0, 'tbt_s1', {{}}))"],
                              cwd=runner.ROOT, stdout=subprocess.DEVNULL)
    end = time.monotonic() + 60
    while not Path(job["pid"]).exists() and time.monotonic() < end:
        time.sleep(0.05)
    pid = int(Path(job["pid"]).read_text())
    worker.send_signal(signal.SIGKILL)           # the worker dies; its job must not go on
    worker.wait()
    while _alive(pid) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(pid)
    assert not Path(job["result"]).exists()      # interrupted: no result


DRIVER = """
import sys
from examples.safety_gym import jobs, study
jobs.interruptible()
try:
    study.run_jobs([{job!r}], 1, print, "ray")
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_sigterm_stops_a_ray_study_and_its_jobs_without_results(fake_module, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed in this Python")
    job = _jobs(tmp_path, fake_module)[0]
    job.update(wait=str(tmp_path / "wait"), pid=str(tmp_path / "pid"))
    Path(job["wait"]).touch()
    driver = subprocess.Popen([sys.executable, "-c", DRIVER.format(job=job)], cwd=runner.ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    end = time.monotonic() + 120
    while not Path(job["pid"]).exists() and time.monotonic() < end and driver.poll() is None:
        time.sleep(0.1)
    pid = int(Path(job["pid"]).read_text())
    driver.send_signal(signal.SIGTERM)      # the study's handler, not Ray's stack dump
    out, _ = driver.communicate(timeout=120)
    assert driver.returncode == 130 and "interrupted" in out, out
    assert "SIGTERM received" not in out
    while _alive(pid) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(pid)
    assert not Path(job["result"]).exists()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:        # a zombie (not yet reaped by init) is dead
        return f.read().split(")")[-1].split()[0] != "Z"


def _fake_find_spec(present: set[str], missing: set[str]):
    real = importlib.util.find_spec

    def find_spec(name, *args):
        if name in missing:
            return None
        return object() if name in present else real(name, *args)
    return find_spec


def test_the_ray_engine_without_ray_says_how_to_get_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(importlib.util, "find_spec", _fake_find_spec(
        {"safety_gymnasium", "mujoco", "stable_baselines3"}, {"ray"}))
    out = tmp_path / "out"
    assert cli.main(["single", "--quick", "--engine", "ray", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "needs Ray" in err and RAY_PIN in err and "./run sg-setup" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_the_experiments_lock_pins_ray_and_its_dependencies_as_the_main_lock_does():
    def pins(name: str) -> dict[str, str]:
        lines = (runner.ROOT / "requirements" / name).read_text().splitlines()
        return {n.lower(): v for n, _, v in (line.partition("==") for line in lines
                                             if "==" in line and not line.startswith("#"))}
    sg, main = pins("safety_gym.lock"), pins("lock.txt")
    for name in ("ray", "jsonschema", "jsonschema-specifications", "referencing", "rpds-py",
                 "attrs", "msgpack", "click", "filelock", "packaging", "protobuf", "pyyaml",
                 "requests"):
        assert sg[name] == main[name], name
    assert RAY_PIN in runner.RAY_MISSING and RAY_PIN == f"ray=={main['ray']}"


def test_an_address_needs_the_ray_engine(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["multi", "--quick", "--address", "127.0.0.1:6379"])
    assert exit_.value.code == 2 and "add --engine ray" in capsys.readouterr().err


@pytest.mark.skipif(importlib.util.find_spec("safety_gymnasium") is None,
                    reason="safety-gymnasium is not installed here: the --quick study runs in "
                           ".venv-sg (./run sg-test), with Ray from requirements/safety_gym.lock")
def test_a_tiny_study_runs_through_ray_and_resumes(ray, tmp_path):
    cfg = dataclasses.replace(study.QUICK, out=tmp_path, steps=256, demo_steps=256,
                              demo_episodes=1, eval_episodes=1, engine="ray",
                              ppo=dict(study.QUICK.ppo, n_steps=128, batch_size=64, n_epochs=1),
                              repair_time_limit=2.0, progress_every=1e9)
    lines: list[str] = []
    # two of the trained conditions, one in the first stage and one after the demos:
    # every stage's jobs go through Ray (tests/test_safety_gym_single.py runs all four)
    conditions = ("expert", "unrepaired")

    def run() -> int:
        return study.execute(cfg, "test", (False, "not under test"), conditions, study.plan,
                             study.POTENTIAL_KEYS, study.aggregate, lines.append)
    assert run() == 0, lines
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["aggregate"]["conditions"]) == set(conditions)
    lines.clear()
    assert run() == 0
    assert not any(line.startswith("  queued") for line in lines), lines
