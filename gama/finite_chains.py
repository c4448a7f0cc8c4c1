"""Markov-chain quantities of a finite deterministic MDP under a soft policy, in torch and differentiable in the
policy: its chain, its discounted occupancy, the Cesàro limit of its state distribution, and the triple
distribution ``sigma`` of Definition 4 under soft maps. :mod:`gama.finite` builds GAMA's objectives from them;
:mod:`alignability` computes the same quantities exactly (in fractions), and tests/test_finite_gama.py holds one
against the other.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse.csgraph import connected_components

from alignability import FiniteMDP

__all__ = [
    "DTYPE",
    "dynamics_tensor",
    "composite_policy",
    "policy_chain",
    "occupancy",
    "cesaro_limit",
    "triple",
    "state_distribution",
]

DTYPE = torch.float64


def dynamics_tensor(m: FiniteMDP) -> torch.Tensor:
    """``E[s, a, t] = [P(s, a) = t]``, the deterministic dynamics as a 0/1 tensor."""
    return torch.nn.functional.one_hot(torch.tensor(m.next_state.tolist()), m.n_states).to(DTYPE)


def composite_policy(f: torch.Tensor, pi_y: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """``pi_x(a_x | s_x) = sum f(s_y | s_x) pi_y(a_y | s_y) g(a_x | a_y)``: the policy ``g . pi_y . f``."""
    return torch.einsum("...sy,...yb,...ba->...sa", f, pi_y, g)


def policy_chain(successors: torch.Tensor, policy: torch.Tensor) -> torch.Tensor:
    """``P_pi[s, t] = sum_a pi(a | s) E[s, a, t]`` for dynamics ``E`` (S x A x S, rows distributions)."""
    return torch.einsum("...sa,sat->...st", policy, successors)


def occupancy(successors: torch.Tensor, policy: torch.Tensor, initial: torch.Tensor, gamma: float) -> torch.Tensor:
    """``q_pi(s, a) = pi(a | s) sum_t gamma^t Pr(s_t = s)`` (paper, "Alignable MDPs"), from ``d (I - gamma P) = eta``;
    unnormalised, as :func:`alignability.occupancy_measure`."""
    chain = policy_chain(successors, policy)
    eye = torch.eye(chain.shape[-1], dtype=chain.dtype)
    d = torch.linalg.solve((eye - gamma * chain).transpose(-1, -2), initial.expand(chain.shape[:-1]))
    return d.unsqueeze(-1) * policy


def _structure(support: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Recurrent classes and transient states of a chain's 0/1 support graph."""
    n_comp, labels = connected_components(support, directed=True, connection="strong")
    classes, transient = [], []
    for c in range(n_comp):
        members = np.flatnonzero(labels == c)
        if support[members][:, labels != c].any():  # probability leaves the class: transient
            transient.extend(members)
        else:
            classes.append(members)
    return classes, np.array(sorted(transient), dtype=np.int64)


def cesaro_limit(chain: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
    """``lim_T 1/T sum_{t<T} start P^t`` (defined for periodic chains too), differentiable in ``P``.

    The same construction as :func:`alignability.stationary_distribution`: the mass each recurrent
    class absorbs from ``start`` times the class's stationary distribution. The class structure is read
    from the support of ``P``, which must be the same across a batch (it is under softmax maps).
    """
    supports = (chain > 0).reshape(-1, *chain.shape[-2:]).numpy()
    if not (supports == supports[0]).all():
        raise ValueError("chain: the batch mixes support graphs; compute each chain's limit separately")
    classes, transient = _structure(supports[0])
    start = start.expand(chain.shape[:-1])
    out = torch.zeros_like(start)
    if len(transient):
        q = chain[..., transient[:, None], transient]
        eye = torch.eye(len(transient), dtype=chain.dtype)
        visits = torch.linalg.solve((eye - q).transpose(-1, -2), start[..., transient])
    for members in classes:
        mass = start[..., members].sum(-1)
        if len(transient):
            mass = mass + torch.einsum("...t,...tc->...", visits, chain[..., transient[:, None], members])
        p = chain[..., members[:, None], members]
        a = (p - torch.eye(len(members), dtype=chain.dtype)).transpose(-1, -2).clone()
        a[..., -1, :] = 1.0
        b = torch.zeros(len(members), dtype=chain.dtype)
        b[-1] = 1.0
        out[..., members] = mass.unsqueeze(-1) * torch.linalg.solve(a, b.expand(*a.shape[:-1]))
    return out


def triple(
    state_dist: torch.Tensor, f: torch.Tensor, pi_y: torch.Tensor, g: torch.Tensor, successors: torch.Tensor
) -> torch.Tensor:
    """``sigma(s_y, a_y, s_y')``: the distribution of ``(f(s_x), a_y, f(P_x(s_x, g(a_y))))`` for ``s_x``
    drawn from ``state_dist``, ``a_y ~ pi_y(f(s_x))`` (Definition 4 with soft maps drawn independently
    each step). With ``f``, ``g`` identities it is the expert's ``sigma_yy``. ``successors`` may carry
    leading batch axes (one dynamics model per batch element)."""
    f_next = torch.einsum("...sat,...ty->...say", successors, f)  # f(P_x(s_x, a_x))
    after = torch.einsum("...ba,...say->...sby", g, f_next)
    return torch.einsum("...s,...sy,...yb,...sbt->...ybt", state_dist, f, pi_y, after)


def state_distribution(successors, policy, initial, gamma: float, sigma: str) -> torch.Tensor:
    """The state distribution of ``policy`` that ``sigma`` names (:data:`gama.finite.SIGMAS`): the Cesàro limit
    from ``initial``, or the normalised discounted occupancy."""
    if sigma == "cesaro":
        return cesaro_limit(policy_chain(successors, policy), initial)
    return (1 - gamma) * occupancy(successors, policy, initial, gamma).sum(-1)
