"""Pictures: ``tbtc eval --plot`` (:func:`plot_segments`) and a potential's heatmap.

:func:`plot_segments`: the top lane shows every leaf's witness segment as a bar
(green where the leaf's value there is positive, red otherwise), labelled with
the leaf's name; below, one axis per signal with the same segments shaded; at the
bottom, when given, the robustness signal (LANGUAGE.md §11) with its violated
stretches (ρ ≤ 0) shaded red on every axis.
:func:`plot_heatmap` draws Φ_prox and Φ_safe of a :class:`tbtc.rl.Potential`
(anything with ``pose``, ``poses``, ``eps``, ``prox``, ``safe``).  matplotlib is
imported only here (the ``plot`` extra).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.fileio import atomic_path, check_output

__all__ = ["plot_segments", "plot_heatmap", "violated_stretches"]

_MAX_SIGNALS = 8


def _leaves(segments) -> list:
    return [s for s in segments if s.path.endswith("leaf") and s.lower <= s.upper]


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UsageError("plotting needs matplotlib", None,
                         "install it with: pip install 'tbtc[plot]'") from None
    return plt


def _save(fig, out: Path, dpi: int) -> None:
    plt = _pyplot()
    try:
        with atomic_path(out, suffix=out.suffix or ".png") as tmp:
            fig.savefig(tmp, dpi=dpi, format=out.suffix.lstrip(".").lower() or "png")
    except ValueError as err:                 # a format matplotlib does not know
        raise UsageError(f"cannot write the plot {str(out)!r}: {err}", None,
                         "name a .png, .pdf or .svg file") from None
    finally:
        plt.close(fig)


def violated_stretches(signal: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs [first, last] of positions where ρ ≤ 0.

    >>> violated_stretches(np.array([1.0, -1.0, 0.0, 2.0, -3.0]))
    [(1, 2), (4, 4)]
    """
    bad = np.concatenate([[False], np.asarray(signal) <= 0, [False]])
    edges = np.flatnonzero(bad[1:] != bad[:-1])
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def plot_segments(spec: ir.Spec, trace, result, path: str | os.PathLike, title: str = "",
                  signal: np.ndarray | None = None) -> Path:
    """Write a PNG (or any format matplotlib knows from the suffix) and return its path;
    ``signal`` (the robustness signal) adds an axis below the signals."""
    plt = _pyplot()
    out = check_output(path)
    names = [s.name for s in spec.signals][:_MAX_SIGNALS]
    leaves = _leaves(result.segments)
    t = np.arange(trace.length)
    extra = 0 if signal is None else 1
    fig, axes = plt.subplots(len(names) + 1 + extra, 1, sharex=True, squeeze=False,
                             figsize=(10, 1.2 + 1.6 * (len(names) + 1 + extra)),
                             gridspec_kw={"height_ratios": [max(1, len(leaves)) * 0.35 + 0.6]
                                          + [1.6] * (len(names) + extra)})
    lane = axes[0, 0]
    for row, seg in enumerate(leaves):
        color = "#2e7d32" if seg.robustness > 0 else "#c62828"
        lane.barh(row, seg.upper - seg.lower + 1, left=seg.lower - 0.5, color=color, alpha=0.75)
        lane.text(seg.lower - 0.4, row, f" {seg.node}  ρ={seg.robustness:.3g}", va="center",
                  fontsize=8, color="black")
    lane.set_yticks([])
    lane.set_ylim(-0.7, max(1, len(leaves)) - 0.3)
    lane.invert_yaxis()
    verdict = "satisfied" if result.robustness > 0 else "violated"
    lane.set_title(f"{title}  ρ = {result.robustness:.4g} ({verdict})".strip())
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, name in zip(axes[1:, 0], names):
        ax.plot(t, np.asarray(trace[name]), drawstyle="steps-post" if len(t) < 200 else "default",
                color="#1f3b73", lw=1.2)
        for k, seg in enumerate(leaves):
            ax.axvspan(seg.lower - 0.5, seg.upper + 0.5, color=palette[k % len(palette)],
                       alpha=0.12, lw=0)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    if signal is not None:
        _signal_axis(axes[-1, 0], t, np.asarray(signal, dtype=float), axes[:, 0])
    axes[-1, 0].set_xlabel("sample")
    fig.tight_layout()
    _save(fig, out, 110)
    return out


