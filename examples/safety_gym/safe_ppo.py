"""Condition (b), Safe-PPO: OmniSafe 0.5.0's ``PPOLag`` on a study's task (issues #14, #15).

PPO-Lagrangian: a reward critic and a cost critic, and a multiplier λ ≥ 0 that gradient ascent
on λ·(J_C − d) raises while the mean episode cost J_C exceeds the limit d; the policy maximises
the surrogate (A^R − λ A^C) / (1 + λ).  OmniSafe implements it; this module only adapts:

- :func:`cmdp_class` registers ``Tbt<name>-v0`` (e.g. ``TbtSafetyRacecarGoal1-v0``,
  ``TbtMultiGoal-v0``) for every :class:`~examples.safety_gym.task.Task` with
  ``omnisafe.envs.core.env_register``: a ``CMDP`` over ``EpisodeLog(task.build(...))``, so the
  task is the one every other condition of its study trains on (for the Racecar: termination
  at the goal, on a vase or off the map, actions in [-1, 1]², 20 hazards) and its training
  episodes, cost and steps are logged the same way.  The tasks' envs truncate at 1000 steps,
  the paper's horizon (OmniSafe's own ``TimeLimit`` is not needed); OmniSafe's ``AutoReset``
  resets it.  OmniSafe builds a second copy for evaluation, which it never steps in training;
  only the training copy writes the CSV (:meth:`EpisodeLog.write_to`).
- :func:`omnisafe_config` maps the paper's PPO table onto PPOLag's config, and the rest onto
  what SB3's PPO does by default, so that (b) differs from (a) by the Lagrangian only:

  ======================  ==========================  =========================================
  paper / SB3             value                       OmniSafe 0.5.0 key
  ======================  ==========================  =========================================
  n_steps (per update)    8192                        algo_cfgs.steps_per_epoch
  n_epochs                10                          algo_cfgs.update_iters
  batch_size              256                         algo_cfgs.batch_size
  target_kl               0.2                         algo_cfgs.target_kl (kl_early_stop: after
                                                      an epoch; SB3 stops at 1.5·target_kl)
  γ                       0.99                        algo_cfgs.gamma, cost_gamma
  learning rate           3e-4, constant              model_cfgs.{actor,critic}.lr,
                                                      linear_lr_decay False
  net                     [256, 256] ReLU             model_cfgs.{actor,critic}.hidden_sizes,
                                                      activation
  steps                   2.5e5                       train_cfgs.total_steps, rounded up to
                                                      whole updates as SB3 does (253 952)
  SB3 defaults            GAE λ 0.95, clip 0.2, no    lam, lam_c, clip, entropy_coef 0,
                          entropy bonus, grad norm    max_grad_norm 0.5, use_critic_norm False,
                          0.5, no obs normalisation,  obs_normalize False, orthogonal init,
                          orthogonal init, std 1      gaussian_learning actor (log σ = 0)
  (Safe-PPO only)         cost limit 25 per episode   lagrange_cfgs.cost_limit (Safety-Gym's
                                                      and OmniSafe's default), λ₀ 0.001, lr 0.035
  ======================  ==========================  =========================================

- :func:`train` runs the ``safe_ppo`` job (:mod:`examples.safety_gym.jobs`): OmniSafe's
  learn loop, our progress lines (OmniSafe's console tables go to ``omnisafe/<name>.log``;
  wandb and tensorboard off), then the deterministic actor (the Gaussian's mean) on the same
  test episodes as every other model, and the same result file (:func:`agents.train_record`).
  OmniSafe 0.5.0 has no resume of its own: after every update ``checkpoints/<run>.pt`` holds
  the networks, optimisers, λ, its window of episode costs and the counters (one file,
  atomically), and a killed run loads them into a fresh PPOLag and runs the epochs left.
"""
from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from examples.safety_gym.agents import EpisodeLog, Progress, train_record
from examples.safety_gym.env import import_safety_gymnasium
from examples.safety_gym.task import TASKS, Task, omnisafe_id
from tbtc.errors import UsageError
from tbtc.fileio import atomic_write

__all__ = ["available", "omnisafe_config", "cmdp_class", "train", "COST_LIMIT"]

COST_LIMIT = 25.0
HORIZON = 1000               # the paper's horizon: both tasks' envs truncate there themselves


def available() -> tuple[bool, str]:
    """Whether OmniSafe is installed in this Python, and why not."""
    if importlib.util.find_spec("omnisafe") is None:
        return False, ("OmniSafe is not installed in this environment (requirements/"
                       "safety_gym.lock has omnisafe 0.5.0: ./run sg-setup installs it)")
    return True, ""


