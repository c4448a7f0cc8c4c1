"""Imitation from observation (Liu et al. 2018, "Imitation from observation: learning to imitate behaviors
from raw video via context translation"), as a state-map baseline with DTW pairings on the state space.

Liu et al. learn a translation ``M(s_x, c_y) -> s_y`` of a demonstrator observation into the learner's
context, ``c_y`` an observation of the other domain (the first state of the paired episode). Their
demonstrations were time-aligned; here each episode pair is aligned by DTW on the states themselves.
The two domains' state spaces differ, so DTW compares z-scored states zero-padded to a common width (the
only state-space metric available without learning one). ``M`` has the architecture of GAMA's state map
(2 hidden layers of 200 leaky-ReLU units), trained by least squares with Adam. A state map needs no
context, so ``map_states`` averages ``M`` over ``n_contexts`` expert first states drawn at fit time.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from gama.baselines.common import FunctionStateMap, Standardizer, alignment_data
from gama.baselines.nets import BASELINE_SLOPE, predict, seed_torch, train
from gama.baselines.pairing import dtw_pairs, episode_pairs
from gama.networks import mlp

__all__ = ["fit"]


def _pad(states: np.ndarray, width: int) -> np.ndarray:
    return np.pad(states, ((0, 0), (0, width - states.shape[1])))


def fit(
    task_set: Any,
    rng: np.random.Generator,
    *,
    steps: int = 4000,
    batch_size: int = 256,
    lr: float = 1e-3,
    hidden: Sequence[int] = (200, 200),
    n_contexts: int = 16,
) -> FunctionStateMap:
    """Fit the context-conditioned map on state-space DTW pairs of the alignment demonstrations."""
    data = alignment_data(task_set)
    scale_x, scale_y = Standardizer.fit(data.self_states), Standardizer.fit(data.expert_states)
    pairs = [(scale_x(a), scale_y(b)) for a, b in episode_pairs(data, rng)]
    dim_x, dim_y = pairs[0][0].shape[1], pairs[0][1].shape[1]
    width = max(dim_x, dim_y)
    inputs, targets = [], []
    for a, b in pairs:
        i, j = dtw_pairs(_pad(a, width), _pad(b, width))
        inputs.append(np.concatenate([a[i], np.broadcast_to(b[0], (len(i), dim_y))], axis=1))
        targets.append(b[j])
    x = torch.as_tensor(np.concatenate(inputs), dtype=torch.float32)
    y = torch.as_tensor(np.concatenate(targets), dtype=torch.float32)
    generator = seed_torch(rng)
    net = mlp(dim_x + dim_y, dim_y, hidden, slope=BASELINE_SLOPE)
    train(
        list(net.parameters()),
        lambda index: ((net(x[index]) - y[index]) ** 2).sum(1).mean(),
        len(x),
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        generator=generator,
    )
    starts = np.stack([b[0] for _, b in pairs])
    contexts = starts[rng.choice(len(starts), size=min(n_contexts, len(starts)), replace=False)]

    def state_map(obs: np.ndarray) -> np.ndarray:
        z = scale_x(obs)
        outs = [predict(net, np.concatenate([z, np.broadcast_to(c, (len(z), dim_y))], axis=1)) for c in contexts]
        return scale_y.inverse(np.mean(outs, axis=0))

    return FunctionStateMap(data, state_map, "IfO")
