"""Step 3: repair each demonstration that violates the spec (tbtc.milp.repair).

Demonstrations that already satisfy the spec come back ``unchanged``; a
violating one is repaired under the grid dynamics of the world's map
(``Grid.from_file``: 4-neighbour moves or staying, never into an obstacle), with
``method`` "milp", "landmark" or "milp+landmark" (the MILP within the time
limit, then the landmark LPs within another).
Only ``repaired`` and ``unchanged`` traces go into the potentials; the others
(infeasible, time limit, failed) are reported and left out.  When
``tbtc.milp.dynamics`` or ``tbtc.milp.repair`` cannot be imported the step
reports ``unavailable`` for every violating demo: nothing is faked.
"""
from __future__ import annotations

import time
import traceback
from typing import Any

import numpy as np

from examples.gridworld.env import load_world

__all__ = ["repair_available", "repair_one", "REPAIRED_OK"]

REPAIRED_OK = ("repaired", "unchanged")


def repair_available() -> tuple[bool, str]:
    """Whether repair(spec, trace, Grid.from_file(map)) can run here, and why not."""
    try:
        from tbtc.milp.dynamics import Grid  # noqa: F401
        from tbtc.milp.repair import repair  # noqa: F401
    except Exception as exc:          # an import error or a half-written module
        return False, f"{type(exc).__name__}: {exc}"
    return True, ""


def _model(world: Any) -> Any:
    from tbtc.milp.dynamics import Grid

    if world.map_path is not None:
        return Grid.from_file(world.map_path)
    return Grid(world.obstacles)


def repair_one(job: dict) -> dict:
    """Repair one demo: ``job`` = size, index, columns (t, x, y), method, time_limit."""
    t0 = time.perf_counter()
    world = load_world(job["size"])
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in job["columns"].items()}
    base = dict(index=job["index"], length=len(cols["x"]))
    ok, why = repair_available()
    if not ok:
        rho = world.spec.robustness({"x": cols["x"], "y": cols["y"]})
        status = "unchanged" if rho > 0 else "unavailable"
        return dict(base, status=status, cost=0.0 if rho > 0 else None, runtime=0.0,
                    robustness_before=rho, robustness_after=rho if rho > 0 else None,
                    message=why, columns=job["columns"] if rho > 0 else None)
    from tbtc.milp.repair import repair

    methods = job["method"].split("+")        # "milp+landmark": MILP, then landmarks
    try:
        for method in methods:
            res = repair(world.spec, cols, _model(world), method=method,
                         time_limit=job["time_limit"])
            if res.status in REPAIRED_OK:
                break
    except Exception as exc:
        return dict(base, status="failed", cost=None, runtime=time.perf_counter() - t0,
                    robustness_before=None, robustness_after=None,
                    message=f"{type(exc).__name__}: {exc} "
                            f"{traceback.format_exc(limit=3).splitlines()[-2:]}",
                    columns=None)
    good = res.status in REPAIRED_OK
    out = {k: np.asarray(res.trace[k]).tolist() for k in res.trace.names} if good else None
    if out is not None and "t" not in out:
        out["t"] = cols["t"].tolist()
    return dict(base, status=res.status, cost=float(res.cost) if good else None,
                method=method, runtime=time.perf_counter() - t0,
                hit_time_limit=bool(res.runtime >= 0.98 * job["time_limit"])
                if job["time_limit"] else False, robustness_before=float(res.robustness_before),
                robustness_after=float(res.robustness_after) if good else None,
                message=res.message, columns=out)
