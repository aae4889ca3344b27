"""Each dynamics model admits exactly the feasible motions; map and LTI files are read strictly."""
from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest

import tbtc
from tbtc.errors import EncodingError, ModelError, UsageError
from tbtc.milp.dynamics import LTI, Dubins, Grid, SingleIntegrator
from tbtc.milp.model import Model, Status
from tbtc.milp.repair import repair
from tbtc.milp.solvers import solve
from tbtc.model_syntax import parse_model

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "examples" / "maps"


def feasible(dyn, trace: dict[str, list[float]], free_start: bool = False,
             original: dict[str, list[float]] | None = None, lb=-50.0, ub=50.0) -> bool:
    """Whether the states fixed to ``trace`` satisfy the model (original defaults to trace)."""
    n = len(next(iter(trace.values())))
    m = Model()
    states = {s: m.add_vars(n, lb, ub, name=s) for s in trace}
    orig = {s: np.asarray(v, float) for s, v in (original or trace).items()}
    dyn.constrain(m, states, orig, n, free_start)
    for s, v in trace.items():
        m.fix(states[s], np.asarray(v, float))
    sol = solve(m, "highs")
    assert sol.status in (Status.OPTIMAL, Status.INFEASIBLE), sol
    return sol.status is Status.OPTIMAL


def path(*cells: tuple[int, int]) -> dict[str, list[float]]:
    return {"x": [c[0] for c in cells], "y": [c[1] for c in cells]}


@pytest.fixture
def grid() -> Grid:
    return Grid.from_file(MAPS / "grid10.txt")


# ----------------------------------------------------------------------------- grid
def test_grid_admits_a_legal_path_with_stays(grid: Grid) -> None:
    assert feasible(grid, path((0, 0), (1, 0), (1, 1), (1, 1), (0, 1), (0, 2), (1, 2)))


@pytest.mark.parametrize("bad, why", [
    (path((0, 0), (1, 1)), "diagonal"),
    (path((0, 0), (2, 0)), "jump"),
    (path((1, 1), (1, 2), (2, 2)), "obstacle"),
    (path((9, 0), (10, 0)), "off the map"),
])
def test_grid_refuses_illegal_steps(grid: Grid, bad, why: str) -> None:
    assert not feasible(grid, bad), why


def test_grid_without_stay_refuses_standing_still(grid: Grid) -> None:
    still = path((0, 0), (0, 0))
    assert feasible(grid, still)
    assert not feasible(Grid(grid.obstacles, stay=False), still)
    assert feasible(Grid(grid.obstacles, stay=False), path((0, 0), (0, 1), (0, 0)))


def test_grid_fixes_the_start_unless_free(grid: Grid) -> None:
    moved = path((1, 0), (1, 1))
    original = path((0, 0), (0, 1))
    assert not feasible(grid, moved, original=original)
    assert feasible(grid, moved, free_start=True, original=original)
    assert not feasible(grid, path((2, 2), (1, 2)), free_start=True)


def test_grid_free_start_needs_a_whole_cell() -> None:
    g = Grid(np.zeros((3, 3), bool))
    assert not feasible(g, {"x": [0.5, 1.5], "y": [0.0, 0.0]}, free_start=True)


def test_grid_start_on_an_obstacle_or_off_a_cell_is_an_encoding_error(grid: Grid) -> None:
    for start in [(2, 2), (0.5, 0), (-1, 0)]:
        with pytest.raises(EncodingError, match="starts"):
            feasible(grid, path(start, start))


@pytest.mark.parametrize("stay", [True, False])
def test_grid_feasible_steps_are_exactly_the_legal_moves(stay: bool) -> None:
    obstacles = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1]], bool)
    g = Grid(obstacles, stay=stay)
    cells = list(itertools.product(range(3), range(3)))          # (x, y)
    for a, b in itertools.product(cells, cells):
        dist = abs(a[0] - b[0]) + abs(a[1] - b[1])
        legal = (not obstacles[a[1], a[0]] and not obstacles[b[1], b[0]]
                 and (dist == 1 or (stay and dist == 0)))
        assert feasible(g, path(a, b), free_start=True) == legal, (a, b)


def test_grid_boxes_partition_the_free_cells() -> None:
    for name in ("grid10.txt", "grid15.txt", "grid20.txt"):
        g = Grid.from_file(MAPS / name)
        cover = np.zeros(g.obstacles.shape, dtype=int)
        for x0, x1, y0, y1 in g.boxes():
            cover[y0:y1 + 1, x0:x1 + 1] += 1
        np.testing.assert_array_equal(cover, ~g.obstacles)
    assert len(Grid.from_file(MAPS / "grid10.txt").boxes()) == 13
    assert Grid(np.array([[0, 1, 0]] * 3, bool)).boxes().tolist() == [[0, 0, 0, 2],
                                                                      [2, 2, 0, 2]]


