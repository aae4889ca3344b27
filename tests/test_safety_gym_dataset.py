"""examples/safety_gym/dataset.py: the demos job's episodes as Minari datasets (issue #16).

Runs in the experiment's own environment with minari installed (``./run sg-test`` once
.venv-sg has the pinned minari 0.5.3); skipped elsewhere.  Two episodes of random actions
are recorded, repaired as the demos job repairs them (2 s each), written as the demos and
the repaired dataset and read back through tbtc.data.
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest

if importlib.util.find_spec("safety_gymnasium") is None or importlib.util.find_spec(
        "minari") is None:
    pytest.skip("needs safety-gymnasium and minari (.venv-sg: ./run sg-test)",
                allow_module_level=True)

from examples.safety_gym import dataset  # noqa: E402
from examples.safety_gym.demos import OK, dubins_limits, record, repair_demo  # noqa: E402
from examples.safety_gym.env import make_env  # noqa: E402
from examples.safety_gym.spec import SPEC_PATH  # noqa: E402
from tbtc.models import Dubins  # noqa: E402


def test_demos_and_their_repairs_are_written_and_read_back(tmp_path) -> None:
    import minari
    env = make_env("SafetyRacecarGoal1", hazards=20)
    env.action_space.seed(0)
    steps: list = []
    raw = record(lambda obs: env.action_space.sample(), env, 2, 7, steps)
    task = env.unwrapped.task
    dt = float(task.sim_conf.frameskip_binom_n * task.model.opt.timestep)
    v, w = dubins_limits(raw, dt)
    records = [repair_demo(d, Dubins(v=v, w=w, dt=dt, heading="heading", steer=0.3), 2.0)
               for d in raw]
    with dataset.datasets_at(tmp_path):
        src = dataset.write_demos(dataset.dataset_id("SafetyRacecarGoal1", "demos"), steps,
                                  raw, env, [7, 8])
        out = dataset.write_repaired(src, "tests/sg-repaired-v0", records,
                                     SPEC_PATH.read_text(), {"method": "landmark"}, "dubins")
        demos = minari.load_dataset(src)
        assert demos.total_episodes == 2
        for ep, st in zip(demos.iterate_episodes(), steps):
            assert np.array_equal(ep.actions, np.asarray(st["actions"]))
            assert len(ep.observations) == len(st["actions"]) + 1
        back = dataset.read_columns(src, dataset.info_signals)
        for (_, cols), d in zip(back, raw):
            assert cols.keys() == d.keys() and all(np.allclose(cols[k], d[k]) for k in d)
        fixed = dataset.read_columns(out, dataset.judged_signals)
        assert minari.load_dataset(out).storage.metadata["tbtc_spec"] == SPEC_PATH.read_text()
    for (meta, cols), r, d in zip(fixed, records, raw):
        assert meta["tbtc_status"] == r["status"]
        want = r["columns"] if r["status"] in OK else d
        assert all(np.allclose(cols[k], want[k]) for k in d)
