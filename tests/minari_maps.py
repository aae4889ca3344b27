"""Small Minari datasets for the tests, made with Minari's own writer in the folder that
MINARI_DATASETS_PATH names, and the signal maps that read them (``minari_maps:NAME``)."""
from __future__ import annotations

import warnings

import numpy as np

NCOL = 10


def grid_signals(obs, info, env) -> dict[str, float]:
    """The gym-simplegrid cell index ``y * 10 + x`` as the signals x, y."""
    y, x = divmod(int(obs), NCOL)
    return {"x": float(x), "y": float(y)}


def grid_cell(obs, sample) -> int:
    """The inverse of :func:`grid_signals`."""
    return int(round(sample["y"])) * NCOL + int(round(sample["x"]))


def grid_walk(steps: int, rng: np.random.Generator) -> np.ndarray:
    """A monotone walk from (0, 0) towards (9, 9) that ignores the obstacles (x, y rows)."""
    moves = np.array([0] * 9 + [1] * 9)
    rng.shuffle(moves)
    path = [(0, 0)]
    for mv in moves:
        if rng.random() < 0.15:
            path.append(path[-1])
        x, y = path[-1]
        path.append((x + 1, y) if mv == 0 else (x, y + 1))
    path = path[:steps] + [path[-1]] * max(0, steps - len(path))
    return np.array(path, dtype=np.int64)


def grid_dataset(dataset_id: str, episodes: int, steps: int = 31, seed: int = 0,
                 bad: tuple[int, ...] = ()):
    """A dataset of gym-simplegrid-like episodes (Discrete(100) cells, info agent_xy);
    the episodes in ``bad`` leave the map (cell 150: y = 15), which the spec refuses."""
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer
    rng = np.random.default_rng(seed)
    buffers = []
    for k in range(episodes):
        xy = grid_walk(steps, rng)
        cells = xy[:, 1] * NCOL + xy[:, 0]
        if k in bad:
            cells[-1] = 150
        n = len(cells) - 1
        buffers.append(EpisodeBuffer(
            seed=k, observations=cells, actions=rng.integers(0, 4, n),
            rewards=np.zeros(n), terminations=np.zeros(n, bool),
            truncations=np.r_[np.zeros(n - 1, bool), True],
            infos={"agent_xy": xy[:, ::-1].copy()}))
    with warnings.catch_warnings():          # minari warns of each metadata field not given
        warnings.simplefilter("ignore")
        return minari.create_dataset_from_buffers(
            dataset_id, buffers, observation_space=gym.spaces.Discrete(200),
            action_space=gym.spaces.Discrete(4), algorithm_name="monotone walk",
            author="tbtc tests", author_email="tests@tbtc",
            code_permalink="tests/minari_maps.py", description="grid walks for tbtc's tests")


def picky_signals(obs, info, env) -> dict[str, float]:
    """:func:`grid_signals`, except that it refuses the cell 10 (x 0, y 1), which only some
    walks visit (in ``grid_dataset(..., 5, seed=0)``: episode 2)."""
    if int(obs) == 10:
        raise KeyError("cell 10")
    return grid_signals(obs, info, env)
