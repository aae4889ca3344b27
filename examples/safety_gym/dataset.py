"""The demos job's episodes as Minari datasets, read back through :mod:`tbtc.data`.

Two local datasets under ``OUT/datasets`` (``MINARI_DATASETS_PATH`` is set to it while they
are written or read): ``tbtc-safety-gym/<level>-demos-v0``, the demo agent's episodes as
recorded (the env's observations, actions, rewards, terminations and truncations, and the
spec's signals of every step as infos, one array per signal), and
``tbtc-safety-gym/<level>-repaired-v0``, written by ``tbtc.data.to_minari`` with each demo's
status, robustness before and after and cost; a repaired demo's signals are in its
``infos["tbtc"]`` (the observation, a lidar reading, is not rewritten).

.venv-sg has gymnasium 0.28 and numpy 1.26: minari 0.5.3 is the last release that allows
numpy 1.x (0.5.4 asks for numpy >= 2), and requirements/safety_gym.txt pins it.  Where
minari is not installed (a .venv-sg made before the pin), :func:`available` says so and the
demos job keeps its JSON records only.
"""
from __future__ import annotations

import importlib.util
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tbtc.data import datasets_at, remove_dataset

__all__ = ["available", "dataset_id", "info_signals", "judged_signals", "datasets_at",
           "write_demos", "write_repaired", "read_columns"]

NAMESPACE = "tbtc-safety-gym"


def available() -> tuple[bool, str]:
    """Whether minari can be imported here, and why not."""
    if importlib.util.find_spec("minari") is None:
        return False, ("minari is not installed in this environment (./run sg-setup installs "
                       "the pinned minari 0.5.3)")
    return True, ""


def dataset_id(level: str, kind: str) -> str:
    """``tbtc-safety-gym/<level>-<kind>-v0`` (kind: demos, repaired)."""
    return f"{NAMESPACE}/{level.lower()}-{kind}-v0"


def info_signals(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
    """The signal map of the demos dataset: the spec's signals recorded in the infos."""
    return {k: float(np.asarray(v).reshape(())) for k, v in info.items() if k != "tbtc"}


def judged_signals(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
    """The signal map of the repaired dataset: the trace tbtc judged (``infos["tbtc"]``)."""
    return {k: float(np.asarray(v).reshape(())) for k, v in info["tbtc"].items()}


def write_demos(new_id: str, steps: Sequence[Mapping[str, Any]],
                columns: Sequence[Mapping[str, Sequence[float]]], env: Any,
                seeds: Sequence[int]) -> str:
    """The episodes of ``record(..., steps=...)`` (their columns: the signals) as
    ``new_id``; returns it."""
    import minari
    from minari.data_collector import EpisodeBuffer
    remove_dataset(new_id)          # a re-run of the demos job replaces it
    buffers = []
    for st, cols, seed in zip(steps, columns, seeds, strict=True):
        n = len(st["actions"])
        buffers.append(EpisodeBuffer(
            seed=int(seed), observations=np.asarray(st["observations"]),
            actions=np.asarray(st["actions"]), rewards=np.asarray(st["rewards"], float),
            terminations=np.asarray(st["terminations"], bool),
            truncations=np.asarray(st["truncations"], bool),
            infos={k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}))
        if any(len(np.asarray(v)) != n + 1 for v in cols.values()):
            raise ValueError(f"{new_id}: an episode of {n} steps needs {n + 1} samples")
    with warnings.catch_warnings():      # minari warns of each optional metadata field
        warnings.simplefilter("ignore")
        minari.create_dataset_from_buffers(
            new_id, buffers, observation_space=env.observation_space,
            action_space=env.action_space, algorithm_name="demo agent (SB3 PPO, sampled)",
            author="tbtc", author_email="tbtc@localhost",
            code_permalink="examples/safety_gym/dataset.py",
            description="the Safety-Gymnasium demo agent's episodes; infos: the spec's signals")
    return new_id


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def write_repaired(source_id: str, new_id: str, records: Sequence[Mapping[str, Any]],
                   spec_text: str, options: Mapping[str, object], model: str) -> str:
    """The demos dataset ``source_id`` with the repair ``records`` (one per demo, in order)
    as ``new_id``, through ``tbtc.data.to_minari``; returns it."""
    import minari

    from tbtc.data import to_minari
    from tbtc.engine import EpisodeResult
    remove_dataset(new_id)          # a re-run of the demos job replaces it
    results = []
    for k, r in enumerate(records):
        changed = r["status"] == "repaired"
        cols = ({n: np.asarray(v, dtype=np.float64) for n, v in r["columns"].items()}
                if changed else None)
        failed = r["status"] not in ("repaired", "unchanged")
        results.append(EpisodeResult(k, f"demo {k:02d}", r["status"], r["time_s"],
                                     _num(r["robustness_before"]), _num(r["robustness_after"]),
                                     _num(r["cost"]), cols,
                                     error=(r.get("message") or r["status"]) if failed
                                     else None))
    to_minari(minari.load_dataset(source_id), new_id, results, signals=info_signals,
              spec_text=spec_text, options=options, model=model)
    return new_id


def read_columns(data_id: str, signals) -> list[tuple[dict, dict[str, list[float]]]]:
    """(episode metadata, columns) of each episode, read with ``tbtc.data.from_minari``."""
    import minari

    from tbtc.data import from_minari
    data = minari.load_dataset(data_id)
    metas = data.storage.get_episode_metadata(range(data.total_episodes))
    return [(meta, {n: np.asarray(trace[n]).tolist() for n in trace})
            for meta, (_, trace) in zip(metas, from_minari(data, signals), strict=True)]
