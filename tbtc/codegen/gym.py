"""Lower a spec to a standalone gymnasium reward wrapper (numpy + gymnasium, no tbtc).

The module is :func:`tbtc.codegen.python.generate_python`'s evaluator followed
by ``TBTReward(gymnasium.Wrapper)``, the reward of
:class:`tbtc.rl.wrapper.TBTRewardWrapper` without the KD-tree potentials::

    r'_t = r_env,t + γ F(s_{t+1}) − F(s_t),   F(terminal) = 0,  F = 0 without a potential

``r_env`` by ``mode``: ``robustness`` clip(ρ_t), ``increment`` clip(ρ_t) − clip(ρ_{t−1}),
``sparse`` 1[ρ > 0] on an episode's last step (else 0), ``env`` the env's reward; ρ_t is
ρ of the episode's prefix, the reset sample included.  ``potential`` is any callable
sample → float (a sample maps signal names to values).  The modes and the shaping
term are printed from :mod:`tbtc.reward_modes`, the definitions tbtc.rl's wrappers call.

>>> import tbtc
>>> src = generate_gym(tbtc.loads("signal x : real\\ntbt main = F x > 2"))
>>> "class TBTReward(gym.Wrapper)" in src and "import tbtc" not in src
True
"""
from __future__ import annotations

from tbtc import ir
from tbtc.codegen.python import EXPORTS, generate_python
from tbtc.reward_modes import source as reward_modes_source

__all__ = ["generate_gym"]

_WRAPPER = '''

# --------------------------------------------------------------------- the wrapper
import gymnasium as gym

# <the reward modes>


class TBTReward(gym.Wrapper):
    """r' = r_env + gamma * F(s') - F(s), r_env from the TBT monitor (see ``mode``).

    ``signal_map(obs, info, env)`` returns the sample (signal name -> number) of an
    observation; the reset observation is the trace's first sample.  ``info`` gets
    ``tbt_robustness`` (unclipped) at reset and every step, and on a step ``tbt_reward``
    (the mode's reward before the robustness mode's clip), ``env_reward`` (the env's own)
    and ``shaping_reward``: the keys of tbtc.rl's wrappers.
    """

    def __init__(self, env, signal_map, mode="robustness", potential=None, gamma=0.99,
                 clip=(-10.0, 10.0)):
        super().__init__(env)
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not callable(signal_map):
            raise ValueError("signal_map must be a callable (obs, info, env) -> sample")
        if potential is not None and not callable(potential):
            raise ValueError("potential must be a callable sample -> float, or None")
        if not 0.0 <= float(gamma) <= 1.0:
            raise ValueError(f"gamma is a discount factor in [0, 1], got {gamma}")
        lo, hi = (float(c) for c in clip)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"clip must be a finite range (lo < hi), got {clip}")
        self.signal_map, self.mode, self.potential = signal_map, mode, potential
        self.gamma, self.clip = float(gamma), (lo, hi)
        self.monitor = Monitor()
        self._started = False

    def _sample(self, obs, info):
        sample = self.signal_map(obs, info, self.env)
        if not isinstance(sample, Mapping):
            raise ValueError(f"signal_map must return a mapping signal -> value, got "
                             f"{type(sample).__name__}")
        return sample

    def _phi(self, sample):
        return 0.0 if self.potential is None else float(self.potential(sample))

    def _clipped(self, rho):
        return float(min(max(rho, self.clip[0]), self.clip[1])) if rho == rho else rho

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.monitor.reset()
        sample = self._sample(obs, info)
        rho = self.monitor.update(sample)
        self._prev, self._f, self._started = rho, self._phi(sample), True
        info = dict(info, **{TBT_ROBUSTNESS: rho})
        return obs, info

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        sample = self._sample(obs, info)
        rho = self.monitor.update(sample)
        # as tbtc.rl composes it: the mode's reward (an increment bounds ρ first), then the
        # robustness mode's clip, then the shaping term
        bound = self._clipped if self.mode == "increment" else (lambda r: r)
        r_tbt = MODES[self.mode](rho, self._prev, bool(terminated or truncated), reward, bound)
        r = self._clipped(r_tbt) if self.mode == "robustness" else r_tbt
        f_next = 0.0 if terminated else self._phi(sample)
        term = shaping(self.gamma, self._f, f_next, terminated)
        self._prev, self._f = rho, f_next
        info = dict(info, **step_info(rho, r_tbt, float(reward)), **{SHAPING_REWARD: term})
        return obs, r + term, terminated, truncated, info
'''


def generate_gym(spec: ir.Spec, tree: str | None = None) -> str:
    """The source of a module with the evaluator of ``spec.tree(tree)`` and ``TBTReward``."""
    return generate_python(spec, tree, EXPORTS + ("TBTReward", "MODES")) + \
        _WRAPPER.replace("# <the reward modes>\n", reward_modes_source())
