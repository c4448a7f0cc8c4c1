"""The transfer baselines' RL step: soft actor-critic (Haarnoja et al. 2018) through stable-baselines3, on a
stated budget of environment steps, seeded, on one thread, with a progress bar and resumable checkpoints.

The paper trains its transfer baselines with DDPG (appendix, "Transfer Learning"); SAC is the better-tuned
off-policy learner for continuous control today and is used here for every method alike (docs/dail-baselines.md).
:func:`train_sac` returns the learned actor as a :class:`gama.rollouts.Policy` (:class:`SACPolicy`, deterministic
actions), which :func:`gama.dail.methods.score` scores like any other method's policy.

**Checkpoints and resume.** What a checkpoint holds, and how one is checked before it is restored, is
:mod:`gama.dail.sac_checkpoints`. The checkpoint is written at the first episode boundary at or after every
``checkpoint_every`` steps, between a training step and the next collection, so the resumed run starts with the
reset that the uninterrupted run made there. **A run killed and rerun is bit-identical to an uninterrupted one**
(same parameters, same replay buffer), on the same machine and library versions, as long as every random draw of
the environment comes from its ``unwrapped.np_random`` (true of this project's envs and of
:class:`gama.dail.proxy.MultiTaskEnv`, which reseeds each task's env from its own generator); the test checks it.
A finished run keeps only the policy's networks, and a rerun loads them without training.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gama.dail import sac_checkpoints
from gama.devices import resolve_device
from gama.rundir import run_lock

__all__ = ["SACSettings", "AdversarialSettings", "TrainingHook", "SACPolicy", "new_sac", "train_sac"]


@dataclass(frozen=True)
class SACSettings:
    """One SAC run's budget and hyper-parameters: SB3's defaults for continuous control, except the networks
    (two layers of 64 rather than 256: half the CPU time per step, measured, for an 8-dim observation and a 2-dim
    action), the replay buffer (the whole budget, so nothing is discarded and a checkpoint holds only what was
    collected) and 1000 uniformly random warm-up steps (SB3: 100)."""

    steps: int = 50_000  # environment steps per run: the budget, the same for every RL method (docs/dail-baselines.md)
    hidden: tuple[int, ...] = (64, 64)  # actor and each critic
    learning_starts: int = 1000
    batch_size: int = 256
    learning_rate: float = 3e-4
    gamma: float = 0.99

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.learning_starts < 0 or not self.hidden:
            raise ValueError(
                f"SACSettings needs steps >= 1, batch_size >= 1, learning_starts >= 0 and at least one "
                f"hidden layer, got {self}"
            )
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))


@dataclass(frozen=True)
class AdversarialSettings:
    """The discriminator of the adversarial methods, TPIL and SAIL (:mod:`gama.dail.adversarial`; their SAC run
    is :class:`SACSettings`, as every RL method's). Kept here, without torch, so that ``gama dail --help`` and the
    grid's settings need none."""

    hidden: tuple[int, ...] = (128, 128, 128)  # each network (appendix: TPIL's 3 x 128 ReLU)
    learning_rate: float = 1e-3  # Adam, default betas (appendix: TPIL's discriminator)
    batch_size: int = 128  # states per source (expert, agent, failure) per Adam step
    update_every: int = 500  # environment steps between discriminator updates, counted from learning_starts
    updates: int = 10  # Adam steps per update
    recent: int = 10_000  # the agent's states are drawn from its last `recent` replay entries
    reward_clip: float = 10.0  # the reward (the logit) is clipped to [-reward_clip, reward_clip]
    domain_weight: float = 1.0  # TPIL: the gradient-reversal layer's weight on the domain loss's gradient into F
    failure_episodes: int = 5  # TPIL: uniform-random-action expert-domain episodes per target task

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        positive = ("batch_size", "update_every", "updates", "recent", "failure_episodes")
        bad = [f for f in positive if getattr(self, f) < 1] + [
            f for f in ("learning_rate", "reward_clip") if not getattr(self, f) > 0
        ]
        if bad or not self.hidden or min(self.hidden) < 1 or self.domain_weight < 0:
            raise ValueError(
                f"AdversarialSettings: {', '.join(bad) or 'hidden or domain_weight'} out of range in "
                f"{self}; the counts and sizes must be >= 1, the rates > 0, domain_weight >= 0"
            )


class TrainingHook(Protocol):
    """What :func:`train_sac` takes to train something beside SAC (:class:`gama.dail.adversarial.AdversarialImitation`):
    the replay buffer class SAC is built with, an SB3 callback run with the checkpoints', the identity a checkpoint
    must share and the state it saves and restores."""

    replay_buffer_class: type

    def callback(self) -> Any: ...

    def identity(self) -> dict[str, Any]: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class SACPolicy:
    """A trained SAC actor as a :class:`gama.rollouts.Policy`: the squashed Gaussian's mean (deterministic)."""

    def __init__(self, model: Any):
        self.model = model

    def reset(self, seed: int | None = None) -> None:
        """Memoryless: nothing to reset."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.model.predict(np.asarray(observation), deterministic=True)[0]


def _callbacks(
    out: Path,
    identity: dict[str, Any],
    recorder: sac_checkpoints.ResetState,
    every: int,
    budget: int,
    progress: bool,
    desc: str,
    hook: TrainingHook | None,
) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """Saves at the first episode boundary at or after every ``every`` steps (module docstring)."""

        def _on_training_start(self) -> None:
            self.due = (self.model.num_timesteps // every + 1) * every
            self.boundary = False

        def _on_step(self) -> bool:
            self.boundary = bool(self.locals["dones"][0])
            return True

        def _on_rollout_start(self) -> None:
            if self.boundary and self.model.num_timesteps >= self.due:
                sac_checkpoints.save(out, identity, self.model, recorder, hook)
                self.due = (self.model.num_timesteps // every + 1) * every

    class Bar(BaseCallback):
        """A tqdm bar over the budget's environment steps, with the mean return of the last training episodes."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(
                total=budget,
                initial=self.model.num_timesteps,
                desc=desc,
                disable=not progress,
                leave=False,
                unit="step",
            )

        def _on_step(self) -> bool:
            self.bar.update(1)
            if self.locals["dones"][0] and self.model.ep_info_buffer:
                self.bar.set_postfix(ret=f"{np.mean([e['r'] for e in self.model.ep_info_buffer]):.2f}", refresh=False)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return [*([] if hook is None else [hook.callback()]), Checkpoints(), Bar()]


