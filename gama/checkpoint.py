"""A :class:`gama.stages.Run` saved to ``checkpoint.pt`` and restored from it, exactly: every network, optimiser,
the minibatch generator, the step and the best alignment so far, with a SHA-256 of the content.

A checkpoint is refused (:class:`gama.rundir.CheckpointError`, nothing restored) when it is damaged, altered, holds
more than tensors and plain values, belongs to another run (its fingerprint: pair, seed, restart, the config as saved,
field for field, and the demonstrations' SHA-256) or records a step outside the run. The functions take the run as
their argument, as :func:`gama.batched.models_step` does; :meth:`Run.state` and :meth:`Run.restore` call them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from gama.alignment import load_error, unsafe_pickle
from gama.rundir import CheckpointError, check_sha256, content_sha256, differing_keys, load_optimiser

__all__ = ["CHECKPOINT_FORMAT", "checkpoint_state", "restore_checkpoint"]

CHECKPOINT_FORMAT = "gama-checkpoint/1"


def checkpoint_state(run) -> dict[str, Any]:
    """Everything :func:`restore_checkpoint` needs to resume ``run`` (a :class:`gama.stages.Run`), with its
    SHA-256 (``"sha256"``, checked on restore)."""
    run.sync_tasks()
    state = {
        "format": CHECKPOINT_FORMAT,
        "fingerprint": run.fingerprint,
        "step": run.step,
        "modules": {
            name: getattr(run, name).state_dict()
            for name in ("maps", "averaged", "policies", "dynamics", "discriminators")
        },
        "optimizers": {name: opt.state_dict() for name, opt in run.optimizers.items()},
        "rng": {"numpy": json.dumps(run.rng.bit_generator.state)},
        "best": run.best,
    }
    return {**state, "sha256": content_sha256(state)}


def restore_checkpoint(run, path: Path) -> None:
    """Resume ``run`` from the checkpoint ``path``, refusing (a :class:`CheckpointError`, nothing restored) one that is
    damaged, altered, of another run, or re-signed with a step outside the run."""
    if not path.is_file():  # a FIFO would block torch.load forever, a device never end it
        raise CheckpointError(f"{path} is not a regular file (a directory, a FIFO or a device); remove it")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)  # then copied to the run's device
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError(f"{path} is not a GAMA checkpoint (format {CHECKPOINT_FORMAT!r} expected)")
    except CheckpointError:
        raise
    except Exception as exc:  # torch.load raises many types on a damaged file
        if unsafe_pickle(exc):  # torch's several-line refusal would suggest loading it unsafely
            raise CheckpointError(
                f"{path} holds more than tensors and plain values and is not loaded (loading it could run code); "
                "delete it to start over"
            ) from exc
        raise CheckpointError(f"{path} is corrupt or truncated ({load_error(exc)}); delete it to start over") from exc
    check_sha256(
        {k: v for k, v in state.items() if k != "sha256"},
        state.get("sha256"),
        path,
        "delete it to start the run over, or put back a copy",
    )
    for key, value in run.fingerprint.items():
        saved = state["fingerprint"].get(key)
        if saved != value:  # a config saved before a field existed (or after one was dropped) is another run's
            if key == "data":
                detail = "the demonstrations differ"
            elif isinstance(value, dict):
                detail = differing_keys(saved, value)
            else:
                detail = f"saved {str(saved)[:80]!r}, now {value!r}"
            raise CheckpointError(
                f"{path} belongs to another run: its {key} does not match ({detail}); use a new output "
                f"directory or the original settings to resume"
            )
    step = state.get("step")
    if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step <= run.total_steps:
        raise CheckpointError(
            f"{path} records step {str(step)[:40]}, outside this run's 0..{run.total_steps} steps; delete it to "
            "start over"
        )
    try:  # re-signed content of other shapes: torch raises at load, or at the next step for an optimiser
        for name, module_state in state["modules"].items():
            getattr(run, name).load_state_dict(module_state)
        run.sync_tasks(to_stacked=True)
        for name, opt_state in state["optimizers"].items():
            load_optimiser(run.optimizers[name], opt_state)
    except (RuntimeError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(
            f"{path} does not fit this run's networks ({load_error(exc)}); delete it to start over"
        ) from exc
    run.rng.bit_generator.state = json.loads(state["rng"]["numpy"])
    run.step, run.best = int(state["step"]), state["best"]
