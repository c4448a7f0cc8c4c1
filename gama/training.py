"""Small pieces of GAMA's training shared by the per-task loop (:mod:`gama.stages`), the batched models stage
(:mod:`gama.batched`) and the restarts' mean (:mod:`gama.restarts`): the cosine rate schedule, the windows of
consecutive demonstration states the discriminators compare (``GamaConfig.discriminator_steps``), and one update of
``f^-1`` towards the inverse of ``f``."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["cosine_rate", "window_starts", "window", "inverse_update"]


def cosine_rate(optimizer: torch.optim.Optimizer, rate: float, k: int, steps: int) -> None:
    """Set the rate of step ``k`` of a stage of ``steps`` on a cosine from ``rate`` down to 0: a function of
    ``k`` alone, so a resumed run follows the same schedule."""
    for group in optimizer.param_groups:
        group["lr"] = rate * 0.5 * (1.0 + math.cos(math.pi * k / max(1, steps)))


def window_starts(episodes: Sequence, steps: int, side: str) -> torch.Tensor:
    """Indices into the stacked transitions of ``episodes`` where ``steps`` consecutive ones stay in one episode."""
    starts, offset = [], 0
    for episode in episodes:
        n = len(episode.actions)
        starts.append(np.arange(offset, offset + n - steps + 1))
        offset += n
    starts = np.concatenate(starts)
    if len(starts) == 0:
        raise ValueError(f"no {side} episode has discriminator_steps = {steps} transitions; lower it")
    return torch.as_tensor(starts)


def window(s: torch.Tensor, s2: torch.Tensor, start: torch.Tensor, k: int) -> list[torch.Tensor]:
    """The k + 1 states ``s_0, ..., s_k`` of the windows of k transitions starting at ``start`` (states ``s``,
    next states ``s2``, stacked transitions of whole episodes; see :func:`window_starts`)."""
    return [s[start + t] for t in range(k)] + [s2[start + k - 1]]


def inverse_update(f: nn.Module, f_inv: nn.Module, optimizer: torch.optim.Optimizer, zx: torch.Tensor) -> float:
    """One update of ``f^-1`` towards ``f^-1 . f = identity`` on the (normalised) self states ``zx``."""
    with torch.no_grad():
        zy_hat = f(zx)
    loss = F.mse_loss(f_inv(zy_hat), zx)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()
