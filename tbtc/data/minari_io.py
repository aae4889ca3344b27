"""Minari datasets as traces, and repaired traces as a new Minari dataset.

An episode of T steps holds T+1 observations (the reset one first) and infos of the same
length; a *signal map* (the reward wrappers' notion, :mod:`tbtc.rl.signals`) turns step
k's ``(observation, info, env)`` into the spec's sample k, so the trace has T+1 samples.
``env`` is ``None`` here: a dataset is read without making its environment.  Without a
map, a Dict observation space is read key by key (each a number per step).

An *inverse map* ``(observation, sample) -> observation`` writes a repaired sample back
into its observation.  Every episode written by :class:`MinariWriter` also carries the
trace tbtc judged (repaired, or as recorded) in ``infos["tbtc"]``, one array per signal,
and per-episode metadata ``tbtc_status``, ``tbtc_robustness_before``,
``tbtc_robustness_after``, ``tbtc_cost`` (``get_episode_metadata``).  The dataset is
written beside its final folder and renamed into place when complete, so a reader finds
the whole dataset or none.  Only local datasets are read (``MINARI_DATASETS_PATH``, else
``~/.minari/datasets``); nothing is downloaded.
"""
from __future__ import annotations

import contextlib
import inspect
import os
import shutil
import uuid
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tbtc.engine import Episode, EpisodeResult
from tbtc.errors import TbtError, TraceError, UsageError, optional_import
from tbtc.rl.signals import SignalMap
from tbtc.trace import Trace

__all__ = ["open_dataset", "episode_columns", "minari_episodes", "from_minari", "MinariWriter",
           "InverseMap", "MINARI_HINT", "datasets_at", "remove_dataset"]

InverseMap = Callable[[Any, Mapping[str, float]], Any]
MINARI_HINT = "pip install 'tbtc[data]'"


def _minari():
    return optional_import("minari", "Minari datasets need minari", MINARI_HINT)


def open_dataset(dataset_or_id: Any):
    """A local :class:`minari.MinariDataset` by id (or the dataset itself)."""
    minari = _minari()
    if not isinstance(dataset_or_id, str):
        return dataset_or_id
    try:
        return minari.load_dataset(dataset_or_id, download=False)
    except (FileNotFoundError, ValueError) as err:
        root = os.environ.get("MINARI_DATASETS_PATH", "~/.minari/datasets")
        why = f" ({err})" if isinstance(err, ValueError) else ""
        raise UsageError(f"no local Minari dataset {dataset_or_id!r} in {root}{why}", None,
                         "datasets are read from the folder MINARI_DATASETS_PATH names; "
                         "tbtc downloads nothing") from None