def test_grid10_obstacles_are_the_cells_the_gridworld_spec_avoids(grid: Grid) -> None:
    spec = (ROOT / "specs" / "gridworld.tbt").read_text()
    block = spec[spec.index("let avoidCollision"): spec.index("let reach ")]
    cells = {(int(x), int(y)) for x, y in re.findall(r"at\((\d+), *(\d+)\)", block)}
    ys, xs = np.nonzero(grid.obstacles)
    assert set(zip(xs.tolist(), ys.tolist())) == cells
    assert grid.obstacles.shape == (10, 10)


@pytest.mark.parametrize("name, n", [("grid10.txt", 10), ("grid15.txt", 15), ("grid20.txt", 20)])
def test_bundled_maps_have_free_corners(name: str, n: int) -> None:
    g = Grid.from_file(MAPS / name)
    assert g.obstacles.shape == (n, n) and g.obstacles.any()
    assert not g.obstacles[0, 0] and not g.obstacles[-1, -1]


def test_map_files_allow_spaces_comments_and_blank_lines(tmp_path: Path) -> None:
    f = tmp_path / "m.txt"
    f.write_text("# a map\n\n010\n0 0 1   # trailing comment\n\t1 0 0\n")
    assert Grid.from_file(f).obstacles.astype(int).tolist() == [[0, 1, 0], [0, 0, 1], [1, 0, 0]]


@pytest.mark.parametrize("text, line, match", [
    ("010\n0x0\n", 2, "unexpected 'x'"),
    ("010\n01\n", 2, "2 cells"),
    ("# nothing\n\n", None, "no rows"),
])
def test_map_file_errors_name_the_file_and_line(tmp_path: Path, text, line, match) -> None:
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(ModelError, match=match) as info:
        Grid.from_file(f)
    if line is not None:
        assert info.value.span.file == str(f) and info.value.span.line == line
    else:
        assert str(f) in str(info.value)


def test_missing_map_file_is_a_usage_error(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="cannot read grid map"):
        Grid.from_file(tmp_path / "nope.txt")


# ----------------------------------------------------------------------------- integrator
def test_integrator_enforces_the_speed_limit_per_axis() -> None:
    dyn = SingleIntegrator(v=2.0, dt=0.5)
    assert feasible(dyn, {"x": [0, 1, 0, -1], "y": [0, 0.5, 1.5, 0.5]})
    assert not feasible(dyn, {"x": [0, 1.01], "y": [0, 0]})
    assert not feasible(dyn, {"x": [0, 0], "y": [0, -1.2]})
    assert not feasible(dyn, {"x": [1, 1], "y": [0, 0]}, original={"x": [0, 1], "y": [0, 0]})
    assert feasible(dyn, {"x": [1, 1], "y": [0, 0]}, free_start=True,
                    original={"x": [0, 1], "y": [0, 0]})


def test_integrator_governs_only_its_signals() -> None:
    dyn = SingleIntegrator(v=1.0, dt=1.0, signals=("p",))
    assert feasible(dyn, {"p": [0, 1, 2], "q": [0, 5, -5]})
    with pytest.raises(EncodingError, match="'p'"):
        feasible(dyn, {"x": [0, 1]})


# ----------------------------------------------------------------------------- dubins
def test_dubins_moves_along_the_fixed_heading_at_bounded_speed() -> None:
    dyn = Dubins(v=1.0, w=1.0, dt=1.0)
    th = [0.0, np.pi / 4, np.pi / 4]
    s = np.sqrt(0.5)
    ok = {"x": [0, 1, 1 + 0.5 * s], "y": [0, 0, 0.5 * s], "heading": th}
    assert feasible(dyn, ok)
    sideways = dict(ok, y=[0, 0.2, 0.2 + 0.5 * s])
    assert not feasible(dyn, sideways, original=ok)
    backwards = dict(ok, x=[0, -1, -1])
    assert not feasible(dyn, backwards, original=ok)
    too_fast = dict(ok, x=[0, 1.2, 1.2])
    assert not feasible(dyn, too_fast, original=ok)


def test_dubins_heading_column_must_respect_the_turn_rate() -> None:
    dyn = Dubins(v=1.0, w=0.5, dt=1.0)
    with pytest.raises(EncodingError, match="turns by"):
        dyn.headings({"x": [0, 1, 1], "y": [0, 0, 1], "heading": [0, np.pi / 2, np.pi / 2]}, 3)
    assert dyn.headings({"heading": [3.1, -3.1, 3.0]}, 3) == pytest.approx([3.1, -3.1])


def test_dubins_estimated_headings_are_rate_limited() -> None:
    dyn = Dubins(v=1.0, w=0.5, dt=1.0, heading=None)
    th = dyn.headings({"x": [0, 1, 1, 1, 1], "y": [0, 0, 0, 1, 2]}, 5)
    assert th == pytest.approx([0.0, 0.0, 0.5, 1.0])
    assert np.all(np.abs(np.diff(th)) <= 0.5 + 1e-12)


