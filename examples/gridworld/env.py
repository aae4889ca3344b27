"""Step 1: the gym-simplegrid world of the spec, its obstacle map and the trace of an episode.

gym-simplegrid takes ``obstacle_map`` as a list of '0'/'1' strings (row by row, '1' an
obstacle), ``reset(options={"start_loc": (row, col), "goal_loc": (row, col)})`` (random
cells when omitted, so :class:`FixedStartGoal` passes them on every reset) and rewards
−0.1 per step, −1 for a move into a wall or off the grid (the agent stays where it is)
and +1 on reaching the goal, which terminates the episode.  It never lets the agent
enter an obstacle: a collision shows in a trace as a bump (staying put), not as an
obstacle cell.  x is the column and y the row, as in specs/gridworld.tbt.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import tbtc

__all__ = ["World", "load_world", "obstacles_of_spec", "read_map", "grid_spec", "grid_spec_text",
           "make_env", "FixedStartGoal", "episode_trace"]

ROOT = Path(__file__).resolve().parents[2]
SPEC_10 = ROOT / "specs" / "gridworld.tbt"
MAPS = ROOT / "examples" / "maps"


@dataclass
class World:
    """A grid task: obstacle array (rows × cols, True = obstacle), spec, map file, start, goal."""

    name: str
    obstacles: np.ndarray
    spec: Any
    map_path: Path | None
    start: tuple[int, int]          # (row, col) as gym-simplegrid takes it
    goal: tuple[int, int]
    source: str                     # where the obstacle map came from

    @property
    def shape(self) -> tuple[int, int]:
        return self.obstacles.shape

    @property
    def obstacle_map(self) -> list[str]:
        return ["".join("1" if v else "0" for v in row) for row in self.obstacles]


def read_map(path: Path) -> np.ndarray:
    """The 0/1 text rows of a map file as a bool array (True = obstacle)."""
    rows = [ln.split("#")[0].strip().replace(" ", "") for ln in path.read_text().splitlines()]
    rows = [r for r in rows if r]
    if not rows or len({len(r) for r in rows}) != 1 or set("".join(rows)) - {"0", "1"}:
        raise ValueError(f"{path}: a map is equal-length rows of 0 and 1")
    return np.array([[c == "1" for c in r] for r in rows])


def obstacles_of_spec(spec: Any, shape: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    """The cells the spec forbids, read from its semantics rather than its text.

    The two-sample trace (cell, goal) satisfies ``reach`` (it ends at the goal), so it
    satisfies the spec exactly when the cell is not an obstacle.
    """
    rows, cols = shape
    out = np.zeros(shape, dtype=bool)
    for y in range(rows):
        for x in range(cols):
            trace = {"x": np.array([x, goal[1]], float), "y": np.array([y, goal[0]], float)}
            out[y, x] = spec.robustness(trace) <= 0
    return out


def grid_spec(obstacles: np.ndarray, goal: tuple[int, int]) -> Any:
    """specs/gridworld.tbt for another map: the same tree over that map's size and cells."""
    rows, cols = obstacles.shape
    return tbtc.loads(grid_spec_text(obstacles, goal), file=f"<grid {rows}x{cols}>")


def grid_spec_text(obstacles: np.ndarray, goal: tuple[int, int]) -> str:
    """The text of :func:`grid_spec`."""
    rows, cols = obstacles.shape
    cells = " or ".join(f"at({x}, {y})" for y, x in zip(*np.nonzero(obstacles)))
    text = (f"let cell_dist(cx, cy) = abs(x - cx) + abs(y - cy)\n"
            f"let at(cx, cy) = cell_dist(cx, cy) < 0.5\n"
            f"signal x : int in [0, {cols - 1}]\nsignal y : int in [0, {rows - 1}]\n"
            f"let reach = F G at({goal[1]}, {goal[0]})\n"
            f"let safe = G not ({cells or 'false'})\n"
            f"tbt main = par[2](reach, safe)\n")
    return text


def load_world(size: int) -> World:
    """The 10 × 10 world of specs/gridworld.tbt, or a size × size map of examples/maps."""
    goal = (size - 1, size - 1)
    path = MAPS / f"grid{size}.txt"
    if size == 10:
        spec = tbtc.load(SPEC_10)
        from_spec = obstacles_of_spec(spec, (10, 10), goal)
        if path.exists():
            obstacles = read_map(path)
            if obstacles.shape != (10, 10) or not np.array_equal(obstacles, from_spec):
                diff = np.argwhere(obstacles != from_spec).tolist() if obstacles.shape == (
                    10, 10) else obstacles.shape
                raise ValueError(f"{path} disagrees with {SPEC_10} at (row, col) {diff}")
            return World("grid10", obstacles, spec, path, (0, 0), goal,
                         f"{path.relative_to(ROOT)} (agrees with the spec)")
        return World("grid10", from_spec, spec, None, (0, 0), goal,
                     f"cells of {SPEC_10.relative_to(ROOT)} ({path.name} not present)")
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: the {size}×{size} world needs it")
    obstacles = read_map(path)
    return World(f"grid{size}", obstacles, grid_spec(obstacles, goal), path, (0, 0), goal,
                 str(path.relative_to(ROOT)))


def _gym():
    import gymnasium as gym
    import gym_simplegrid  # noqa: F401  (registers SimpleGrid-v0)

    return gym



def FixedStartGoal(env: Any, start: tuple[int, int], goal: tuple[int, int]) -> Any:
    """``env`` whose every reset starts at ``start`` with the goal ``goal`` (row, col)."""
    gym = _gym()

    class _Wrapper(gym.Wrapper):
        def reset(self, *, seed=None, options=None):
            opts = dict(options or {}, start_loc=tuple(start), goal_loc=tuple(goal))
            return self.env.reset(seed=seed, options=opts)

    return _Wrapper(env)


def make_env(world: World, horizon: int = 300) -> Any:
    """gym-simplegrid on the world's map, start and goal fixed, TimeLimit ``horizon``."""
    gym = _gym()
    env = gym.make("SimpleGrid-v0", obstacle_map=world.obstacle_map,
                   max_episode_steps=horizon)
    return FixedStartGoal(env, world.start, world.goal)


def episode_trace(cells: list[tuple[int, int]]) -> dict[str, np.ndarray]:
    """Columns t, x, y of the visited (row, col) cells, the reset cell first."""
    arr = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    return {"t": np.arange(len(arr), dtype=np.float64), "x": arr[:, 1], "y": arr[:, 0]}