def _signal_axis(ax, t: np.ndarray, signal: np.ndarray, every) -> None:
    """ρ over time (±∞ drawn at the finite range's edge), violated stretches in red."""
    finite = signal[np.isfinite(signal)]
    top = float(np.abs(finite).max()) if len(finite) else 1.0
    top = top or 1.0
    shown = np.clip(signal, -1.05 * top, 1.05 * top)
    # sample i's value spans [i − ½, i + ½], as the shaded stretches do
    ax.plot(t, shown, drawstyle="steps-mid" if len(t) < 200 else "default", color="black",
            lw=1.2)
    ax.axhline(0.0, color="gray", lw=0.8)
    for first, last in violated_stretches(signal):
        for a in every:
            a.axvspan(first - 0.5, last + 0.5, color="#c62828", alpha=0.15, lw=0)
    ax.set_ylabel("ρ(suffix)")
    ax.grid(alpha=0.3)


def _raster(potential: Any, grid: tuple[int, int] | None,
            bounds: tuple[tuple[float, float], tuple[float, float]] | None,
            resolution: int) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """The query points of the heatmap, the shape of its image, and its extent."""
    if len(potential.pose) != 2:
        raise UsageError(f"a heatmap needs a 2-D pose, this potential has {potential.pose}")
    if (grid is None) == (bounds is None):
        raise UsageError("give exactly one of grid=(W, H) or bounds=((x0, x1), (y0, y1))")
    if grid is not None:
        w, h = (int(v) for v in grid)
        if w < 1 or h < 1:
            raise UsageError(f"grid must be (W ≥ 1, H ≥ 1), got {grid}")
        xs, ys = np.arange(w, dtype=float), np.arange(h, dtype=float)
        extent: tuple[float, ...] = (-0.5, w - 0.5, h - 0.5, -0.5)
    else:
        (x0, x1), (y0, y1) = bounds  # type: ignore[misc]
        if not (x0 < x1 and y0 < y1) or resolution < 2:
            raise UsageError(f"bounds must be ((x0 < x1), (y0 < y1)) and resolution ≥ 2, "
                             f"got {bounds}, {resolution}")
        xs, ys = np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution)
        extent = (x0, x1, y0, y1)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1), np.array(gy.shape), extent


def plot_heatmap(potential: Any, path: str | os.PathLike, grid: tuple[int, int] | None = None,
                 bounds: tuple[tuple[float, float], tuple[float, float]] | None = None,
                 resolution: int = 200) -> Path:
    """Write Φ_prox = exp(−d) and Φ_safe = −1[d > ε] of ``potential`` side by side, the
    demonstrated poses on top, and return the path.

    ``grid=(W, H)`` evaluates the cell centres 0..W−1 × 0..H−1 (a grid world, y down
    as in gym-simplegrid); ``bounds=((x0, x1), (y0, y1))`` evaluates a ``resolution``
    × ``resolution`` raster.  Needs matplotlib.
    """
    pts, shape, extent = _raster(potential, grid, bounds, resolution)
    plt = _pyplot()
    out = check_output(path)
    layers = [("Φ_prox = exp(−d)", potential.prox(pts)),
              (f"Φ_safe = −1[d > {potential.eps:g}]", potential.safe(pts))]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, (title, values) in zip(axes, layers):
        image = ax.imshow(np.asarray(values).reshape(shape), extent=extent,
                          origin="upper" if grid is not None else "lower", cmap="viridis",
                          aspect="auto" if grid is None else "equal")
        ax.scatter(potential.poses[:, 0], potential.poses[:, 1], s=12, c="red",
                   label="demo poses")
        ax.set_title(title)
        ax.set_xlabel(potential.pose[0])
        ax.set_ylabel(potential.pose[1])
        fig.colorbar(image, ax=ax)
    axes[0].legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    _save(fig, out, 100)
    return out
