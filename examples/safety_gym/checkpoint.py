"""Mid-run checkpoints of a ``train`` job, so that a killed run resumes, not restarts (issue #14).

Every ``every`` PPO updates (at the start of the next rollout, when the update is done and
the env step counters equal the model's ``num_timesteps``), :class:`Checkpoint` writes

- ``checkpoints/<run>-<steps>.zip``: SB3's ``model.save`` (policy, optimiser, step count);
- ``checkpoints/<run>.json``: ``steps``, that zip's name and :meth:`EpisodeLog.state`
  (env steps, cost, episodes, successes: the training cost rate goes on counting from there),

each through a temporary file and a rename (:func:`tbtc.fileio.atomic_path`), the JSON last:
whatever moment the process dies, the JSON names a complete zip of the same step count.  The
older zip goes after the JSON points past it.  The training-episode CSV is kept up to that
step (:meth:`EpisodeLog.restore` drops the rows a killed run wrote after it); the episode in
progress at the checkpoint is lost (its steps and cost stay counted), and the resumed run
starts a new one with the env seeded by ``seed + steps``, so it is a continuation, not a
bit-identical replay.  A finished run removes its checkpoints (its result and ``<run>.zip``
are the record).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from examples.safety_gym.agents import EpisodeLog
from tbtc.fileio import atomic_path, atomic_write

__all__ = ["Checkpoint", "checkpoint_callback"]


class Checkpoint:
    """The checkpoint files of run ``name`` in ``folder`` (see the module doc)."""

    def __init__(self, folder: Path, name: str) -> None:
        self.folder, self.name = Path(folder), name
        self.state_path = self.folder / f"{name}.json"

    def _zips(self) -> list[Path]:
        return sorted(self.folder.glob(f"{self.name}-*.zip"))

    def load(self) -> dict[str, Any] | None:
        """The last checkpoint's state (``steps``, ``model``: the zip's path, ``log``), or None."""
        if not self.state_path.exists():
            return None
        state = json.loads(self.state_path.read_text(encoding="utf-8"))
        model = self.folder / state["model"]
        return dict(state, model=model) if model.exists() else None

    def remove_temporaries(self) -> None:
        """Remove the temporary files of a save that a kill interrupted (only the run's own
        process may: another save may be writing them)."""
        for tmp in [*self.folder.glob(f".{self.name}-*.zip.*"),
                    *self.folder.glob(f".{self.name}.json.*")]:
            tmp.unlink(missing_ok=True)

    def save(self, model: Any, log: EpisodeLog) -> None:
        """Write ``model`` and ``log``'s counters at ``model.num_timesteps``."""
        steps = int(model.num_timesteps)
        if log.steps != steps:
            raise RuntimeError(f"checkpoint at {steps} model steps but {log.steps} env steps: "
                               "it must be taken between two rollouts")
        self.folder.mkdir(parents=True, exist_ok=True)
        zip_path = self.folder / f"{self.name}-{steps}.zip"
        with atomic_path(zip_path) as tmp:
            model.save(tmp)
        state = dict(steps=steps, model=zip_path.name, log=log.state())
        atomic_write(self.state_path, json.dumps(state, indent=1) + "\n")
        for old in self._zips():
            if old != zip_path:
                old.unlink(missing_ok=True)

    def clear(self) -> None:
        """Remove the checkpoint files (the run finished)."""
        self.state_path.unlink(missing_ok=True)
        for path in self._zips():
            path.unlink(missing_ok=True)


def checkpoint_callback(checkpoint: Checkpoint, log: EpisodeLog, every: int) -> Any:
    """An SB3 callback that calls ``checkpoint.save`` after every ``every``-th update."""
    from stable_baselines3.common.callbacks import BaseCallback

    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"checkpoint_every is a number of updates >= 1, got {every!r}")

    class _Callback(BaseCallback):
        def _init_callback(self) -> None:
            self._updates = 0
            self._start = self.model.num_timesteps

        def _on_rollout_start(self) -> None:     # the previous rollout's update is done
            if self.model.num_timesteps == self._start:
                return
            self._updates += 1
            if self._updates % every == 0:
                checkpoint.save(self.model, log)

        def _on_step(self) -> bool:
            return True

    return _Callback()
