"""The transfer baselines' RL step: soft actor-critic (Haarnoja et al. 2018) through stable-baselines3, on a
stated budget of environment steps, seeded, on one thread, with a progress bar and resumable checkpoints.

The paper trains its transfer baselines with DDPG (appendix, "Transfer Learning"); SAC is the better-tuned
off-policy learner for continuous control today and is used here for every method alike (docs/dail-baselines.md).
:func:`train_sac` returns the learned actor as a :class:`gama.rollouts.Policy` (:class:`SACPolicy`, deterministic
actions), which :func:`gama.dail.methods.score` scores like any other method's policy.

**Checkpoints and resume.** A checkpoint is plain data, so that a run directory from someone else can run no
code: ``out/checkpoint-<hash>.pt``, tensors only, read with ``torch.load(..., weights_only=True)`` (the policy's
networks, the optimisers' states and the entropy coefficient, the replay buffer's filled rows, torch's generator
state and, for a run with a :class:`TrainingHook` (TPIL's and SAIL's discriminator, :mod:`gama.dail.adversarial`),
the hook's state), and ``out/checkpoint.json``, the record (the format, the run's identity, the step, update and
episode counts, whether it finished, the replay buffer's position, the other random states SB3 draws from (numpy:
replay sampling; Python's; the action space's: warm-up actions; the environment's from just before its last
reset) and the SHA-256 of the tensor file, checked before the tensors are read). The tensor file is named by its
hash and written before the record, each atomically, so a crash between the two leaves the previous checkpoint
whole. A damaged, truncated or other run's checkpoint is refused with a :class:`gama.rundir.CheckpointError`, and
so is a ``checkpoint.pkl`` of version 0.1 (a pickle, which can run code), unopened. The checkpoint is written at
the first episode boundary at or after every ``checkpoint_every`` steps, between a training step and the next
collection, so the resumed run starts with the reset that the uninterrupted run made there. **A run killed and
rerun is bit-identical to an uninterrupted one** (same parameters, same replay buffer), on the same machine and
library versions, as long as every random draw of the environment comes from its ``unwrapped.np_random`` (true of
this project's envs and of :class:`gama.dail.proxy.MultiTaskEnv`, which reseeds each task's env from its own
generator); the test checks it. A finished run keeps only the policy's networks, and a rerun loads them without
training.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import io
import json
import os
import pickle  # its error class only: nothing is unpickled here but by torch's weights-only loader
import random
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gama.rundir import CheckpointError, atomic_write, load_optimiser, run_lock

__all__ = ["SACSettings", "AdversarialSettings", "TrainingHook", "SACPolicy", "new_sac", "train_sac", "CHECKPOINT"]

CHECKPOINT = "checkpoint.json"  # the record; it names the tensor file (module docstring)
_OLD_CHECKPOINT = "checkpoint.pkl"  # version 0.1's pickle: refused, never opened
_FORMAT = 2
_REPLAY = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")  # the buffer's arrays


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


class _ResetState(gym.Wrapper):
    """Keeps the environment's generator state from just before each reset, for the checkpoint."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.state_before_reset = copy.deepcopy(self.env.unwrapped.np_random.bit_generator.state)
        return self.env.reset(seed=seed, options=options)


