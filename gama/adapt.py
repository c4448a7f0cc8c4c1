"""Behavioural cloning and the two ways GAMA uses a learned alignment (paper, section 5 and 6).

- **GAMA-PA** (policy adaptation): fit ``pi_y,T`` by behavioural cloning on expert demonstrations of
  a new task ``T`` and run ``g . pi_y,T . f`` in the self domain, zero-shot (:func:`adapt_policy`).
- **GAMA-DA** (demonstration adaptation): carry the expert demonstrations into the self domain with
  ``(f^-1, g)`` and behaviourally clone a self policy on them (:func:`adapt_demonstrations`, then
  :func:`behavioral_cloning`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from tqdm.auto import tqdm

from gama.devices import resolve_device
from gama.networks import Affine, BCPolicy
from gama.rollouts import Policy

if TYPE_CHECKING:
    from gama.alignment import Alignment

__all__ = ["behavioral_cloning", "adapt_policy", "adapt_demonstrations"]


def behavioral_cloning(
    observations: np.ndarray,
    actions: np.ndarray,
    seed: int = 0,
    steps: int = 3000,
    batch_size: int = 256,
    lr: float = 1e-3,
    hidden: Sequence[int] = (300, 200),
    obs_norm: Affine | None = None,
    act_norm: Affine | None = None,
    progress: bool = False,
    device: Any = None,
) -> BCPolicy:
    """Fit a :class:`BCPolicy` to ``(observations, actions)`` pairs by minibatch Adam on the BC loss, on ``device``
    (:func:`gama.devices.resolve_device`; None: CUDA if torch sees one); the policy returned is on the CPU, where
    rollouts run.

    The normalisers default to the data's own (standardised observations, actions scaled to [-1, 1]).
    """
    observations = np.asarray(observations, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    if observations.ndim != 2 or actions.ndim != 2 or len(observations) != len(actions) or len(actions) == 0:
        raise ValueError(
            f"behavioral_cloning needs matching non-empty (N, obs_dim) observations and (N, act_dim) actions, "
            f"got shapes {observations.shape} and {actions.shape}"
        )
    rng = np.random.default_rng(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        policy = BCPolicy(obs_norm or Affine.standardize(observations), act_norm or Affine.unit_box(actions), hidden)
    device = resolve_device(device)
    policy.to(device)
    z = policy.obs_norm.normalize(torch.as_tensor(observations, device=device))
    u = policy.act_norm.normalize(torch.as_tensor(actions, device=device))
    optimizer = torch.optim.Adam(policy.parameters(), lr=lr)
    for _ in tqdm(range(steps), desc="behavioural cloning", disable=not progress, leave=False):
        idx = torch.as_tensor(rng.integers(len(z), size=min(batch_size, len(z))))
        optimizer.zero_grad()
        policy.loss(z[idx], u[idx]).backward()
        optimizer.step()
    return policy.cpu().eval()


class _Composite:
    """``g . pi_y . f``: the self-domain policy built from an expert policy and an alignment (Theorem 1)."""

    def __init__(self, alignment: Alignment, expert_policy: Policy):
        self.alignment, self.expert_policy = alignment, expert_policy

    def reset(self, seed: int | None = None) -> None:
        self.expert_policy.reset(seed)

    def act(self, observation: np.ndarray) -> np.ndarray:
        obs_y = self.alignment.map_states(np.asarray(observation)[None])[0]
        return self.alignment.map_actions(np.asarray(self.expert_policy.act(obs_y))[None])[0]


def adapt_policy(alignment: Alignment, expert_policy: Policy) -> Policy:
    """GAMA-PA: the zero-shot self-domain policy ``g . expert_policy . f``."""
    return _Composite(alignment, expert_policy)


def adapt_demonstrations(
    alignment: Alignment, observations: np.ndarray, actions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """GAMA-DA: expert ``(s_y, a_y)`` pairs carried into the self domain as ``(f^-1(s_y), g(a_y))``."""
    return alignment.inverse_map_states(observations), alignment.map_actions(actions)