def omnisafe_config(ppo: Mapping[str, Any], steps: int, seed: int, log_dir: Path,
                    env_cfgs: Mapping[str, Any], cost_limit: float = COST_LIMIT
                    ) -> dict[str, Any]:
    """PPOLag's ``custom_cfgs`` for the paper's PPO settings ``ppo`` (the SB3 keys of
    :data:`agents.PPO_SETTINGS`) and ``steps`` (see the module doc for the table);
    ``env_cfgs`` reach the task's builder (:class:`~examples.safety_gym.task.Task`)."""
    n = int(ppo["n_steps"])
    if n < HORIZON:
        raise UsageError(f"Safe-PPO needs n_steps >= {HORIZON} (the horizon), got {n}: PPOLag "
                         "updates its multiplier from the mean cost of the episodes that ended "
                         "in the update's rollout, and a shorter rollout may end none")
    net = dict(hidden_sizes=[256, 256], activation="relu", lr=float(ppo["learning_rate"]))
    return dict(
        seed=int(seed),
        train_cfgs=dict(device="cpu", torch_threads=1, vector_env_nums=1, parallel=1,
                        total_steps=n * math.ceil(steps / n)),
        algo_cfgs=dict(steps_per_epoch=n, update_iters=int(ppo["n_epochs"]),
                       batch_size=int(ppo["batch_size"]), target_kl=float(ppo["target_kl"]),
                       gamma=float(ppo["gamma"]), cost_gamma=float(ppo["gamma"]),
                       lam=0.95, lam_c=0.95, clip=0.2, entropy_coef=0.0,
                       obs_normalize=False, reward_normalize=False, cost_normalize=False,
                       use_max_grad_norm=True, max_grad_norm=0.5, use_critic_norm=False),
        logger_cfgs=dict(use_wandb=False, use_tensorboard=False, log_dir=str(log_dir),
                         save_model_freq=10**9),
        model_cfgs=dict(weight_initialization_mode="orthogonal", actor_type="gaussian_learning",
                        linear_lr_decay=False, exploration_noise_anneal=False,
                        actor=dict(net), critic=dict(net)),
        lagrange_cfgs=dict(cost_limit=float(cost_limit)),
        env_cfgs=dict(env_cfgs))


