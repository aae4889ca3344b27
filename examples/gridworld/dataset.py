"""The grid world's demonstrations as Minari datasets, read back through :mod:`tbtc.data`.

A demo is stored as gym-simplegrid recorded it: observations are the cell index
``row * ncols + col`` (``Discrete(rows * cols)``, the reset one first), actions its four
moves, rewards its own, and infos the ``agent_xy`` (row, col) of every step.  The spec's
signals x (the column) and y (the row) come from the observation through
:func:`cell_signals`, and a repaired demo's cells go back into it through
:func:`cell_inverse`; ``tbtc.data.to_minari`` writes the repaired dataset with each
episode's status, robustness before and after and cost.  A repaired episode keeps the
actions and rewards that were recorded (only its observations and ``infos["tbtc"]``
change): the potentials are built from the cells alone.

Datasets live under ``root`` (``MINARI_DATASETS_PATH`` is set to it while one is read or
written), so a run's demos stay in its output folder:

    tbtc eval specs/gridworld.tbt minari:tbtc-gridworld/grid10-expert-v0 \\
        --signals examples.gridworld.dataset:grid10_signals      # MINARI_DATASETS_PATH=ROOT
"""
from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Iterator
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from tbtc.data import datasets_at, remove_dataset

__all__ = ["dataset_id", "cell_signals", "cell_inverse", "grid10_signals", "grid10_cell",
           "datasets_at", "write_episodes", "read_traces", "grid_dataset_of_walks",
           "write_demos", "write_repaired", "spec_text", "expert_columns"]

NAMESPACE = "tbtc-gridworld"


def dataset_id(size: int, kind: str) -> str:
    """``tbtc-gridworld/grid10-expert-v0`` (kind: expert, repaired)."""
    return f"{NAMESPACE}/grid{size}-{kind}-v0"


def _signals(ncols: int, obs: Any, info: Any, env: Any) -> dict[str, float]:
    row, col = divmod(int(obs), ncols)
    return {"x": float(col), "y": float(row)}


def _inverse(ncols: int, obs: Any, sample: dict[str, float]) -> int:
    return int(round(sample["y"])) * ncols + int(round(sample["x"]))


def cell_signals(ncols: int) -> Callable[[Any, Any, Any], dict[str, float]]:
    """The signal map of a world ``ncols`` wide: cell index → x (column), y (row)."""
    return partial(_signals, ncols)


def cell_inverse(ncols: int) -> Callable[[Any, dict[str, float]], int]:
    """The inverse map of :func:`cell_signals`: a sample's x, y → the cell index."""
    return partial(_inverse, ncols)


def grid10_signals(obs: Any, info: Any, env: Any) -> dict[str, float]:
    """:func:`cell_signals` of the 10 × 10 world (``--signals`` takes a function)."""
    return _signals(10, obs, info, env)


def grid10_cell(obs: Any, sample: dict[str, float]) -> int:
    """:func:`cell_inverse` of the 10 × 10 world (``--inverse``)."""
    return _inverse(10, obs, sample)


def _buffer(obs, actions, rewards, reached: bool, agent_xy, seed: int | None):
    from minari.data_collector import EpisodeBuffer
    n = len(actions)
    if len(obs) != n + 1 or len(rewards) != n or n == 0:
        raise ValueError(f"an episode of {n} steps needs {n + 1} observations and {n} "
                         f"rewards, not {len(obs)} and {len(rewards)}")
    last = np.zeros(n, dtype=bool)
    last[-1] = True
    return EpisodeBuffer(seed=seed, observations=np.asarray(obs, dtype=np.int64),
                         actions=np.asarray(actions, dtype=np.int64),
                         rewards=np.asarray(rewards, dtype=np.float64),
                         terminations=last & reached, truncations=last & (not reached),
                         infos={"agent_xy": np.asarray(agent_xy, dtype=np.int64)})


def write_episodes(new_id: str, episodes: Iterable[tuple], shape: tuple[int, int],
                   description: str, chunk: int = 256, replace: bool = False):
    """A new local dataset of grid episodes ``(observations, actions, rewards, reached,
    agent_xy, seed)``, written ``chunk`` episodes at a time (never all held); returns it.
    ``replace``: delete a dataset of that id first (a pipeline re-run)."""
    import gymnasium as gym
    import minari
    if replace:
        remove_dataset(new_id)
    it = iter(episodes)
    first = [_buffer(*ep) for ep in _take(it, chunk)]
    if not first:
        raise ValueError(f"{new_id}: no episodes to write")
    with warnings.catch_warnings():      # minari warns of each optional metadata field
        warnings.simplefilter("ignore")
        data = minari.create_dataset_from_buffers(
            new_id, first, observation_space=gym.spaces.Discrete(shape[0] * shape[1]),
            action_space=gym.spaces.Discrete(4), algorithm_name="tbtc grid-world pipeline",
            author="tbtc", author_email="tbtc@localhost",
            code_permalink="examples/gridworld/dataset.py", description=description)
    while block := [_buffer(*ep) for ep in _take(it, chunk)]:
        data.storage.update_episodes(block)
    return minari.load_dataset(new_id)


