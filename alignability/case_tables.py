"""Theorems 1-2's hypotheses and conclusions as boolean tables: many self MDPs, maps and policies at once.

Every hypothesis and conclusion of Theorems 1-2 but objective 2 is a graph condition on exact tables (``O_M``,
``Q* = V*``, ``R_M``, transitions, the supports of the policies), so numpy decides it exactly for every self MDP of
one size (a :class:`Tables` block) and every map together: :func:`equations` gives Eq. 1-3 of Definition 1 and
``phi(supp eta_x)`` inside ``R_y``, :func:`policy_graph` what a composite policy ``g . pi_y . f`` reaches, plays
and visits in the long run, objective 1 and, from supports, objective 2 (:func:`alignability.alignments.sigma_matches`
says why supports decide it when the expert's long-run support is one recurrent class). The sweep
(:mod:`alignability.sweep`) counts cases from these tables; :mod:`alignability.theorem_cases` states each value once
more, case by case, and the tests check that both agree on every case of the small MDPs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np

from .alignments import optimally_reachable
from .mdp import FiniteMDP
from .solve import optimal_actions, optimality

__all__ = ["Tables", "tables", "all_maps", "equations", "policy_graph"]


@dataclass(frozen=True)
class Tables:
    """The exact tables of ``M`` MDPs of one size, stacked: the per-MDP work of a sweep, done once."""

    transitions: np.ndarray  # (M, S, A) next states
    start: np.ndarray  # (M,) the point-mass initial state
    optimal: np.ndarray  # (M, S, A) Q* = V*
    optimality: np.ndarray  # (M, S, A) the optimality function O_M
    reach: np.ndarray  # (M, S) R_M


def tables(mdps: Sequence[FiniteMDP]) -> Tables:
    """Stack the tables of MDPs of one size, each with a point-mass start."""
    if not mdps or len({(m.n_states, m.n_actions) for m in mdps}) != 1:
        raise ValueError("mdps: tables() needs a non-empty list of MDPs of one size")
    if any(sorted(m.initial) != [0] * (m.n_states - 1) + [1] for m in mdps):
        raise ValueError("mdps: tables() needs MDPs with a point-mass initial state")
    return Tables(
        np.array([m.transitions for m in mdps], dtype=np.intp),
        np.array([m.initial.index(1) for m in mdps], dtype=np.intp),
        np.array([optimal_actions(m) for m in mdps]),
        np.array([optimality(m) for m in mdps]),
        np.array([[s in optimally_reachable(m) for s in range(m.n_states)] for m in mdps], dtype=bool),
    )


def all_maps(n_from: int, n_to: int) -> np.ndarray:
    """Every map ``range(n_from) -> range(n_to)`` as a row, in :func:`itertools.product` order."""
    return np.array(list(product(range(n_to), repeat=n_from)), dtype=np.intp).reshape(-1, n_from)


def _image_covers(maps: np.ndarray, n_to: int, needed: np.ndarray) -> np.ndarray:
    """Per map (last axis: its values): its image contains every index where ``needed`` is true."""
    image = (maps[..., None] == np.arange(n_to)).any(axis=-2)
    return ~(needed & ~image).any(axis=-1)


def equations(x: Tables, y: Tables, phi: np.ndarray, psi: np.ndarray) -> dict[str, np.ndarray]:
    """Eq. 1-3 and ``phi(supp eta_x) in R_y`` for maps from the self MDPs of ``x`` to the one expert MDP of ``y``.

    ``phi`` has shape ``(M or 1, I, S_x)`` (state maps, per self MDP or shared), ``psi`` ``(I or 1, J, A_x)``; every
    value has shape ``(M, I, J)``: ``eq1_optimality``, ``eq3_dynamics``, ``phi_onto_optimal_states`` and
    ``psi_onto_optimal_actions`` (the halves of Eq. 2), ``eq2_surjectivity``, ``reduction``, ``initial_into_R_y``.
    """
    oy, ty, ry = y.optimality[0], y.transitions[0], y.reach[0]
    m = len(x.start)
    phi = np.broadcast_to(phi, (m,) + phi.shape[1:])
    s_y, a_y = phi[:, :, None, :, None], psi[None, :, :, None, :]  # expert (state, action) of self (s, a)
    o_image, t_image = oy[s_y, a_y], ty[s_y, a_y]  # (M, I, J, S_x, A_x)
    phi_next = phi[
        np.arange(m)[:, None, None, None], np.arange(phi.shape[1])[None, :, None, None], x.transitions[:, None]
    ]
    eq1 = ~(o_image & ~x.optimality[:, None, None]).any(axis=(3, 4))
    eq3 = ~(o_image & (t_image != phi_next[:, :, None])).any(axis=(3, 4))
    shape = eq1.shape
    phi_onto = np.broadcast_to(_image_covers(phi, len(ry), ry)[:, :, None], shape)
    psi_onto = np.broadcast_to(_image_covers(psi, oy.shape[1], oy.any(axis=0))[None], shape)
    initial = np.broadcast_to(ry[phi[np.arange(m), :, x.start]][:, :, None], shape)
    return {
        "eq1_optimality": eq1,
        "eq3_dynamics": eq3,
        "phi_onto_optimal_states": phi_onto,
        "psi_onto_optimal_actions": psi_onto,
        "eq2_surjectivity": phi_onto & psi_onto,
        "reduction": eq1 & eq3 & phi_onto & psi_onto,
        "initial_into_R_y": initial,
    }


def _closure(adjacency: np.ndarray) -> np.ndarray:
    """Reflexive-transitive closure of boolean ``(..., S, S)`` adjacency matrices."""
    n = adjacency.shape[-1]
    reach = adjacency | np.eye(n, dtype=bool)
    for _ in range(max(1, (n - 1).bit_length())):
        reach = np.matmul(reach.astype(np.uint8), reach.astype(np.uint8)) > 0
    return reach


def policy_graph(
    x: Tables, y: Tables, fs: np.ndarray, g: Sequence[int], support_y: np.ndarray, long_run_y: np.ndarray
) -> dict[str, np.ndarray]:
    """What ``pi_x = g . pi_y . f`` does in each self MDP of ``x``, for every state map ``fs[i]`` (``(I, S_x)``), one
    action map ``g`` and an expert policy with supports ``support_y`` (bool ``(S_y, A_y)``) and long-run support
    ``long_run_y`` (bool ``(S_y,)``) in the one expert MDP of ``y``:

    - ``plays`` ``(I, S_x, A_x)``: the self actions ``pi_x`` plays; ``visited`` ``(M, I, S_x)``: its long-run support
      (the closed classes the start reaches);
    - ``objective1`` ``(M, I)``: ``pi_x`` plays only optimal actions at the states it reaches (it is optimal);
    - ``objective2`` ``(M, I)``: ``f(visited) = long_run_y`` and ``f(P_x(s, g(a))) = P_y(f(s), a)`` wherever ``s``
      is visited and ``pi_y`` plays ``a`` at ``f(s)``: necessary for ``sigma_xy = sigma_yy``, and sufficient when
      ``long_run_y`` is one recurrent class (:func:`alignability.alignments.sigma_matches`).
    """
    m, (n_x, k_x) = len(x.start), x.transitions.shape[1:]
    g = np.asarray(g, dtype=np.intp)
    plays_y = support_y[fs]  # (I, S_x, A_y)
    plays = np.zeros(plays_y.shape[:2] + (k_x,), dtype=bool)
    for a_y, a_x in enumerate(g):
        plays[..., a_x] |= plays_y[..., a_y]
    step = x.transitions[:, None, :, :, None] == np.arange(n_x)  # (M, 1, S_x, A_x, S_x)
    closure = _closure((plays[None, :, :, :, None] & step).any(axis=3))  # (M, I, S_x, S_x)
    reached = closure[np.arange(m), :, x.start]  # (M, I, S_x)
    visited = reached & ~(closure & ~closure.transpose(0, 1, 3, 2)).any(axis=3)
    image = (visited[..., None] & (fs[None, :, :, None] == np.arange(len(long_run_y)))).any(axis=2)
    f_next = fs[np.arange(len(fs))[None, :, None, None], x.transitions[:, None][..., g]]  # (M, I, S_x, A_y)
    lumps = ~(visited[..., None] & plays_y[None] & (f_next != y.transitions[0][fs][None])).any(axis=(2, 3))
    return {
        "plays": plays,
        "visited": visited,
        "objective1": ~(reached[..., None] & plays[None] & ~x.optimal[:, None]).any(axis=(2, 3)),
        "objective2": (image == long_run_y).all(axis=2) & lumps,
    }
