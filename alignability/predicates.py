"""The hypotheses of the paper's theorems, each as its own exact predicate.

Assumption 1 (appendix) asks for deterministic dynamics, the paper's unichain property (Definition:
*every* policy induces an irreducible chain and every stochastic optimal policy an ergodic one) and a
dummy state and a dummy action; Theorem 2 uses a covering optimal policy. Each is checked separately
here, together with the standard unichain property (Puterman: every deterministic policy has a
single recurrent class), so that one can ask which hypothesis a given MDP meets. See docs/solving.md
for the proofs of the characterisations used.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import networkx as nx
import numpy as np

from .chains import is_ergodic, policy_chain, stochastic_policy
from .mdp import FiniteMDP, InvalidMDP
from .rationals import to_distribution
from .solve import is_optimal_policy, optimal_actions, optimal_policy, optimality

__all__ = [
    "is_deterministic",
    "deterministic_transitions",
    "is_deterministic_policy",
    "disjoint_cycles",
    "is_standard_unichain",
    "every_policy_irreducible",
    "optimal_policies_ergodic",
    "is_paper_unichain",
    "dummy_states",
    "dummy_actions",
    "has_dummy_state_and_action",
    "is_covering",
    "covering_policy",
]


def _kernel_rows(kernel: Sequence[Sequence[Sequence[Any]]]) -> list[list[tuple[Fraction, ...]]]:
    """Validate an S x A x S transition kernel ``kernel[s][a][t] = Pr(t | s, a)``."""
    kernel = kernel.tolist() if isinstance(kernel, np.ndarray) else kernel
    n = len(kernel)
    if n == 0:
        raise InvalidMDP("kernel: is empty; give kernel[s][a][t] = Pr(t | s, a) for at least one state")
    out = []
    for s, rows in enumerate(kernel):
        if len(rows) != len(kernel[0]) or len(rows) == 0:
            raise InvalidMDP(
                f"kernel[{s}]: has {len(rows)} actions, kernel[0] has {len(kernel[0])}; give the same A >= 1"
            )
        probs = []
        for a, row in enumerate(rows):
            if len(row) != n:
                raise InvalidMDP(f"kernel[{s}][{a}]: has {len(row)} entries, expected one per state ({n})")
            probs.append(to_distribution(row, f"kernel[{s}][{a}]", InvalidMDP))
        out.append(probs)
    return out


def is_deterministic(kernel: Sequence[Sequence[Sequence[Any]]]) -> bool:
    """Whether a general transition kernel ``kernel[s][a][t]`` has deterministic dynamics (Assumption 1).

    A :class:`FiniteMDP` is deterministic by construction (it stores ``P(s, a)`` as a state); this
    predicate checks the kernel of an MDP given in the general stochastic form before conversion
    with :func:`deterministic_transitions`.
    """
    return all(max(p) == 1 for rows in _kernel_rows(kernel) for p in rows)


def deterministic_transitions(kernel: Sequence[Sequence[Sequence[Any]]]) -> tuple[tuple[int, ...], ...]:
    """The ``transitions`` table of a deterministic kernel, for :class:`FiniteMDP`; InvalidMDP otherwise."""
    table = []
    for s, rows in enumerate(_kernel_rows(kernel)):
        out = []
        for a, p in enumerate(rows):
            if max(p) != 1:
                support = [t for t, x in enumerate(p) if x]
                raise InvalidMDP(
                    f"kernel[{s}][{a}]: reaches states {support} with probability {[str(p[t]) for t in support]}; "
                    "FiniteMDP needs one next state per (state, action)"
                )
            out.append(p.index(1))
        table.append(tuple(out))
    return tuple(table)


def is_deterministic_policy(m: FiniteMDP, pi: Sequence[Any]) -> bool:
    """Whether ``pi`` puts probability 1 on one action in every state."""
    return all(max(row) == 1 for row in stochastic_policy(m, pi))


def _transition_graph(m: FiniteMDP) -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_nodes_from(range(m.n_states))
    g.add_edges_from((s, t) for s, row in enumerate(m.transitions) for t in row)
    return g


def _cycle(g: nx.DiGraph) -> list[int] | None:
    try:
        return [u for u, _ in nx.find_cycle(g)]
    except nx.NetworkXNoCycle:
        return None


def disjoint_cycles(m: FiniteMDP) -> tuple[list[int], list[int]] | None:
    """Two vertex-disjoint cycles of the transition graph, or None when there are none.

    With deterministic dynamics, a deterministic policy is a functional graph whose recurrent classes
    are its cycles, so such a pair is exactly what a policy with two recurrent classes needs (play
    each cycle, anything elsewhere). The search: cycles lie in strongly connected components; inside
    one, if ``C1, C2`` are disjoint then ``C1`` contains a chordless cycle on a subset of its states,
    so it suffices to try each chordless cycle ``C`` and look for a cycle in the graph minus ``C``.
    """
    g = _transition_graph(m)
    cyclic = [c for c in nx.strongly_connected_components(g) if len(c) > 1 or g.has_edge(*[next(iter(c))] * 2)]
    if len(cyclic) > 1:
        first, second = sorted(cyclic, key=min)[:2]
        return _cycle(g.subgraph(first)), _cycle(g.subgraph(second))  # type: ignore[return-value]
    h = g.subgraph(cyclic[0])  # every state has an out-edge, so some component has a cycle
    for c in nx.chordless_cycles(h):
        rest = _cycle(h.subgraph(set(h) - set(c)))
        if rest is not None:
            return c, rest
    return None


def is_standard_unichain(m: FiniteMDP) -> bool:
    """Unichain in the standard sense: every deterministic policy's chain has one recurrent class.

    For deterministic dynamics this holds iff the transition graph has no two vertex-disjoint cycles
    (:func:`disjoint_cycles`). It then holds for stochastic policies too: a stochastic policy with two
    closed classes contains a deterministic one keeping both closed.
    """
    return disjoint_cycles(m) is None


def every_policy_irreducible(m: FiniteMDP) -> bool:
    """Part 1 of the paper's unichain Definition: every (stochastic) policy induces an irreducible chain.

    Equivalent to: every state has a single successor whatever the action, and the successor map is
    one cycle through all states. (If all deterministic policies are irreducible, each is a cyclic
    permutation; switching one state's action to a different successor gives that successor a second
    predecessor and leaves the old one without any, so no state has two successors. Stochastic policies
    only add edges to some deterministic policy's graph, so they are then irreducible too.)
    """
    succ = [set(row) for row in m.transitions]
    if any(len(ts) != 1 for ts in succ):
        return False
    nxt = [ts.pop() for ts in succ]
    s, steps = nxt[0], 1
    while s != 0 and steps <= m.n_states:
        s, steps = nxt[s], steps + 1
    return s == 0 and steps == m.n_states


def optimal_policies_ergodic(m: FiniteMDP) -> bool:
    """Part 2 of the paper's unichain Definition: every optimal policy induces an ergodic chain.

    "Every optimal policy" includes the deterministic ones. A deterministic chain is a functional
    graph; it is irreducible only if it is a single cycle through all ``S`` states, of period ``S``.
    So this holds iff the chain of one deterministic optimal policy is ergodic (then ``S = 1`` and every
    chain is the 1 x 1 identity), which is what is computed.
    """
    return is_ergodic(policy_chain(m, optimal_policy(m)))


def is_paper_unichain(m: FiniteMDP) -> bool:
    """The paper's unichain Definition (appendix): both :func:`every_policy_irreducible` and
    :func:`optimal_policies_ergodic`. With deterministic dynamics this forces ``S = 1`` (docs/solving.md)."""
    return every_policy_irreducible(m) and optimal_policies_ergodic(m)


def dummy_states(m: FiniteMDP) -> list[int]:
    """States ``s^d`` with ``O_M(s^d, a) = 0`` for every action (Assumption 1)."""
    return [int(s) for s in np.flatnonzero(~optimality(m).any(axis=1))]


def dummy_actions(m: FiniteMDP) -> list[int]:
    """Actions ``a^d`` with ``O_M(s, a^d) = 0`` for every state (Assumption 1)."""
    return [int(a) for a in np.flatnonzero(~optimality(m).any(axis=0))]


def has_dummy_state_and_action(m: FiniteMDP) -> bool:
    """The dummy part of Assumption 1: some dummy state and some dummy action exist."""
    return bool(dummy_states(m)) and bool(dummy_actions(m))


def is_covering(m: FiniteMDP, pi: Sequence[Any]) -> bool:
    """Covering optimal policy (appendix Definition): optimal, and ``O_M(s, a) = 1 => pi(a|s) > 0``."""
    policy = stochastic_policy(m, pi)
    om = optimality(m)
    return is_optimal_policy(m, policy) and all(policy[s][a] > 0 for s, a in zip(*np.nonzero(om)))


def covering_policy(m: FiniteMDP) -> tuple[tuple[Fraction, ...], ...]:
    """The policy uniform over the optimal actions ``Q*(s, a) = V*(s)`` of every state.

    Where ``O_M`` has a 1 in a row this is uniform over ``O_M(s, .)`` (there the two sets agree); on
    the other states (never visited by an optimal policy) it stays uniform over the optimal actions,
    so the policy is optimal from every start, not only from ``initial``.
    """
    opt = optimal_actions(m)
    return tuple(tuple(Fraction(int(x), int(row.sum())) for x in row) for row in opt)
