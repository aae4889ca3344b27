"""The pipeline's jobs (expert, repairs, the (condition, seed) PPO runs) as Ray tasks.

``python -m examples.gridworld --engine ray [--address ADDR]``: without an address a local
Ray instance of ``--workers`` CPUs (its workers at this process's priority, as
:class:`tbtc.engine.RayEngine` starts one), with it an existing cluster, whose nodes need
this repository at the same path (a shared file system: the jobs read the maps and specs
and write the demos, datasets and models under ``--out``).  A task whose worker dies is
retried twice.  Each task runs with one torch thread, as a pool worker does.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator

from examples.gridworld.env import ROOT

__all__ = ["RayJobs"]


def _call(fn: Callable[[dict], dict], job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    return fn(job)


class RayJobs:
    """What ``pipeline._map`` needs of a pool, on Ray."""

    def __init__(self, workers: int, address: str | None = None) -> None:
        try:
            import ray
        except ModuleNotFoundError:
            raise SystemExit("error: --engine ray needs Ray; pip install 'tbtc[ray]'") from None
        from tbtc.engine import local_priority
        self.ray, self.started = ray, not ray.is_initialized()
        path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
        env = {"env_vars": {"PYTHONPATH": path}}
        if self.started and address:
            try:
                ray.init(address=address, runtime_env=env, log_to_driver=False)
            except ConnectionError as err:
                raise SystemExit(f"error: cannot reach the Ray cluster at {address!r}: {err}"
                                 ) from None
        elif self.started:
            with local_priority():
                ray.init(num_cpus=max(1, workers), include_dashboard=False,
                         log_to_driver=False, runtime_env=env)

    def map_jobs(self, fn: Callable[[dict], dict], jobs: list[dict]
                 ) -> Iterator[tuple[dict, dict]]:
        """(job, result) pairs as the tasks finish."""
        ray = self.ray
        task = ray.remote(max_retries=2)(_call)
        refs = {task.remote(fn, job): job for job in jobs}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            yield refs.pop(done[0]), ray.get(done[0])

    def shutdown(self, cancel_futures: bool = False) -> None:
        if self.started:
            self.ray.shutdown()