# ----------------------------------------------------------------------------- LTI
def double_integrator() -> LTI:
    dt = 0.1
    return LTI([[1, dt], [0, 1]], [[0.5 * dt * dt], [dt]], [-1.0], [1.0], ("p", "v"))


def rollout(dyn: LTI, x0, u) -> dict[str, list[float]]:
    xs = [np.asarray(x0, float)]
    for ut in u:
        xs.append(dyn.A @ xs[-1] + dyn.B @ np.atleast_1d(ut))
    arr = np.array(xs)
    return {s: arr[:, i].tolist() for i, s in enumerate(dyn.signals)}


def test_lti_admits_a_rollout_and_refuses_a_perturbed_one() -> None:
    dyn = double_integrator()
    u = np.random.default_rng(1).uniform(-1, 1, 12)
    trace = rollout(dyn, [0.3, -0.2], u)
    assert feasible(dyn, trace)
    bumped = {k: list(v) for k, v in trace.items()}
    bumped["p"][5] += 1e-3
    assert not feasible(dyn, bumped, original=trace)
    assert not feasible(dyn, rollout(dyn, [0.3, -0.2], np.r_[u[:3], 1.5]))


def test_lti_reads_json_and_npz(tmp_path: Path) -> None:
    spec = {"signals": ["p", "v"], "A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]],
            "u_min": [-1], "u_max": [1]}
    (tmp_path / "m.json").write_text(json.dumps(spec))
    np.savez(tmp_path / "m.npz", **spec)
    for name in ("m.json", "m.npz"):
        dyn = LTI.from_file(tmp_path / name)
        assert dyn.signals == ("p", "v") and dyn.B.shape == (2, 1)


@pytest.mark.parametrize("change, match", [
    ({"A": [[1, 0]]}, "A is 1×2, expected 2×2"),
    ({"B": [[1], [2], [3]]}, "B is 3×1, expected 2 rows"),
    ({"u_min": [-1, -1]}, "u_min and u_max need 1"),
    ({"u_min": [2]}, "u_min exceeds u_max"),
])
def test_lti_shape_errors_say_what_is_expected(tmp_path: Path, change, match) -> None:
    spec = {"signals": ["p", "v"], "A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]],
            "u_min": [-1], "u_max": [1], **change}
    (tmp_path / "m.json").write_text(json.dumps(spec))
    with pytest.raises(ModelError, match=re.escape(match)):
        LTI.from_file(tmp_path / "m.json")


def test_lti_file_errors(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="does not exist"):
        LTI.from_file(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ModelError, match="not valid JSON"):
        LTI.from_file(tmp_path / "bad.json")
    (tmp_path / "part.json").write_text('{"A": [[1]]}')
    with pytest.raises(ModelError, match="lacks signals, B, u_min, u_max"):
        LTI.from_file(tmp_path / "part.json")


_THROUGH = """signal x, y : real in [-3, 3]
signal hx, hy : real
tbt main = par[2](F (x >= 0.9), G (hypot(x - hx, y - hy) > 0.2))
"""


def test_a_dubins_car_that_may_steer_goes_round_a_disk_on_its_recorded_line() -> None:
    """The recording drives straight through the disk's centre to x = 1: with its headings
    fixed no repair exists (it must pass the disk); with steer=0.5 the landmark LP (tangent rows tilted to one side,
    tbtc.milp.witness_rows) finds one, the car's turn rate within w and its headings
    within steer of the recording's (the repaired steps' directions)."""
    n, dt = 80, 0.05
    x = np.linspace(-1.0, 1.0, n)
    d = {"x": x, "y": np.zeros(n), "heading": np.zeros(n),
         "hx": np.full(n, 0.01), "hy": np.full(n, 0.0)}
    spec = tbtc.loads(_THROUGH)
    fixed = repair(spec, d, Dubins(v=1.0, w=2.0, dt=dt), method="landmark", time_limit=5)
    assert fixed.status != "repaired"
    res = repair(spec, d, Dubins(v=1.0, w=2.0, dt=dt, steer=0.5), method="landmark")
    assert res.status == "repaired"
    assert res.solver_stats.get("landmark") == "witness atoms"
    assert res.solver_stats["num_integer"] == 0
    rx, ry = np.asarray(res.trace["x"]), np.asarray(res.trace["y"])
    assert np.hypot(rx - 0.01, ry).min() > 0.2
    step = np.hypot(np.diff(rx), np.diff(ry))
    moving = step > 1e-6
    direction = np.arctan2(np.diff(ry), np.diff(rx))[moving]
    assert np.abs(direction).max() <= 0.5 + 0.1     # linearized: within steer, to first order


def test_steer_is_parsed_and_checked() -> None:
    assert parse_model("dubins:v=1,w=2,dt=0.1,steer=0.3").steer == 0.3
    with pytest.raises(UsageError, match="steer"):
        Dubins(v=1.0, w=2.0, dt=0.1, steer=0.0)
