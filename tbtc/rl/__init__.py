"""Reinforcement learning with TBTs: potentials from demonstrations, reward wrappers, logging.

``tbtc.rl.potentials`` and ``tbtc.rl.signals`` need only numpy and scipy; the
wrappers need gymnasium (``MonitorReward``, ``PotentialShaping``, ``ClipReward``
and their composition ``TBTRewardWrapper``) or stable-baselines3 (their vector
twins ``VecMonitorReward``, ``VecPotentialShaping``, ``VecClipReward``,
``TBTVecRewardWrapper``, and ``TBTLoggingCallback``), imported when first used
(``pip install tbtc[rl]``).  The reward modes are :data:`tbtc.reward_modes.MODES`.

>>> import numpy as np
>>> from tbtc.rl import Potential
>>> Potential.from_demos([{"x": np.zeros(2), "y": np.zeros(2)}], eps=1.0)([3.0, 4.0])
-0.49663102650045726
"""
from __future__ import annotations

from typing import Any

from tbtc.errors import optional_import
from tbtc.reward_modes import MODES
from tbtc.rl.potentials import Potential
from tbtc.rl.signals import simplegrid_signals, xy_signals

_LAZY = {"MonitorReward": ("tbtc.rl.monitor_reward", "gymnasium"),
         "PotentialShaping": ("tbtc.rl.shaping", "gymnasium"),
         "ClipReward": ("tbtc.rl.wrapper", "gymnasium"),
         "TBTRewardWrapper": ("tbtc.rl.wrapper", "gymnasium"),
         **{name: ("tbtc.rl.vec_wrapper", "stable-baselines3") for name in
            ("VecMonitorReward", "VecPotentialShaping", "VecClipReward", "TBTVecRewardWrapper")},
         "TBTLoggingCallback": ("tbtc.rl.callbacks", "stable-baselines3")}

__all__ = ["Potential", "MODES", "simplegrid_signals", "xy_signals", *_LAZY]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'tbtc.rl' has no attribute {name!r}")
    module, package = _LAZY[name]
    return getattr(optional_import(module, f"tbtc.rl.{name} needs {package}",
                                   "pip install 'tbtc[rl]'",
                                   roots=("gymnasium", "stable_baselines3", "torch")), name)
