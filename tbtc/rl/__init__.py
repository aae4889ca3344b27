"""Reinforcement learning with TBTs: potentials from demonstrations, reward wrappers, logging.

``tbtc.rl.potentials`` and ``tbtc.rl.signals`` need only numpy and scipy; the
wrappers need gymnasium (``TBTRewardWrapper``) or stable-baselines3
(``TBTVecRewardWrapper``, ``TBTLoggingCallback``), imported when first used
(``pip install tbtc[rl]``).

>>> import numpy as np
>>> from tbtc.rl import Potential
>>> Potential.from_demos([{"x": np.zeros(2), "y": np.zeros(2)}], eps=1.0)([3.0, 4.0])
-0.49663102650045726
"""
from __future__ import annotations

import importlib
from typing import Any

from tbtc.rl.potentials import Potential
from tbtc.rl.reward import MODES
from tbtc.rl.signals import simplegrid_signals, xy_signals

__all__ = ["Potential", "MODES", "simplegrid_signals", "xy_signals", "TBTRewardWrapper",
           "TBTVecRewardWrapper", "TBTLoggingCallback"]

_LAZY = {"TBTRewardWrapper": ("tbtc.rl.wrapper", "gymnasium"),
         "TBTVecRewardWrapper": ("tbtc.rl.vec_wrapper", "stable-baselines3"),
         "TBTLoggingCallback": ("tbtc.rl.callbacks", "stable-baselines3")}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'tbtc.rl' has no attribute {name!r}")
    module, package = _LAZY[name]
    try:
        return getattr(importlib.import_module(module), name)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] not in ("gymnasium", "stable_baselines3", "torch"):
            raise
        from tbtc.errors import UsageError

        raise UsageError(f"tbtc.rl.{name} needs {package} ({exc.name} is not installed): "
                         "pip install 'tbtc[rl]'") from exc