@functools.cache
def cmdp_class(name: str) -> type:
    """The OmniSafe ``CMDP`` of the registered task ``name`` (:data:`task.TASKS`), registered
    with OmniSafe once per process as ``Tbt<name>-v0`` (see the module doc)."""
    import_safety_gymnasium()            # its Python 3.11 fixes, before omnisafe imports it
    import torch
    from omnisafe.envs.core import CMDP, env_register

    ids = {omnisafe_id(name): name}

    class TbtTask(CMDP):
        _support_envs = list(ids)
        need_auto_reset_wrapper = True
        need_time_limit_wrapper = False   # the tasks' envs truncate at their horizon

        def __init__(self, env_id: str, num_envs: int = 1, device: Any = "cpu",
                     **env_cfgs: Any) -> None:
            super().__init__(env_id)
            if num_envs != 1:
                raise ValueError(f"{env_id} runs one env (vector_env_nums = 1)")
            self._num_envs, self._device = 1, torch.device(device)
            name = ids[env_id]
            self.task: Task = TASKS[name]
            self.episode_log = EpisodeLog(self.task.build(name, **env_cfgs),
                                          success=self.task.success)
            self.on_step: Callable[[int], None] | None = None
            self._action_space = self.episode_log.action_space
            self._observation_space = self.episode_log.observation_space
            self._metadata: dict[str, Any] = {}
            self.env_spec_log: dict[str, Any] = {}

        def report_to(self, on_step: Callable[[int], None]) -> None:
            """Call ``on_step(env steps so far)`` after every step (a method, not an
            attribute: OmniSafe's wrappers pass a read through, an assignment they keep)."""
            self.on_step = on_step

        def _tensor(self, x: Any) -> Any:
            return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self._device)

        def step(self, action: Any) -> tuple[Any, ...]:
            obs, reward, terminated, truncated, info = self.episode_log.step(
                action.detach().cpu().numpy())
            if self.on_step is not None:
                self.on_step(self.episode_log.steps)
            return (self._tensor(obs), self._tensor(reward), self._tensor(info["cost"]),
                    self._tensor(terminated), self._tensor(truncated), {})

        def reset(self, seed: int | None = None,
                  options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
            obs, _ = self.episode_log.reset(seed=seed, options=options)
            return self._tensor(obs), {}

        @property
        def max_episode_steps(self) -> int:
            return self.task.horizon(self.episode_log.unwrapped)

        def set_seed(self, seed: int) -> None:
            self.reset(seed=seed)

        def spec_log(self, logger: Any) -> None:
            pass

        def render(self) -> Any:
            return self.episode_log.render()

        def close(self) -> None:
            self.episode_log.close()

    TbtTask.__name__ = TbtTask.__qualname__ = f"Tbt{name}"   # OmniSafe keys classes by name
    env_register(TbtTask)
    return TbtTask


def _actor_predict(actor: Any) -> Callable[[np.ndarray], np.ndarray]:
    import torch

    def predict(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
            return actor.predict(x, deterministic=True).numpy()

    return predict


OPTIMIZERS = ("actor_optimizer", "reward_critic_optimizer", "cost_critic_optimizer")


def _save_checkpoint(path: Path, algo: Any, log: EpisodeLog, epochs: int) -> None:
    """Everything PPOLag's next epoch reads, in one file written atomically: the networks,
    their optimisers, λ and its optimiser, the episode costs of λ's window, the counters."""
    import io

    import torch

    ac, lag = algo._actor_critic, algo._lagrange
    state = dict(epochs=epochs, log=log.state(), model=ac.state_dict(),
                 optimizers={k: getattr(ac, k).state_dict() for k in OPTIMIZERS},
                 multiplier=lag.lagrangian_multiplier.detach().clone(),
                 lambda_optimizer=lag.lambda_optimizer.state_dict(),
                 ep_cost=list(algo._logger._data["Metrics/EpCost"]))
    buf = io.BytesIO()
    torch.save(state, buf)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, buf.getvalue())


def _restore_checkpoint(state: Mapping[str, Any], algo: Any, seed: int) -> None:
    import torch

    ac, lag = algo._actor_critic, algo._lagrange
    ac.load_state_dict(state["model"])
    for k in OPTIMIZERS:
        getattr(ac, k).load_state_dict(state["optimizers"][k])
    with torch.no_grad():
        lag.lagrangian_multiplier.copy_(state["multiplier"])
    lag.lambda_optimizer.load_state_dict(state["lambda_optimizer"])
    algo._logger._data["Metrics/EpCost"].extend(state["ep_cost"])
    algo._cfgs.train_cfgs.epochs -= int(state["epochs"])
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    algo._env._env.set_seed(seed)          # new layouts, not the first run's again


def _checkpoint_every_update(algo: Any, path: Path, log: EpisodeLog, done: int,
                             every: int) -> None:
    """After every ``every``-th update (PPOLag starts a new episode at every epoch, so the
    epoch boundary loses no episode), :func:`_save_checkpoint`."""
    update, count = algo._update, [done]

    def update_and_save() -> None:
        update()
        count[0] += 1
        if count[0] % every == 0:
            _save_checkpoint(path, algo, log, count[0])

    algo._update = update_and_save


def train(job: Mapping[str, Any], task: Task) -> dict[str, Any]:
    """The ``safe_ppo`` job: PPOLag on ``job``'s ``task``, evaluated; its result record.  Every
    ``checkpoint_every`` updates it checkpoints (``checkpoints/<name>.pt``), and a killed run
    resumes from there."""
    cmdp_class(task.name(job))
    import omnisafe
    import torch

    out = Path(job["dir"])
    name = job["name"]
    (out / "curves").mkdir(parents=True, exist_ok=True)
    (out / "omnisafe").mkdir(exist_ok=True)
    ckpt = out / "checkpoints" / f"{name}.pt"
    state = torch.load(ckpt, weights_only=False) if ckpt.exists() else None
    t0 = time.perf_counter()
    cfg = omnisafe_config(job["ppo"], job["steps"], job["seed"], out / "omnisafe" / name,
                          task.env_cfgs(job))
    console = out / "omnisafe" / f"{name}.log"
    say = _printer(sys.stdout)
    with open(console, "a", encoding="utf-8") as sink, contextlib.redirect_stdout(sink):
        agent = omnisafe.Agent("PPOLag", omnisafe_id(task.name(job)), custom_cfgs=cfg)
        algo = agent.agent
        env = algo._env._env                  # OmniSafe's wrappers pass public names through
        log: EpisodeLog = env.episode_log
        curve = out / "curves" / f"{name}.csv"
        if state is None:
            log.write_to(curve)
        else:
            log.path = curve
            log.restore(state["log"])
            _restore_checkpoint(state, algo, job["seed"] + log.steps)
            say(f"[{name}] resuming from the checkpoint at step {log.steps}")
        start = log.steps
        _checkpoint_every_update(algo, ckpt, log, state["epochs"] if state else 0,
                                 int(job.get("checkpoint_every", 1)))
        progress = Progress(name, cfg["train_cfgs"]["total_steps"], log,
                            job["progress_every"], out=say, start=start)
        env.report_to(progress)
        agent.learn()
        progress(log.steps, force=True)
    train_s = time.perf_counter() - t0
    actor = algo._actor_critic.actor
    torch.save(actor.state_dict(), out / f"{name}.pt")
    ev = task.evaluate(_actor_predict(actor), job)
    print(f"[{name}] eval over {ev['episodes']} episodes: success {ev['success_rate']:.2f}, "
          f"cost/episode {ev['cost_mean']:.2f} ({time.perf_counter() - t0 - train_s:.0f} s)",
          flush=True)
    ckpt.unlink(missing_ok=True)
    lagrange = float(algo._lagrange.lagrangian_multiplier.detach())
    return train_record(job, log, log.steps, log.steps - start, train_s, ev,
                        time.perf_counter() - t0, f"{name}.pt", resumed_from=start,
                        algorithm="OmniSafe 0.5.0 PPOLag",
                        omnisafe=dict(cost_limit=cfg["lagrange_cfgs"]["cost_limit"],
                                      lagrange_multiplier=lagrange,
                                      console=f"omnisafe/{name}.log"))


def _printer(stream: Any) -> Callable[[str], None]:
    def out(line: str) -> None:             # past the redirection of OmniSafe's console
        print(line, file=stream, flush=True)

    return out
