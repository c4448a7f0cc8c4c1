"""Generative Adversarial MDP Alignment (GAMA, paper Algorithm 1) in torch, resumable and reproducible.

Given an alignment task set of unpaired self (x) and expert (y) demonstrations, :func:`align` learns

- ``pi_y,Ti``: an expert policy per alignment task, by behavioural cloning on the expert demonstrations;
- ``P_x``: a model of the self-domain dynamics, by regression on the self transitions;
- ``f: S_x -> S_y`` and ``g: A_y -> A_x`` so that the composite ``g . pi_y,Ti . f`` imitates the self
  demonstrations (the BC term standing for the paper's KL term, eq. 6) while per-task discriminators
  ``D_i`` cannot tell expert tuples ``(s_y, a_y, s'_y)`` from the fake tuples
  ``(f(s), pi_y(f(s)), f(P_x(s, g(pi_y(f(s))))))`` (distribution matching, ``sigma_xy = sigma_yy``);
- ``f^-1: S_y -> S_x`` afterwards, as the inverse of the selected ``f`` (for GAMA-DA).

With several restarts, the lowest-GAMA-loss one is kept, or (``average_restarts_within``) the mean of the
restarts whose maps agree with it, its ``f^-1`` refitted.

Training runs through four stages on one global step counter (``models``, ``pretrain``, ``align``,
``inverse``); a run directory holds ``checkpoint.pt`` (everything needed to resume exactly, written
atomically), ``log.csv`` and, when done, the :class:`Alignment` (``alignment.json``, ``alignment.pt``).
The alignment kept is the one with the lowest GAMA loss (BC + weighted generator loss on a fixed
evaluation batch), as in the released code. See docs/gama.md for defaults and departures.

This module drives the training: the restarts one after the other, each run step by step with the checks, the
checkpoints and the log between steps. The hyperparameters are in :mod:`gama.config` (``GamaConfig``), one run's
state and updates in :mod:`gama.stages` (``Run``), its checkpoint in :mod:`gama.checkpoint`, what is kept of the
restarts in :mod:`gama.restarts`, the saved result in :mod:`gama.alignment` (``Alignment``), the run directory's files
in :mod:`gama.rundir` (``CheckpointError``): import them from there.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from gama.alignment import Alignment
from gama.config import GamaConfig
from gama.demos import MAX_ABS_VALUE, check_demonstrations
from gama.devices import resolve_device
from gama.restarts import adopt_plain_run, combine_restarts
from gama.rundir import RunLog, atomic_write, check_tensorboard, run_lock
from gama.stages import Run

__all__ = ["align", "NonFiniteLossError"]


class NonFiniteLossError(FloatingPointError, ValueError):
    """A loss became NaN or infinite: :func:`align` stopped before checkpointing that step, so the run
    directory keeps its last good checkpoint. A ``ValueError`` too: the cause is the settings (the demonstrations
    were checked finite and bounded before training)."""


def align(
    task_set,
    seed: int = 0,
    config: GamaConfig | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
    max_steps: int | None = None,
    tensorboard: bool = False,
    device: str | None = None,
) -> Alignment:
    """Learn an alignment from ``task_set``'s alignment tasks by GAMA (Algorithm 1).

    Args:
        task_set: a :class:`gama.demos.TaskSet` (its ``pair`` must be registered).
        seed: fixes initialisation, minibatches and noise: the same seed and data give the same result,
            resumed or not.
        config: hyperparameters; by default :meth:`GamaConfig.for_pair` of the task set's pair (the defaults
            with that pair's measured adjustments).
        out: run directory: checkpoints, ``log.csv`` and the final alignment go there; if it holds a
            checkpoint of the same run, training resumes from it (another run's gives :class:`CheckpointError`).
        progress: show a progress bar with the current losses.
        max_steps: stop (checkpointed) after this many global steps, e.g. to split a run; calling again
            with the same ``out`` resumes. The alignment returned by a stopped run is marked incomplete.
        tensorboard: also write the log's numbers as TensorBoard scalars to ``out/tensorboard`` (needs ``out``
            and the ``tensorboard`` package); view them with ``tensorboard --logdir out``.
        device: where torch trains (:func:`gama.devices.resolve_device`: "cpu", "cuda", "cuda:N"; None: CUDA if
            torch sees one, else the CPU); recorded in the alignment's ``info["device"]``. The alignment returned
            is on the CPU.

    With ``config.restarts = R > 1`` the run is made of R independent runs (in ``out/restart-0`` ...;
    restart 0 is the plain run of ``seed``, restart r draws its maps, discriminators and minibatches from the
    seed sequence ``(seed, r)`` and reuses restart 0's fitted models), run one after the other; the
    alignment with the lowest GAMA loss (on the same evaluation batch and models for all) is kept, as the
    released code kept the lowest-loss run of several seeds, or with ``config.average_restarts_within`` the
    mean of the restarts whose ``f`` agrees with the kept one's; the result is saved in ``out``. ``max_steps``
    then counts each restart's steps, and an unfinished restart's alignment is returned (marked incomplete).
    The restarts' run directories do not depend on ``restarts`` or ``average_restarts_within``: changing
    either reuses the restarts already trained (a one-restart run's files move to ``out/restart-0`` when
    ``restarts`` is raised, and with ``restart-0`` present ``restarts = 1`` keeps restart 0 from there).

    Demonstrations holding NaN, infinity or a magnitude above :data:`gama.demos.MAX_ABS_VALUE` are refused
    (``ValueError``) before any training, whatever built the task set. A NaN or infinite loss then stops the run with
    :class:`NonFiniteLossError` before that step is checkpointed.
    """
    check_demonstrations(task_set)
    device = resolve_device(device)
    config = GamaConfig.for_pair(task_set.pair) if config is None else config
    out = Path(out) if out is not None else None
    if tensorboard:
        check_tensorboard(out)
    torch_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with run_lock(out):
            return _align(task_set, seed, config, out, progress, max_steps, tensorboard, device)
    finally:
        torch.set_num_threads(torch_threads)


def _align(task_set, seed, config, out, progress, max_steps, tensorboard, device) -> Alignment:
    if config.restarts == 1 and (out is None or not (out / "restart-0").is_dir()):
        return _align_once(task_set, seed, config, 0, out, progress, max_steps, tensorboard, device)[0]
    if out is not None:
        adopt_plain_run(out)
    candidates, models = [], None
    for r in range(config.restarts):
        sub = out / f"restart-{r}" if out is not None else None
        alignment, run = _align_once(task_set, seed, config, r, sub, progress, max_steps, tensorboard, device, models)
        if not alignment.info["complete"]:
            return alignment
        candidates.append(alignment)
        models = models or {"policies": run.policies.state_dict(), "dynamics": run.dynamics.state_dict()}
    losses = [a.info["gama_loss"] if a.info["gama_loss"] is not None else math.inf for a in candidates]
    result = combine_restarts(run, candidates, int(np.argmin(losses)))
    result.info["restart_gama_losses"] = losses
    if out is not None:
        result.save(out)
    return result


def _check_finite(losses: dict[str, Any], step: int, stage: str, checkpoint: Path | None, saved: int | None) -> None:
    """Stop a run whose loss is NaN or infinite (:class:`NonFiniteLossError`) before that step is checkpointed."""
    for name, value in losses.items():
        if name != "truth_error" and isinstance(value, float) and not math.isfinite(value):
            if checkpoint is None:
                kept = "nothing was saved (no run directory)"
            elif saved is None:
                kept = f"no checkpoint had been written to {checkpoint.parent} yet"
            else:
                kept = (
                    f"the last good checkpoint, {checkpoint} (step {saved}), was kept: the same command resumes "
                    "from it but, runs being deterministic, meets the same loss again"
                )
            raise NonFiniteLossError(
                f"the {name} loss is {value} at step {step} ({stage} stage), so training stopped; {kept}. The "
                f"demonstrations were checked finite and within {MAX_ABS_VALUE:g} in magnitude before training, so the "
                "suspects are the settings: change them (e.g. a lower map_lr or discriminator_lr, a grad_penalty, "
                "another seed) in a new output directory"
            )


def _passes(count: int, n: int, every: int) -> bool:
    """Whether going from ``count - n`` to ``count`` passed a multiple of ``every``
    (``count % every == 0`` for n = 1)."""
    return count // every > (count - n) // every


def _align_once(
    task_set, seed, config, restart, out, progress, max_steps, tensorboard, device, models=None
) -> tuple[Alignment, Run]:
    """One run; with ``models`` (restart 0's fitted ``pi_y,Ti`` and ``P_x``), a fresh run starts after the
    ``models`` stage with them: restarts differ in the maps and discriminators only, and their GAMA losses
    are taken under the same models."""
    run = Run(task_set, seed, config, restart, device)
    checkpoint = out / "checkpoint.pt" if out is not None else None
    if checkpoint is not None:
        out.mkdir(parents=True, exist_ok=True)
    if checkpoint is not None and checkpoint.exists():
        run.restore(checkpoint)
    elif models is not None:
        run.policies.load_state_dict(models["policies"])
        run.dynamics.load_state_dict(models["dynamics"])
        run.sync_tasks(to_stacked=True)
        run.step = config.model_steps
    log = RunLog(out / "log.csv" if out is not None else None, run.step, tensorboard)
    stop = run.total_steps if max_steps is None else min(run.total_steps, max_steps)
    started, saved = time.perf_counter(), run.step if checkpoint is not None and checkpoint.exists() else None
    name = "GAMA" if config.restarts == 1 else f"GAMA {restart + 1}/{config.restarts}"
    bar = tqdm(total=run.total_steps, initial=run.step, desc=name, disable=not progress, dynamic_ncols=True)
    with bar, contextlib.closing(log):
        while run.step < stop:
            before = run.step
            stage, done, row = run.train_step()
            n = run.step - before  # 1, or N in a batched models step: the checks below fire when a multiple is passed
            stalled = False
            if stage == "align" and (_passes(done, n, config.eval_every) or done == config.align_steps):
                row["gama"] = run.consider_best(done)
                row["truth_error"] = run.truth_error()
                stalled = run.align_stalled(done)
            _check_finite(row, run.step, stage, checkpoint, saved)
            if _passes(run.step, n, config.log_every):
                log.write({"step": run.step, "stage": stage, "seconds": round(time.perf_counter() - started, 2), **row})
            if stalled:  # align_patience: the rest of the align stage is skipped
                run.step += config.align_steps - done
            if checkpoint is not None and (
                stalled or _passes(run.step, n, config.checkpoint_every) or run.step >= stop
            ):
                atomic_write(checkpoint, lambda p: torch.save(run.state(), p))
                saved = run.step
            bar.set_description(f"{name} [{stage}]")
            bar.set_postfix({k: f"{v:.4g}" for k, v in row.items() if isinstance(v, float)}, refresh=False)
            bar.update(run.step - before)
    run.sync_tasks()
    complete = run.step >= run.total_steps
    alignment = run.alignment(complete)
    if out is not None and complete:
        alignment.save(out)
    return alignment, run
