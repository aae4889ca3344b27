"""``tbtc eval --plot``: the trace's signals over time with the leaf segments shaded.

The top lane shows every leaf's witness segment as a bar (green where the leaf's
value there is positive, red otherwise), labelled with the leaf's name; below,
one axis per signal with the same segments shaded.  matplotlib is imported only
here (the ``plot`` extra).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.fileio import atomic_path, check_output

__all__ = ["plot_segments"]

_MAX_SIGNALS = 8


def _leaves(segments) -> list:
    return [s for s in segments if s.path.endswith("leaf") and s.lower <= s.upper]


def plot_segments(spec: ir.Spec, trace, result, path: str | os.PathLike, title: str = "") -> Path:
    """Write a PNG (or any format matplotlib knows from the suffix) and return its path."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UsageError("plotting needs matplotlib", None,
                         "install it with: pip install 'tbtc[plot]'") from None
    out = check_output(path)
    names = [s.name for s in spec.signals][:_MAX_SIGNALS]
    leaves = _leaves(result.segments)
    t = np.arange(trace.length)
    fig, axes = plt.subplots(len(names) + 1, 1, sharex=True, squeeze=False,
                             figsize=(10, 1.2 + 1.6 * (len(names) + 1)),
                             gridspec_kw={"height_ratios": [max(1, len(leaves)) * 0.35 + 0.6]
                                          + [1.6] * len(names)})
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
    axes[-1, 0].set_xlabel("sample")
    fig.tight_layout()
    try:
        with atomic_path(out, suffix=out.suffix or ".png") as tmp:
            fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".").lower() or "png")
    except ValueError as err:                 # a format matplotlib does not know
        raise UsageError(f"cannot write the plot {str(out)!r}: {err}", None,
                         "name a .png, .pdf or .svg file") from None
    finally:
        plt.close(fig)
    return out