def _callbacks(
    out: Path,
    identity: dict[str, Any],
    recorder: _ResetState,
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
                _save(out, identity, self.model, recorder, hook)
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


def _tensor_path(out: Path, sha256: str) -> Path:
    """The tensor file of a checkpoint whose record holds ``sha256``: named by its hash, so that a new checkpoint's
    never replaces the one the current record names."""
    return out / f"checkpoint-{sha256[:16]}.pt"


def _save(
    out: Path, identity: dict[str, Any], model: Any, recorder: _ResetState | None, hook: TrainingHook | None = None
) -> None:
    """Write the checkpoint (module docstring): everything to resume (``recorder`` given; ``hook``'s state too), or
    the finished policy alone (None); then remove the tensor files that the record no longer names."""
    import torch

    record = {"format": _FORMAT, "identity": identity, "steps": int(model.num_timesteps), "finished": recorder is None}
    tensors = {"policy": model.policy.state_dict()}
    if recorder is not None:
        buffer = model.replay_buffer
        filled = buffer.buffer_size if buffer.full else buffer.pos
        record |= {
            "updates": int(model._n_updates),
            "episodes": int(model._episode_num),
            "replay": {"pos": int(buffer.pos), "full": bool(buffer.full)},
            "random": {
                "python": random.getstate(),
                "numpy": np.random.get_state(),
                "action_space": model.action_space.np_random.bit_generator.state,
                "env": recorder.state_before_reset,
            },
        }
        tensors |= {
            "actor_optimiser": model.actor.optimizer.state_dict(),
            "critic_optimiser": model.critic.optimizer.state_dict(),
            "ent_coef_optimiser": model.ent_coef_optimizer.state_dict(),
            "log_ent_coef": model.log_ent_coef.detach().clone(),
            "replay": {name: torch.tensor(getattr(buffer, name)[:filled]) for name in _REPLAY},
            "torch_random": torch.get_rng_state(),
        }
        if hook is not None:
            tensors["hook"] = hook.state_dict()
    data = io.BytesIO()
    torch.save(tensors, data)
    record["sha256"] = hashlib.sha256(data.getvalue()).hexdigest()
    path = _tensor_path(out, record["sha256"])
    atomic_write(path, lambda tmp: tmp.write_bytes(data.getvalue()))
    # numpy's state holds an array: as a list
    atomic_write(out / CHECKPOINT, lambda tmp: tmp.write_text(json.dumps(record, default=lambda a: a.tolist())))
    for stale in out.glob("checkpoint-*.pt"):
        if stale != path:
            stale.unlink()


def _why(err: Exception) -> str:
    """``err`` on one line, for the message that refuses a checkpoint."""
    return f"{type(err).__name__}: {' '.join(str(err).split())}"


def _read(path: Path) -> bytes:
    """The bytes of ``path``, refused unless it is a regular file (a FIFO would block the read forever)."""
    if not path.is_file():
        raise CheckpointError(f"{path} is not a regular file (missing, a directory, a FIFO or a device)")
    return path.read_bytes()


def _load(out: Path, identity: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """The checkpoint in ``out``, its record and its tensors (module docstring), or None if it has none. Refused with
    a :class:`CheckpointError` naming the file and the fix: a version 0.1 pickle (never opened), another run's
    (``identity`` differs), one whose tensor file does not match the record's SHA-256, anything unreadable."""
    import torch

    old, path = out / _OLD_CHECKPOINT, out / CHECKPOINT
    if os.path.lexists(old):
        raise CheckpointError(
            f"{old} is a checkpoint in an old, unsafe format (a pickle, which can run code) and is not read; "
            "delete it to start over"
        )
    if not os.path.lexists(path):
        return None
    fix = f"delete {path} to start over"
    try:
        record = json.loads(_read(path))
        if not isinstance(record, dict):
            raise ValueError("not a JSON object")
    except Exception as err:  # a file that is not ours, or damaged: name it and the fix
        raise CheckpointError(f"{path} is not a readable SAC checkpoint ({_why(err)}); {fix}") from err
    if record.get("format") != _FORMAT or record.get("identity") != identity:
        raise CheckpointError(
            f"{path} is a checkpoint of another run ({record.get('identity')}, now {identity}); "
            "choose another directory or delete it to start over"
        )
    sha256, finished = record.get("sha256"), record.get("finished")
    if not (isinstance(finished, bool) and isinstance(sha256, str) and re.fullmatch("[0-9a-f]{64}", sha256)):
        raise CheckpointError(f"{path} is damaged: its 'finished' or 'sha256' field is missing or invalid; {fix}")
    tensor_path = _tensor_path(out, sha256)
    try:
        data = _read(tensor_path)
        if hashlib.sha256(data).hexdigest() != sha256:
            raise ValueError(f"its SHA-256 is not the one {path.name} recorded")
        tensors = torch.load(io.BytesIO(data), weights_only=True)
        if not isinstance(tensors, dict):
            raise ValueError("not a dict of tensors")
    except pickle.UnpicklingError as err:  # torch's message would suggest loading it unsafely
        raise CheckpointError(
            f"{tensor_path}, the tensors of {path}, holds more than tensors and plain values and is not loaded "
            f"(loading it could run code); {fix}"
        ) from err
    except Exception as err:  # missing, damaged or truncated
        raise CheckpointError(
            f"{tensor_path}, the tensors of {path}, is unreadable or damaged ({_why(err)}); {fix}"
        ) from err
    return record, tensors


def _count(value: Any) -> int:
    """``value`` if it is a count (an int >= 0) as a checkpoint records it, else ValueError."""
    if type(value) is not int or value < 0:
        raise ValueError(f"{value!r} is not a count")
    return value


def _restore_replay(buffer: Any, position: dict[str, Any], arrays: dict[str, Any]) -> None:
    """Put the filled rows ``arrays`` back into a new replay ``buffer`` and its ``position`` (pos, full), refused
    (ValueError) unless they fit it."""
    pos, full = _count(position["pos"]), position["full"]
    if not isinstance(full, bool) or pos >= buffer.buffer_size:
        raise ValueError(f"replay position {position} does not fit a buffer of {buffer.buffer_size}")
    filled = buffer.buffer_size if full else pos
    for name in _REPLAY:
        saved, rows = arrays[name].numpy(), getattr(buffer, name)[:filled]
        if saved.shape != rows.shape or saved.dtype != rows.dtype:
            raise ValueError(f"replay {name} is {saved.dtype} {saved.shape}, not {rows.dtype} {rows.shape}")
        rows[...] = saved
    buffer.pos, buffer.full = pos, full


def _legacy_numpy_state(value: Any) -> tuple:
    """numpy's legacy global state as :func:`numpy.random.set_state` takes it, refused (ValueError) unless it is an
    MT19937 state: numpy accepts a position past the 624-word key and then reads past it, a crash of the process."""
    name, key, pos, has_gauss, cached = value
    key = np.asarray(key)
    if not (
        name == "MT19937"
        and key.shape == (624,)
        and key.dtype.kind in "iu"
        and 0 <= key.min() <= key.max() < 2**32
        and type(pos) is int
        and 0 <= pos <= 624
        and has_gauss in (0, 1)
        and isinstance(cached, float)
    ):
        raise ValueError("numpy's random state is not an MT19937 state (its key of 624 words and a position in it)")
    return name, key.astype(np.uint32), pos, has_gauss, cached


def _restore_random(states: dict[str, Any], torch_state: Any, model: Any, recorder: _ResetState) -> None:
    """Put back the random states of the checkpoint's moment, the environment's included."""
    import torch

    version, internal, gauss = states["python"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(_legacy_numpy_state(states["numpy"]))
    torch.set_rng_state(torch_state)
    model.action_space.np_random.bit_generator.state = states["action_space"]
    # SB3's first reset (seed None) is the one the run made there
    recorder.env.unwrapped.np_random.bit_generator.state = states["env"]


def _restore(
    path: Path,
    checkpoint: tuple[dict[str, Any], dict[str, Any]],
    model: Any,
    recorder: _ResetState,
    hook: TrainingHook | None,
) -> None:
    """Put the state of ``checkpoint`` (:func:`_load`, from ``path``) into ``model``, new from :func:`new_sac` on
    ``recorder``'s env, and into ``hook``: the policy's networks, and unless the run finished all the rest. A state
    that does not fit is refused with a :class:`CheckpointError`."""
    import torch

    record, tensors = checkpoint
    try:
        model.policy.load_state_dict(tensors["policy"])
        model.num_timesteps = _count(record["steps"])
        if record["finished"]:
            return
        model._n_updates, model._episode_num = _count(record["updates"]), _count(record["episodes"])
        load_optimiser(model.actor.optimizer, tensors["actor_optimiser"])
        load_optimiser(model.critic.optimizer, tensors["critic_optimiser"])
        load_optimiser(model.ent_coef_optimizer, tensors["ent_coef_optimiser"])
        if tensors["log_ent_coef"].shape != model.log_ent_coef.shape:
            raise ValueError(f"log_ent_coef has shape {tuple(tensors['log_ent_coef'].shape)}")
        with torch.no_grad():
            model.log_ent_coef.copy_(tensors["log_ent_coef"])
        _restore_replay(model.replay_buffer, record["replay"], tensors["replay"])
        if hook is not None:
            hook.load_state_dict(tensors["hook"])
        _restore_random(record["random"], tensors["torch_random"], model, recorder)
    except Exception as err:  # well-formed files whose content does not fit this run
        raise CheckpointError(f"{path} does not fit this run ({_why(err)}); delete it to start over") from err


def _resume(
    out: Path, identity: dict[str, Any], env: gym.Env, settings: SACSettings, seed: int, hook: TrainingHook | None
) -> tuple[Any, _ResetState, bool]:
    """SAC on ``env`` from the checkpoint in ``out`` if there is one (refused unless it is this run's and fits), else
    new from ``seed``; with the wrapper that records the env's generator states, and whether the run finished."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    checkpoint = _load(out, identity)
    recorder = _ResetState(env)
    vec_env = DummyVecEnv([lambda: Monitor(recorder)])
    buffer_class = None if hook is None else hook.replay_buffer_class
    model = new_sac(vec_env, settings, seed if checkpoint is None else None, buffer_class)
    if checkpoint is None:
        return model, recorder, False
    _restore(out / CHECKPOINT, checkpoint, model, recorder, hook)
    return model, recorder, checkpoint[0]["finished"]


def _unlogged(model: Any) -> Any:
    """``model`` with a logger that writes nothing: SB3's default one makes an empty ``SB3-<time>`` folder in the
    temporary directory at every ``learn()``, hundreds over a grid."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def new_sac(env: Any, settings: SACSettings, seed: int | None, replay_buffer_class: type | None = None) -> Any:
    """An untrained SB3 SAC of ``settings`` on ``env`` (a gymnasium env or an SB3 VecEnv), seeded, on the CPU, with
    ``replay_buffer_class`` (None: SB3's). ``seed`` None, for a model whose state is loaded next: SB3 would otherwise
    reseed every generator (and the env's next reset)."""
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
            device="cpu",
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
) -> SACPolicy:
    """Train SAC on ``env`` for ``settings.steps`` environment steps from ``seed`` (SB3's ``seed``: the global
    generators, the action space and the env's first reset), checkpointing into ``out`` and resuming from its
    checkpoint if there is one (module docstring); return the deterministic policy. ``out`` is locked while the
    run trains (:func:`gama.rundir.run_lock`); a checkpoint of other settings or another seed is refused.
    ``hook`` (e.g. an adversarial reward, :mod:`gama.dail.adversarial`) sets SAC's replay buffer class, runs its
    callback, and its identity and state join the checkpoint's, so a resumed run resumes it too."""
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
        model, recorder, finished = _resume(out, identity, env, settings, seed, hook)
        if not finished:
            callbacks = _callbacks(out, identity, recorder, checkpoint_every, settings.steps, progress, desc, hook)
            model.learn(settings.steps - model.num_timesteps, reset_num_timesteps=False, callback=callbacks)
            _save(out, identity, model, None)
    return SACPolicy(model)
