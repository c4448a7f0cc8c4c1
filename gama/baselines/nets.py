"""Small torch pieces the neural baselines share: a seeded torch generator and a minibatch Adam loop (their networks
are :func:`gama.networks.mlp` with torch's default slope, :data:`BASELINE_SLOPE`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["BASELINE_SLOPE", "seed_torch", "train", "predict"]

BASELINE_SLOPE = 0.01  # nn.LeakyReLU's default, which the baselines were fitted with


def seed_torch(rng: np.random.Generator) -> torch.Generator:
    """Seed torch's global generator (used by layer initialisation) from ``rng``; return a generator for batches."""
    seed = int(rng.integers(2**31 - 1))
    torch.manual_seed(seed)
    return torch.Generator().manual_seed(seed)


def train(
    params: Sequence[torch.Tensor],
    loss: Callable[[torch.Tensor], torch.Tensor],
    n: int,
    *,
    steps: int,
    batch_size: int,
    lr: float,
    generator: torch.Generator,
) -> None:
    """Minimise ``loss(batch_indices)`` over ``params`` with Adam for ``steps`` minibatches drawn from range(n)."""
    optimiser = torch.optim.Adam(params, lr=lr)
    for _ in range(steps):
        index = torch.randint(n, (min(batch_size, n),), generator=generator)
        optimiser.zero_grad()
        objective = loss(index)
        objective.backward()
        optimiser.step()


@torch.no_grad()
def predict(net: nn.Module, x: np.ndarray) -> np.ndarray:
    return net(torch.as_tensor(x, dtype=torch.float32)).numpy().astype(np.float64)