def _resume(
    out: Path,
    identity: dict[str, Any],
    env: gym.Env,
    settings: SACSettings,
    seed: int,
    hook: TrainingHook | None,
    device: Any = "cpu",
) -> tuple[Any, sac_checkpoints.ResetState, bool]:
    """SAC on ``env`` from the checkpoint in ``out`` if there is one (refused unless it is this run's and fits), else
    new from ``seed``; with the wrapper that records the env's generator states, and whether the run finished."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    checkpoint = sac_checkpoints.load(out, identity)
    recorder = sac_checkpoints.ResetState(env)
    vec_env = DummyVecEnv([lambda: Monitor(recorder)])
    buffer_class = None if hook is None else hook.replay_buffer_class
    model = new_sac(vec_env, settings, seed if checkpoint is None else None, buffer_class, device)
    if checkpoint is None:
        return model, recorder, False
    sac_checkpoints.restore(out / sac_checkpoints.CHECKPOINT, checkpoint, model, recorder, hook)
    return model, recorder, checkpoint[0]["finished"]


def _unlogged(model: Any) -> Any:
    """``model`` with a logger that writes nothing: SB3's default one makes an empty ``SB3-<time>`` folder in the
    temporary directory at every ``learn()``, hundreds over a grid."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def new_sac(
    env: Any, settings: SACSettings, seed: int | None, replay_buffer_class: type | None = None, device: Any = "cpu"
) -> Any:
    """An untrained SB3 SAC of ``settings`` on ``env`` (a gymnasium env or an SB3 VecEnv), seeded, on ``device``
    (:func:`gama.devices.resolve_device`), with ``replay_buffer_class`` (None: SB3's). ``seed`` None, for a model
    whose state is loaded next: SB3 would otherwise reseed every generator (and the env's next reset)."""
    from stable_baselines3 import SAC

    return _unlogged(
        SAC(
            "MlpPolicy",
            env,
            learning_rate=settings.learning_rate,
            buffer_size=settings.steps,
            learning_starts=settings.learning_starts,
            batch_size=settings.batch_size,
            gamma=settings.gamma,
            replay_buffer_class=replay_buffer_class,
            policy_kwargs={"net_arch": list(settings.hidden)},
            seed=None if seed is None else int(seed),
            device=resolve_device(device),
            verbose=0,
        )
    )


def train_sac(
    env: gym.Env,
    out: Path,
    settings: SACSettings,
    seed: int,
    checkpoint_every: int = 5000,
    progress: bool = True,
    desc: str = "SAC",
    hook: TrainingHook | None = None,
    device: Any = None,
) -> SACPolicy:
    """Train SAC on ``env`` for ``settings.steps`` environment steps from ``seed`` (SB3's ``seed``: the global
    generators, the action space and the env's first reset), checkpointing into ``out`` and resuming from its
    checkpoint if there is one (module docstring); return the deterministic policy. ``out`` is locked while the
    run trains (:func:`gama.rundir.run_lock`); a checkpoint of other settings or another seed is refused.
    ``hook`` (e.g. an adversarial reward, :mod:`gama.dail.adversarial`) sets SAC's replay buffer class, runs its
    callback, and its identity and state join the checkpoint's, so a resumed run resumes it too. SAC trains on
    ``device`` (:func:`gama.devices.resolve_device`; None: CUDA if torch sees one), the hook on the CPU; the
    checkpoint records the device, which is not part of the run's identity (a run may resume on another)."""
    import torch

    if checkpoint_every < 1:
        raise ValueError(f"checkpoint_every must be >= 1 environment step, got {checkpoint_every}")
    out = Path(out)
    identity = {"settings": dataclasses.asdict(settings), "seed": int(seed)}
    if hook is not None:
        identity["hook"] = hook.identity()
    identity = json.loads(json.dumps(identity))  # as the checkpoint's record reads back: tuples are lists
    torch.set_num_threads(1)
    with run_lock(out):
        model, recorder, finished = _resume(out, identity, env, settings, seed, hook, resolve_device(device))
        if not finished:
            callbacks = _callbacks(out, identity, recorder, checkpoint_every, settings.steps, progress, desc, hook)
            model.learn(settings.steps - model.num_timesteps, reset_num_timesteps=False, callback=callbacks)
            sac_checkpoints.save(out, identity, model, None)
    return SACPolicy(model)