@contextlib.contextmanager
def datasets_at(root: Path | str) -> Iterator[Path]:
    """``MINARI_DATASETS_PATH`` set to ``root`` inside the block (and restored after)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield Path(root)
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def remove_dataset(dataset_id: str) -> None:
    """Delete the local dataset ``dataset_id`` if there is one (a re-run replacing it)."""
    _minari()
    from minari.storage import get_dataset_path
    if get_dataset_path(dataset_id).exists():
        shutil.rmtree(get_dataset_path(dataset_id))


def _at(tree: Any, k: int) -> Any:
    if isinstance(tree, dict):
        return {key: _at(v, k) for key, v in tree.items()}
    if isinstance(tree, tuple):
        return tuple(_at(v, k) for v in tree)
    return tree[k]


def _stack(items: list) -> Any:
    first = items[0]
    if isinstance(first, dict):
        return {key: _stack([it[key] for it in items]) for key in first}
    if isinstance(first, tuple):
        return tuple(_stack([it[i] for it in items]) for i in range(len(first)))
    return np.stack([np.asarray(it) for it in items])


def _dict_signals(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
    if not isinstance(obs, dict):
        raise UsageError("the observations are not a Dict space, so tbtc cannot name the "
                         "signals in them", None, "pass a signal map: "
                         'signals="MODULE:FUNCTION", a function (obs, info, env) -> '
                         "{signal: value}")
    out = {}
    for key, value in obs.items():
        arr = np.asarray(value)
        if arr.size != 1:
            raise UsageError(f"observation key {key!r} holds {arr.size} values per step, "
                             "not one signal", None, "pass a signal map: "
                             'signals="MODULE:FUNCTION"')
        out[key] = float(arr.reshape(()))
    return out


def episode_columns(episode: Any, signals: SignalMap | None = None) -> dict[str, np.ndarray]:
    """The columns of one :class:`minari.EpisodeData`: ``signals`` on each of its T+1
    observations (and infos), stacked into float64 arrays."""
    signals = signals or _dict_signals
    n = len(episode.rewards) + 1
    infos = episode.infos or {}
    rows = [signals(_at(episode.observations, k), _at(infos, k), None) for k in range(n)]
    names = list(rows[0])
    for k, row in enumerate(rows):
        if list(row) != names:
            raise TraceError(f"the signal map gave {sorted(row)} at step {k} but {names} at "
                             "step 0", file=f"episode {episode.id}")
    return {name: np.array([row[name] for row in rows], dtype=np.float64) for name in names}


def minari_episodes(dataset: Any, signals: SignalMap | None = None
                    ) -> Iterator[tuple[Episode, Any]]:
    """(episode as compact arrays, the :class:`minari.EpisodeData`), read one at a time.

    An episode the signal map fails on is sent with its error (it fails alone; the
    writer copies it as recorded); a missing map is a :class:`UsageError` for all.
    """
    for k, ep in enumerate(_chunked(dataset)):
        label = f"episode {ep.id}"
        try:
            episode = Episode(k, label, episode_columns(ep, signals))
        except UsageError:
            raise
        except (TbtError, LookupError, ValueError, TypeError, ArithmeticError) as err:
            episode = Episode(k, label, {}, f"the signal map failed: {type(err).__name__}: "
                                            f"{err}")
        yield episode, ep


READ_CHUNK = 64


def _chunked(dataset: Any, chunk: int = READ_CHUNK) -> Iterator[Any]:
    """The dataset's episodes, ``chunk`` at a time: minari reads a whole iteration through
    one open HDF5 file, whose caches grow with every episode it touches (the driver's RSS
    grew by ~65 KB an episode); a file opened per chunk keeps it flat."""
    ids = getattr(dataset, "episode_indices", None)
    ids = np.arange(dataset.total_episodes) if ids is None else np.asarray(ids)
    for start in range(0, len(ids), chunk):
        yield from dataset.iterate_episodes(ids[start:start + chunk])


def from_minari(dataset_or_id: Any, signals: SignalMap | None = None
                ) -> Iterator[tuple[int, Trace]]:
    """Each episode of a local Minari dataset as ``(episode id, Trace)``, one at a time.

    ``signals`` is a signal map ``(obs, info, env) -> {signal: value}``
    (:mod:`tbtc.rl.signals`); without one, a Dict observation's keys are the signals.
    """
    dataset = open_dataset(dataset_or_id)
    for ep, raw in minari_episodes(dataset, signals):
        if ep.error is not None:
            raise TraceError(ep.error, file=ep.label)
        yield raw.id, Trace.from_columns(ep.columns, source=ep.label)


def _write_back(raw: Any, columns: Mapping[str, np.ndarray], inverse: InverseMap) -> Any:
    names = list(columns)
    steps = [inverse(_at(raw.observations, k), {n: float(columns[n][k]) for n in names})
             for k in range(len(raw.rewards) + 1)]
    return _stack(steps)


class MinariWriter:
    """A new local dataset ``new_id`` written episode by episode, renamed into place by
    :meth:`close` (:meth:`abort`, or an exception inside ``with``, leaves nothing)."""

    _FIXED = {"dataset_id", "observation_space", "action_space", "env_spec", "data_format",
              "jpeg_encoding", "minari_version", "total_episodes", "total_steps",
              "dataset_size"}

    def __init__(self, source: Any, new_id: str, metadata: Mapping[str, object],
                 inverse: InverseMap | None = None) -> None:
        minari = _minari()
        from minari.dataset.minari_dataset import parse_dataset_id
        from minari.dataset.minari_storage import MinariStorage
        from minari.namespace import create_namespace, list_local_namespaces
        from minari.storage import get_dataset_path
        self._minari, self.new_id, self.inverse = minari, new_id, inverse
        try:
            namespace = parse_dataset_id(new_id)[0]
        except Exception as err:
            raise UsageError(f"{new_id!r} is not a Minari dataset id ({err})", None,
                             "e.g. minari:mylab/grid-repaired-v0") from None
        self.target = Path(get_dataset_path(new_id))
        if self.target.exists():
            raise UsageError(f"the Minari dataset {new_id!r} exists already at {self.target}",
                             None, "name a new one (a new version: -v1) or delete it")
        if namespace is not None and namespace not in list_local_namespaces():
            create_namespace(namespace)
        self.tmp = self.target.parent / f".{self.target.name}.tbtc-{uuid.uuid4().hex[:8]}"
        (self.tmp / "data").mkdir(parents=True)
        src = source.storage
        meta = {k: v for k, v in src.metadata.items() if k not in self._FIXED}
        extra = {}
        if "jpeg_encoding" in inspect.signature(MinariStorage.new).parameters:   # >= 0.5.4
            extra["jpeg_encoding"] = bool(src.metadata.get("jpeg_encoding", True))
        self.storage = MinariStorage.new(
            self.tmp / "data", observation_space=src.observation_space,
            action_space=src.action_space, env_spec=source.spec.env_spec,
            data_format=src.metadata.get("data_format", "hdf5"), **extra)
        self.storage.update_metadata({**meta, **dict(metadata), "dataset_id": new_id,
                                      "minari_version": minari.__version__})
        self.source, self.written = source, 0

    def add(self, pairs: list[tuple[Any, EpisodeResult, Mapping[str, np.ndarray]]]) -> None:
        """Append episodes: (source EpisodeData, its result, the columns it was judged on)."""
        from minari.data_collector import EpisodeBuffer
        seeds = list(self.source.storage.get_episode_metadata([raw.id for raw, _, _ in pairs]))
        buffers, metas = [], []
        for (raw, res, original), meta in zip(pairs, seeds):
            columns = res.columns if res.columns is not None else original
            obs = raw.observations
            if res.columns is not None and self.inverse is not None:
                obs = _write_back(raw, res.columns, self.inverse)
            infos = dict(raw.infos or {})
            infos["tbtc"] = {n: np.asarray(c, dtype=np.float64) for n, c in columns.items()}
            buffers.append(EpisodeBuffer(seed=meta.get("seed"), options=meta.get("options"),
                                         observations=obs, actions=raw.actions,
                                         rewards=raw.rewards, terminations=raw.terminations,
                                         truncations=raw.truncations, infos=infos))
            status = str(getattr(res.status, "value", res.status))   # h5py takes a plain str
            metas.append({"tbtc_status": status, "tbtc_source_episode": int(raw.id),
                          "tbtc_robustness_before": float(res.robustness_before),
                          "tbtc_robustness_after": float(res.robustness_after),
                          "tbtc_cost": float(res.cost), "tbtc_error": str(res.error or "")})
        self.storage.update_episodes(buffers)
        self.storage.update_episode_metadata(metas, range(self.written,
                                                          self.written + len(pairs)))
        self.written += len(pairs)

    def close(self):
        """Rename the finished dataset into place and return it."""
        if self.target.exists():
            self._clash()
        os.rename(self.tmp, self.target)
        return self._minari.load_dataset(self.new_id)

    def _clash(self):
        self.abort()
        raise UsageError(f"the Minari dataset {self.new_id!r} appeared while tbtc wrote it; "
                         "nothing was written")

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> "MinariWriter":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is not None:
            self.abort()
