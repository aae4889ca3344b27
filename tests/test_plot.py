"""`tbtc eval --plot`: a PNG with the leaf segments, written atomically; bad paths are usage errors."""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")

import tbtc  # noqa: E402
from tbtc.cli import main  # noqa: E402
from tbtc.errors import UsageError  # noqa: E402
from tbtc.plot import _leaves, plot_heatmap  # noqa: E402
from tbtc.rl import Potential  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIP = str(ROOT / "specs" / "shipdeck.tbt")
TRACE = str(ROOT / "examples" / "traces" / "shipdeck_demo.csv")


def test_plot_writes_a_png_and_leaves_no_temp_file(tmp_path, capsys):
    out = tmp_path / "ship.png"
    assert main(["eval", SHIP, TRACE, "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["ship.png"]
    assert "plot written to" in capsys.readouterr().out


def test_plot_into_a_missing_folder_is_a_usage_error(tmp_path, capsys):
    assert main(["eval", SHIP, TRACE, "--plot", str(tmp_path / "no" / "x.png")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_the_plotted_lanes_are_the_leaf_segments():
    spec = tbtc.load(SHIP)
    res = spec.evaluate(TRACE, segments=True)
    assert [s.node for s in _leaves(res.segments)] == ["aligned", "hold", "facing", "land"]


def test_a_potentials_heatmap_is_a_png(tmp_path):
    pot = Potential.from_demos([{"x": [0, 1, 2, 3], "y": [0, 1, 2, 3]}], eps=1.0)
    grid_png, box_png = tmp_path / "grid.png", tmp_path / "box.png"
    plot_heatmap(pot, grid_png, grid=(4, 4))
    plot_heatmap(pot, box_png, bounds=((-1.0, 4.0), (-1.0, 4.0)), resolution=20)
    for png in (grid_png, box_png):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(UsageError, match="exactly one"):
        plot_heatmap(pot, tmp_path / "x.png")
    with pytest.raises(UsageError, match="bounds"):
        plot_heatmap(pot, tmp_path / "x.png", bounds=((1.0, 0.0), (0.0, 1.0)))