def _take(it: Iterator, n: int) -> list:
    out = []
    for item in it:
        out.append(item)
        if len(out) == n:
            break
    return out


def read_traces(data_id: str, ncols: int) -> list[tuple[dict[str, Any], dict[str, np.ndarray]]]:
    """(episode metadata, columns x, y, t) of each episode of a local dataset, in order,
    read with ``tbtc.data.from_minari``."""
    import minari

    from tbtc.data import from_minari
    data = minari.load_dataset(data_id)
    metas = data.storage.get_episode_metadata(range(data.total_episodes))
    out = []
    for meta, (_, trace) in zip(metas, from_minari(data, cell_signals(ncols)), strict=True):
        cols = {n: np.asarray(trace[n], dtype=np.float64) for n in ("x", "y")}
        cols["t"] = np.arange(len(cols["x"]), dtype=np.float64)
        out.append((meta, cols))
    return out


def grid_dataset_of_walks(new_id: str, count: int, steps: int, shape: tuple[int, int],
                          seed: int = 0):
    """``count`` monotone ``steps``-step walks from the top-left towards the bottom-right
    corner that ignore the obstacles (the scale benchmark's data), written in chunks."""
    rows, cols = shape
    rng = np.random.default_rng(seed)

    def walks():
        for k in range(count):
            moves = np.array([1] * (rows - 1) + [3] * (cols - 1))    # down, right
            rng.shuffle(moves)
            path, acts = [(0, 0)], []
            for mv in moves:
                if rng.random() < 0.15:
                    path.append(path[-1])
                    acts.append(0)                       # a stay, recorded as action 0
                r, c = path[-1]
                path.append((r + 1, c) if mv == 1 else (r, c + 1))
                acts.append(int(mv))
            path = (path + [path[-1]] * steps)[:steps]
            acts = (acts + [1] * steps)[:steps - 1]
            xy = np.array(path)
            yield (xy[:, 0] * cols + xy[:, 1], acts, np.full(steps - 1, -0.1), False, xy, k)

    return write_episodes(new_id, walks(), shape, f"{count} synthetic monotone walks")


def write_demos(size: int, shape: tuple[int, int], demos: list) -> str:
    """The expert's demos (``(checkpoint step, rollout.Episode)`` pairs) as the dataset
    :func:`dataset_id` ``(size, "expert")`` (replacing an earlier run's); returns its id."""
    new_id = dataset_id(size, "expert")
    eps = ((ep.observations, ep.actions, ep.rewards, ep.reached, ep.cells, None)
           for _, ep in demos)
    write_episodes(new_id, eps, shape, f"grid{size}: the expert PPO's demonstrations at "
                   f"checkpoints (steps {sorted({s for s, _ in demos})})", replace=True)
    return new_id


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def write_repaired(size: int, ncols: int, records: list[dict], spec_text: str,
                   options: dict, model: str) -> str:
    """The expert dataset of ``size`` with the repair step's ``records`` (one per demo, in
    order) as the dataset :func:`dataset_id` ``(size, "repaired")``; returns its id."""
    import minari

    from tbtc.data import to_minari
    from tbtc.engine import EpisodeResult
    new_id = dataset_id(size, "repaired")
    remove_dataset(new_id)
    results = []
    for r in records:
        changed = r["status"] == "repaired" and r["columns"] is not None
        cols = ({n: np.asarray(r["columns"][n], dtype=np.float64) for n in ("x", "y")}
                if changed else None)
        failed = r["status"] not in ("repaired", "unchanged")
        results.append(EpisodeResult(r["index"], f"demo {r['index']:02d}", r["status"],
                                     r["runtime"], _num(r["robustness_before"]),
                                     _num(r["robustness_after"]), _num(r["cost"]), cols,
                                     error=(r.get("message") or r["status"]) if failed
                                     else None))
    to_minari(minari.load_dataset(dataset_id(size, "expert")), new_id, results,
              signals=cell_signals(ncols), inverse=cell_inverse(ncols), spec_text=spec_text,
              options=options, model=model)
    return new_id


def spec_text(world: Any) -> str:
    """The text of a world's spec (what the repaired dataset records)."""
    from examples.gridworld.env import SPEC_10, grid_spec_text
    return SPEC_10.read_text() if world.name == "grid10" else grid_spec_text(world.obstacles,
                                                                             world.goal)


def expert_columns(root: Path, expert: dict, ncols: int) -> list[dict]:
    """The demos of the expert step's result read back from its dataset (``root``),
    checked equal to what was recorded, as the repair step's columns."""
    with datasets_at(root):
        back = read_traces(expert["dataset"], ncols)
    out = []
    for r, (_, cols) in zip(expert["demos"], back, strict=True):
        if any(not np.array_equal(cols[k], r["columns"][k]) for k in ("x", "y")):
            raise RuntimeError(f"{expert['dataset']}: demo {r['index']} read back is not "
                               "the one recorded")
        out.append({k: v.tolist() for k, v in cols.items()})
    return out
