"""Small MDPs to try reductions on: the paper's Figure 2, a joint-alignment example, and constructors
(relabel, lift, torus, star, random) used by the tests and benchmarks.

Every constructor is deterministic given its arguments; randomness comes only from an explicit
``np.random.Generator``.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from .maps import Reduction
from .mdp import FiniteMDP

__all__ = ["figure2", "figure2_wait", "joint_example", "relabel", "lift", "torus", "star", "random_mdp"]

_GAMMA = Fraction(9, 10)


def _figure2_x(wait: bool) -> FiniteMDP:
    # states 1, 2 -> 3 -> 4 -> (blue: 1, red: 2); grey stays put
    transitions = [[2, 2, 0], [2, 2, 1], [3, 3, 2], [0, 1, 3]]
    rewards = [[0, 0, 1] if wait else [1, 1, 0] for _ in range(4)]
    initial = [0, 0, 0, 1] if wait else [1, 0, 0, 0]
    return FiniteMDP(transitions, rewards, initial, _GAMMA, ["1", "2", "3", "4"], ["blue", "red", "grey"])


def _figure2_y(wait: bool) -> FiniteMDP:
    # a -> b -> c -> a under green; grey stays put
    transitions = [[1, 0], [2, 1], [0, 2]]
    rewards = [[0, 1] if wait else [1, 0] for _ in range(3)]
    initial = [0, 0, 1] if wait else [1, 0, 0]
    return FiniteMDP(transitions, rewards, initial, _GAMMA, ["a", "b", "c"], ["green", "grey"])


def figure2() -> tuple[FiniteMDP, FiniteMDP, Reduction]:
    """The paper's Figure 2, reconstructed: ``M_x`` (states 1-4; blue, red, grey) reduces to
    ``M_y`` (states a, b, c; green, grey) by ``phi(1) = phi(2) = a``, ``phi(3) = b``, ``phi(4) = c``,
    blue, red -> green, grey -> grey.

    In ``M_x`` blue and red both pay 1 and are optimal everywhere: the trace runs 1|2 -> 3 -> 4 and
    back (blue to 1, red to 2); grey is a self-loop paying 0. ``M_y`` is the green cycle a -> b -> c.
    Γ(M_x, M_y) has 9 elements: the 3 rotations of the cycle times 3 action maps (blue and red both
    to green, or one of them to grey).
    """
    return _figure2_x(False), _figure2_y(False), Reduction((0, 0, 1, 2), (0, 0, 1))


def figure2_wait() -> tuple[FiniteMDP, FiniteMDP]:
    """A second task on Figure 2's domains: only grey (stay) pays, and play starts in 4 (resp. c), so
    the only optimal pair is (4, grey) (resp. (c, grey)). Γ has 8 elements: phi(4) = c and
    psi = (green, green, grey) are pinned, phi(1), phi(2), phi(3) are free in {a, b}."""
    return _figure2_x(True), _figure2_y(True)


def joint_example() -> list[tuple[FiniteMDP, FiniteMDP]]:
    """Two MDP pairs on the same domains (:func:`figure2`, 9 reductions, and :func:`figure2_wait`,
    8 reductions) whose only shared reduction is Figure 2's: the first pins the cycle up to rotation,
    the second pins the rotation and the action map."""
    mx, my, _ = figure2()
    return [(mx, my), figure2_wait()]


def relabel(m: FiniteMDP, state_perm: Sequence[int], action_perm: Sequence[int]) -> FiniteMDP:
    """``m`` with state ``s`` renamed ``state_perm[s]`` and action ``a`` renamed ``action_perm[a]``:
    ``(state_perm, action_perm)`` is then a permutation from ``m`` to the result."""
    sp, ap = [int(v) for v in state_perm], [int(v) for v in action_perm]
    if sorted(sp) != list(range(m.n_states)):
        raise ValueError(f"state_perm: must be a permutation of 0..{m.n_states - 1}")
    if sorted(ap) != list(range(m.n_actions)):
        raise ValueError(f"action_perm: must be a permutation of 0..{m.n_actions - 1}")
    transitions = [[0] * m.n_actions for _ in range(m.n_states)]
    rewards = [[Fraction(0)] * m.n_actions for _ in range(m.n_states)]
    initial = [Fraction(0)] * m.n_states
    for s in range(m.n_states):
        initial[sp[s]] = m.initial[s]
        for a in range(m.n_actions):
            transitions[sp[s]][ap[a]] = sp[m.transitions[s][a]]
            rewards[sp[s]][ap[a]] = m.rewards[s][a]
    states = [m.state_label(sp.index(s)) for s in range(m.n_states)] if m.state_names else None
    actions = [m.action_label(ap.index(a)) for a in range(m.n_actions)] if m.action_names else None
    return FiniteMDP(transitions, rewards, initial, m.gamma, states, actions)


def lift(
    m: FiniteMDP, rng: np.random.Generator, state_copies: int = 3, action_copies: int = 1
) -> tuple[FiniteMDP, Reduction]:
    """Split every state into ``state_copies`` copies and every action into ``action_copies``.

    Copy ``(s, i)`` is index ``s * state_copies + i``; action ``(a, c)`` is ``a * action_copies + c``;
    it leads to a copy, drawn by ``rng``, of ``P(s, a)`` with reward ``R(s, a)``; the initial mass of
    ``s`` is split evenly. Returns the lifted MDP and the projection ``(s, i) -> s``, ``(a, c) -> a``,
    which is a reduction onto ``m`` whenever every copy of an optimally reachable state is itself
    optimally reachable (always so when ``m.initial`` has full support).
    """
    k, c = state_copies, action_copies
    if k < 1 or c < 1:
        raise ValueError("state_copies, action_copies: must be >= 1")
    n, na = m.n_states * k, m.n_actions * c
    transitions = [[0] * na for _ in range(n)]
    rewards = [[Fraction(0)] * na for _ in range(n)]
    for s in range(m.n_states):
        for i in range(k):
            for a in range(m.n_actions):
                for j in range(c):
                    transitions[s * k + i][a * c + j] = m.transitions[s][a] * k + int(rng.integers(k))
                    rewards[s * k + i][a * c + j] = m.rewards[s][a]
    initial = [m.initial[s // k] / k for s in range(n)]
    phi = tuple(s // k for s in range(n))
    psi = tuple(a // c for a in range(na))
    return FiniteMDP(transitions, rewards, initial, m.gamma), Reduction(phi, psi)


def torus(n: int, m: int | None = None) -> FiniteMDP:
    """An ``n x m`` torus: state ``(i, j)`` is ``i * m + j``; actions up, down, left, right wrap
    around; all rewards 0 (every action is optimal); the walk starts in state 0."""
    m = n if m is None else m
    moves = [(-1, 0), (1, 0), (0, -1), (0, 1)]
    transitions = [[((i + di) % n) * m + (j + dj) % m for di, dj in moves] for i in range(n) for j in range(m)]
    initial = [1] + [0] * (n * m - 1)
    return FiniteMDP(transitions, [[0] * 4] * (n * m), initial, _GAMMA, None, ["up", "down", "left", "right"])


def star(leaves: int, actions: int) -> FiniteMDP:
    """A hub (state 0) whose actions all loop on itself and ``leaves`` leaves whose actions all lead
    to the hub; the initial distribution is uniform on the leaves; all rewards 0."""
    if leaves < 1 or actions < 1:
        raise ValueError("leaves, actions: must be >= 1")
    transitions = [[0] * actions for _ in range(leaves + 1)]
    initial = [Fraction(0)] + [Fraction(1, leaves)] * leaves
    return FiniteMDP(transitions, [[0] * actions] * (leaves + 1), initial, _GAMMA)


def random_mdp(
    n_states: int, n_actions: int, rng: np.random.Generator, reward_levels: int = 2, gamma: Fraction = _GAMMA
) -> FiniteMDP:
    """Uniform random successors, integer rewards in ``0..reward_levels-1``, uniform initial
    distribution (so every state is optimally reachable)."""
    transitions = rng.integers(n_states, size=(n_states, n_actions)).tolist()
    rewards = rng.integers(reward_levels, size=(n_states, n_actions)).tolist()
    initial = [Fraction(1, n_states)] * n_states
    return FiniteMDP(transitions, rewards, initial, gamma)
