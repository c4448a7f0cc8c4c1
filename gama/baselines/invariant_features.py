"""Invariant feature spaces (Gupta et al. 2017, "Learning invariant feature spaces to transfer skills with
reinforcement learning"), with the correspondences found by dynamic time warping.

Encoders ``f_x``, ``f_y`` map each domain's states into a common feature space and decoders ``d_x``,
``d_y`` map features back; on paired states ``(s_x, s_y)`` the loss is
``||f_x(s_x) - f_y(s_y)||^2 + ||d_x(f_x(s_x)) - s_x||^2 + ||d_y(f_y(s_y)) - s_y||^2`` (the reconstruction
terms keep the features from collapsing). The pairs are unknown, so training alternates (Gupta et al.,
section 3.3): round 0 pairs by time step, each later round re-pairs every episode pair by DTW in the
learned feature space and trains on. The state map is the composition ``d_y . f_x`` (paper, appendix).
Nets: 2 hidden layers of 64 leaky-ReLU units, 64 features, Adam lr 1e-3 (paper's appendix); states are
z-scored per domain.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from gama.baselines.common import FunctionStateMap, Standardizer, alignment_data
from gama.baselines.nets import BASELINE_SLOPE, predict, seed_torch, train
from gama.baselines.pairing import dtw_pairs, episode_pairs, time_pairs
from gama.networks import mlp

__all__ = ["fit"]


def fit(
    task_set: Any,
    rng: np.random.Generator,
    *,
    rounds: int = 3,
    steps_per_round: int = 2000,
    batch_size: int = 256,
    lr: float = 1e-3,
    hidden: Sequence[int] = (64, 64),
    feature_dim: int = 64,
) -> FunctionStateMap:
    """Fit IF: ``rounds`` alternations of (pair states: time step, then DTW on features) and (train nets)."""
    data = alignment_data(task_set)
    scale_x, scale_y = Standardizer.fit(data.self_states), Standardizer.fit(data.expert_states)
    pairs = [(scale_x(a), scale_y(b)) for a, b in episode_pairs(data, rng)]
    dim_x, dim_y = pairs[0][0].shape[1], pairs[0][1].shape[1]
    generator = seed_torch(rng)

    def net(n_in: int, n_out: int) -> torch.nn.Sequential:
        return mlp(n_in, n_out, hidden, slope=BASELINE_SLOPE)

    enc_x, enc_y = net(dim_x, feature_dim), net(dim_y, feature_dim)
    dec_x, dec_y = net(feature_dim, dim_x), net(feature_dim, dim_y)
    params = [p for net in (enc_x, enc_y, dec_x, dec_y) for p in net.parameters()]
    for round_ in range(rounds):
        if round_ == 0:
            matched = [time_pairs(a, b) for a, b in pairs]
        else:
            matched = [dtw_pairs(predict(enc_x, a), predict(enc_y, b)) for a, b in pairs]
        x = torch.as_tensor(np.concatenate([a[i] for (a, _), (i, _) in zip(pairs, matched)]), dtype=torch.float32)
        y = torch.as_tensor(np.concatenate([b[j] for (_, b), (_, j) in zip(pairs, matched)]), dtype=torch.float32)

        def loss(index: torch.Tensor, x: torch.Tensor = x, y: torch.Tensor = y) -> torch.Tensor:
            fx, fy = enc_x(x[index]), enc_y(y[index])
            invariance = ((fx - fy) ** 2).sum(1).mean()
            reconstruction = ((dec_x(fx) - x[index]) ** 2).sum(1).mean() + ((dec_y(fy) - y[index]) ** 2).sum(1).mean()
            return invariance + reconstruction

        train(params, loss, len(x), steps=steps_per_round, batch_size=batch_size, lr=lr, generator=generator)

    def state_map(obs: np.ndarray) -> np.ndarray:
        return scale_y.inverse(predict(dec_y, predict(enc_x, scale_x(obs))))

    return FunctionStateMap(data, state_map, "IF")
