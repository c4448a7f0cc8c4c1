"""The Random baseline: a state-map network of GAMA's architecture (2 hidden layers of 200 leaky-ReLU
units) at its random initialisation (PyTorch's default), applied to raw self states; the floor that any
learned map should beat."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gama.baselines.common import FunctionStateMap, alignment_data
from gama.baselines.nets import BASELINE_SLOPE, predict, seed_torch
from gama.networks import mlp

__all__ = ["fit"]


def fit(task_set: Any, rng: np.random.Generator, *, hidden: Sequence[int] = (200, 200)) -> FunctionStateMap:
    """A randomly initialised map; ``task_set`` only fixes the input and output widths."""
    data = alignment_data(task_set)
    seed_torch(rng)
    net = mlp(len(data.self_agent_dims), len(data.expert_agent_dims), hidden, slope=BASELINE_SLOPE)
    return FunctionStateMap(data, lambda obs: predict(net, obs), "Random")
