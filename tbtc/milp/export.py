"""Write a model as a free-format MPS or CPLEX LP file, readable by any MILP solver.

HiGHS writes the file (``Highs.writeModel`` after ``passModel``); names come from the
model's blocks, ``block[i]`` becoming ``block_i`` with anything outside ``[A-Za-z0-9_]``
replaced by ``_``, so that both formats parse them.  The file is written atomically
(:func:`tbtc.fileio.atomic_path`), so a reader never sees half a file.
"""
from __future__ import annotations

import re
from pathlib import Path

from tbtc.errors import SolverUnavailable, UsageError, optional_import
from tbtc.fileio import atomic_path, check_output
from tbtc.milp.model import Model
from tbtc.milp.solvers.highs import HighsSolver, _quiet_highs

__all__ = ["write_model", "FORMATS"]

FORMATS = ("mps", "lp")
_UNSAFE = re.compile(r"[^A-Za-z0-9_]")


def _names(blocks, total: int, prefix: str) -> list[str]:
    """One unique, format-safe name per index; indices outside every block get ``prefix_i``."""
    names = [f"{prefix}_{i}" for i in range(total)]
    for b in blocks:
        base = _UNSAFE.sub("_", b.name) or prefix
        if not (base[0].isalpha() and base[0] not in "eE"):   # LP reads e1 as an exponent
            base = f"{prefix}_{base}"
        for i in range(b.stop - b.start):
            names[b.start + i] = f"{base}_{i}"
    seen: dict[str, int] = {}
    for i, n in enumerate(names):           # two blocks may share a name: number the repeats
        if n in seen:
            seen[n] += 1
            names[i] = f"{n}_{seen[n]}"
        seen.setdefault(names[i], 0)
    return names


def write_model(model: Model, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``model`` to ``path`` as ``fmt`` ("mps" or "lp"; default: from the suffix, else mps).

    Returns the path written.  The quadratic term, if any, is written too (QMATRIX / [ ]/2).
    """
    path = Path(path)
    if fmt is None:
        fmt = path.suffix.lstrip(".").lower() if path.suffix.lower() in (".mps", ".lp") else "mps"
    if fmt not in FORMATS:
        raise UsageError(f"unknown model format {fmt!r}", None, "use mps or lp")
    check_output(path)
    highspy = optional_import("highspy", "writing MPS/LP files needs HiGHS",
                              "pip install highspy", SolverUnavailable)
    lp = HighsSolver._lp(model, highspy)
    lp.model_name_ = _UNSAFE.sub("_", model.name) or "tbtc"
    lp.col_names_ = _names(model.var_blocks, model.num_vars, "x")
    lp.row_names_ = _names(model.row_blocks, model.num_rows, "r")
    h = _quiet_highs(highspy)
    h.setOptionValue("output_flag", False)
    HighsSolver._pass(h, highspy, model, lp)
    with atomic_path(path, suffix=f".{fmt}") as tmp:     # HiGHS reads the format from it
        if h.writeModel(str(tmp)) == highspy.HighsStatus.kError:
            raise UsageError(f"HiGHS could not write {str(path)!r}")
    return path
