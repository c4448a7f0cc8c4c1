"""The checkpoints of :func:`gama.dail.rl.train_sac`: writing, reading and restoring them, and the refusal of any
that is not this run's or not plain data.

A checkpoint is plain data, so that a run directory from someone else can run no code: ``out/checkpoint-<hash>.pt``,
tensors only, read with ``torch.load(..., weights_only=True)`` (the policy's networks, the optimisers' states and
the entropy coefficient, the replay buffer's filled rows, torch's generator state and, for a run with a
:class:`gama.dail.rl.TrainingHook` (TPIL's and SAIL's discriminator, :mod:`gama.dail.adversarial`), the hook's
state), and ``out/checkpoint.json``, the record (the format, the run's identity, the step, update and episode
counts, whether it finished, the replay buffer's position, the other random states SB3 draws from (numpy: replay
sampling; Python's; the action space's: warm-up actions; the environment's from just before its last reset) and
the SHA-256 of the tensor file, checked before the tensors are read). The tensor file is named by its hash and
written before the record, each atomically, so a crash between the two leaves the previous checkpoint whole. A
damaged, truncated or other run's checkpoint is refused with a :class:`gama.rundir.CheckpointError`, and so is a
``checkpoint.pkl`` of version 0.1 (a pickle, which can run code), unopened. When a checkpoint is written, and why
a resumed run is bit-identical, is :mod:`gama.dail.rl`'s docstring.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import os
import pickle  # its error class only: nothing is unpickled here but by torch's weights-only loader
import random
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from gama.rundir import CheckpointError, atomic_write, load_optimiser

__all__ = ["CHECKPOINT", "ResetState", "tensor_path", "save", "load", "restore"]

CHECKPOINT = "checkpoint.json"  # the record; it names the tensor file (module docstring)
_OLD_CHECKPOINT = "checkpoint.pkl"  # version 0.1's pickle: refused, never opened
_FORMAT = 2
_REPLAY = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")  # the buffer's arrays


class ResetState(gym.Wrapper):
    """Keeps the environment's generator state from just before each reset, for the checkpoint."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.state_before_reset = copy.deepcopy(self.env.unwrapped.np_random.bit_generator.state)
        return self.env.reset(seed=seed, options=options)


def tensor_path(out: Path, sha256: str) -> Path:
    """The tensor file of a checkpoint whose record holds ``sha256``: named by its hash, so that a new checkpoint's
    never replaces the one the current record names."""
    return out / f"checkpoint-{sha256[:16]}.pt"


def save(out: Path, identity: dict[str, Any], model: Any, recorder: ResetState | None, hook: Any = None) -> None:
    """Write the checkpoint (module docstring): everything to resume (``recorder`` given; the state of ``hook``, a
    :class:`gama.dail.rl.TrainingHook`, too), or the finished policy alone (None); then remove the tensor files that
    the record no longer names."""
    import torch

    record = {"format": _FORMAT, "identity": identity, "steps": int(model.num_timesteps), "finished": recorder is None}
    record["device"] = str(model.device)  # where it trained (gama.devices); a resumed run may move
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
    path = tensor_path(out, record["sha256"])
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


def load(out: Path, identity: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]] | None:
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
    tensors_path = tensor_path(out, sha256)
    try:
        data = _read(tensors_path)
        if hashlib.sha256(data).hexdigest() != sha256:
            raise ValueError(f"its SHA-256 is not the one {path.name} recorded")
        tensors = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)  # then copied to the model's
        if not isinstance(tensors, dict):
            raise ValueError("not a dict of tensors")
    except pickle.UnpicklingError as err:  # torch's message would suggest loading it unsafely
        raise CheckpointError(
            f"{tensors_path}, the tensors of {path}, holds more than tensors and plain values and is not loaded "
            f"(loading it could run code); {fix}"
        ) from err
    except Exception as err:  # missing, damaged or truncated
        raise CheckpointError(
            f"{tensors_path}, the tensors of {path}, is unreadable or damaged ({_why(err)}); {fix}"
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


def _checked_numpy_state(value: Any) -> tuple:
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


def _restore_random(states: dict[str, Any], torch_state: Any, model: Any, recorder: ResetState) -> None:
    """Put back the random states of the checkpoint's moment, the environment's included."""
    import torch

    version, internal, gauss = states["python"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(_checked_numpy_state(states["numpy"]))
    torch.set_rng_state(torch_state)
    model.action_space.np_random.bit_generator.state = states["action_space"]
    # SB3's first reset (seed None) is the one the run made there
    recorder.env.unwrapped.np_random.bit_generator.state = states["env"]


def restore(
    path: Path,
    checkpoint: tuple[dict[str, Any], dict[str, Any]],
    model: Any,
    recorder: ResetState,
    hook: Any,
) -> None:
    """Put the state of ``checkpoint`` (:func:`load`, from ``path``) into ``model``, new from :func:`new_sac` on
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
