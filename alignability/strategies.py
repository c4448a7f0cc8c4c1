"""Hypothesis strategies for finite deterministic MDPs, MDP pairs and the objects of Theorems 1-2.

Use them to property-test your own claims about MDP reductions::

    from hypothesis import given
    from alignability import check_reduction
    from alignability.strategies import lifts, mdps

    @given(lifts(mdps(max_states=4)))
    def test_lift_is_a_reduction(pair):
        mx, my, reduction = pair
        assert check_reduction(mx, my, *reduction)

Every strategy *builds* its cases to meet the stated properties (nothing is filtered at random):

- :func:`mdps`: random MDPs; :func:`goal_mdps`: MDPs whose optimal behaviour ends in one reward cycle
  (inside ``R_M`` the optimal edges have one terminal class), optionally started on that cycle (then
  every state of ``R_M`` is recurrent for every covering policy);
- :func:`relabellings` and :func:`lifts`: pairs ``(M_x, M_y, reduction)`` with a known reduction
  (a relabelled copy; states and actions split into copies); :func:`alignable_pairs` draws either;
- :func:`theorem1_cases`, :func:`theorem2_forward_cases`, :func:`theorem2_converse_cases`: objects
  meeting the hypotheses of the weakened Theorem 1, Theorem 2 (=>) and Theorem 2 (<=) of
  :mod:`alignability.theorems` by construction.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from fractions import Fraction
from typing import NamedTuple

import numpy as np
from hypothesis import strategies as st

from .alignments import Policy, composite_policy, optimally_reachable, state_distribution
from .generators import lift, relabel
from .maps import Reduction
from .mdp import FiniteMDP
from .solve import optimality

__all__ = [
    "GAMMAS",
    "REWARDS",
    "PairWithReduction",
    "ReductionCase",
    "AlignmentCase",
    "mdps",
    "goal_mdps",
    "relabellings",
    "lifts",
    "alignable_pairs",
    "policies",
    "deterministic_policies",
    "optimal_on_reachable_policies",
    "covering_policies",
    "theorem1_cases",
    "theorem2_forward_cases",
    "theorem2_converse_cases",
]

GAMMAS = (Fraction(1, 2), Fraction(9, 10), Fraction(1, 3))
#: Few distinct values, so that exact ties between actions (several optimal actions) are common.
REWARDS = (Fraction(0), Fraction(1), Fraction(1, 2), Fraction(-1))


class PairWithReduction(NamedTuple):
    mx: FiniteMDP
    my: FiniteMDP
    reduction: Reduction


class ReductionCase(NamedTuple):
    """Objects of Theorem 1 and Theorem 2 (=>): a reduction, an action map ``g`` and an expert policy."""

    mx: FiniteMDP
    my: FiniteMDP
    reduction: Reduction
    g: tuple[int, ...]
    pi_y: Policy


class AlignmentCase(NamedTuple):
    """Objects of Theorem 2 (<=): a state map ``f``, an action map ``g``, an expert policy; ``reduction``
    is the lift the case was built from (``f`` agrees with its ``phi`` where ``pi_x`` goes)."""

    mx: FiniteMDP
    my: FiniteMDP
    f: tuple[int, ...]
    g: tuple[int, ...]
    pi_y: Policy
    reduction: Reduction


def _distribution(draw: st.DrawFn, size: int, support: list[int] | None = None) -> list[Fraction]:
    """Random exact probabilities on ``support`` (default: all), each positive there."""
    support = list(range(size)) if support is None else support
    weights = [draw(st.integers(1, 3)) for _ in support]
    out = [Fraction(0)] * size
    for i, w in zip(support, weights):
        out[i] = Fraction(w, sum(weights))
    return out


def _subset(draw: st.DrawFn, items: list[int]) -> list[int]:
    """A random non-empty subset, in order."""
    chosen = draw(st.lists(st.sampled_from(items), min_size=1, max_size=len(items), unique=True))
    return sorted(chosen)


@st.composite
def mdps(
    draw: st.DrawFn,
    min_states: int = 1,
    max_states: int = 4,
    max_actions: int = 3,
    rewards: tuple[Fraction, ...] = REWARDS,
    gammas: tuple[Fraction, ...] = GAMMAS,
) -> FiniteMDP:
    """A random deterministic MDP: uniform successors, rewards from ``rewards``, a random initial
    distribution on a random non-empty set of states."""
    n = draw(st.integers(min_states, max_states))
    k = draw(st.integers(1, max_actions))
    transitions = [[draw(st.integers(0, n - 1)) for _ in range(k)] for _ in range(n)]
    reward = [[draw(st.sampled_from(rewards)) for _ in range(k)] for _ in range(n)]
    initial = _distribution(draw, n, _subset(draw, list(range(n))))
    return FiniteMDP(transitions, reward, initial, draw(st.sampled_from(gammas)))


@st.composite
def goal_mdps(
    draw: st.DrawFn, max_states: int = 5, max_actions: int = 3, start_on_cycle: bool = False, extra_states: int = 0
) -> FiniteMDP:
    """An MDP whose optimal behaviour ends in one *goal cycle*.

    States ``0..L-1`` form a cycle; at cycle state ``i`` a random non-empty set of actions leads to
    ``i + 1 (mod L)`` with reward 1 (ties), every other edge has reward 0. Every state off the cycle
    has an action to a smaller state, so every state reaches the cycle. Hence the optimal edges lead
    every state towards the cycle and stay on it: inside ``R_M`` they have exactly one terminal class,
    the cycle. With ``start_on_cycle`` the initial distribution sits on the cycle (then ``R_M`` is the
    cycle and every covering policy makes all of ``R_M`` recurrent); ``extra_states`` guarantees that
    many states off the cycle (dummy states when ``start_on_cycle``). States are then relabelled at random.
    """
    n = draw(st.integers(1 + extra_states, max(1 + extra_states, max_states)))
    k = draw(st.integers(1, max_actions))
    length = draw(st.integers(1, n - extra_states))
    transitions = [[draw(st.integers(0, n - 1)) for _ in range(k)] for _ in range(n)]
    rewards = [[0] * k for _ in range(n)]
    for i in range(length):
        for a in _subset(draw, list(range(k))):
            transitions[i][a] = (i + 1) % length
            rewards[i][a] = 1
    for s in range(length, n):  # a way towards the cycle (off the cycle every reward is 0)
        transitions[s][draw(st.integers(0, k - 1))] = draw(st.integers(0, s - 1))
    initial = _distribution(draw, n, _subset(draw, list(range(length if start_on_cycle else n))))
    m = FiniteMDP(transitions, rewards, initial, draw(st.sampled_from(GAMMAS)))
    return relabel(m, draw(st.permutations(range(n))), list(range(k)))


@st.composite
def relabellings(draw: st.DrawFn, base: st.SearchStrategy[FiniteMDP] | None = None) -> PairWithReduction:
    """``(M_x, M_y, permutation)``: ``M_y`` drawn from ``base`` and ``M_x`` a relabelled copy of it."""
    my = draw(base if base is not None else mdps())
    state_perm = draw(st.permutations(range(my.n_states)))
    action_perm = draw(st.permutations(range(my.n_actions)))
    mx = relabel(my, state_perm, action_perm)
    # relabel(my, perms) maps my -> mx; the reduction mx -> my is its inverse
    phi = tuple(sorted(range(my.n_states), key=state_perm.__getitem__))
    psi = tuple(sorted(range(my.n_actions), key=action_perm.__getitem__))
    return PairWithReduction(mx, my, Reduction(phi, psi))


def _spread_on_optimal_copies(lifted: FiniteMDP, phi: tuple[int, ...], my: FiniteMDP, draw: st.DrawFn) -> FiniteMDP:
    """The lift with its initial mass on every copy of every optimally reachable expert state: then
    each such copy is optimally reachable, which makes the projection a reduction (Eq. 1)."""
    reach = optimally_reachable(my)
    support = [s for s in range(lifted.n_states) if phi[s] in reach]
    initial = _distribution(draw, lifted.n_states, support)
    return FiniteMDP(lifted.transitions, lifted.rewards, initial, lifted.gamma)


@st.composite
def lifts(
    draw: st.DrawFn,
    base: st.SearchStrategy[FiniteMDP] | None = None,
    max_state_copies: int = 3,
    max_action_copies: int = 2,
) -> PairWithReduction:
    """``(M_x, M_y, projection)``: every state of ``M_y`` split into copies and every action too
    (:func:`alignability.generators.lift`, successors drawn at random), started on every copy of every
    optimally reachable state of ``M_y``, so that the projection is a reduction. It merges states
    whenever a state has two copies: those come first, so that hypothesis (which favours and shrinks toward
    the first choice) mostly draws merging lifts, whatever its version."""
    my = draw(base if base is not None else mdps(max_states=3))
    k = draw(st.sampled_from([*range(2, max_state_copies + 1), 1]))
    c = draw(st.integers(1, max_action_copies))
    lifted, reduction = lift(my, np.random.default_rng(draw(st.integers(0, 2**32 - 1))), k, c)
    return PairWithReduction(_spread_on_optimal_copies(lifted, reduction.phi, my, draw), my, reduction)


def alignable_pairs(base: st.SearchStrategy[FiniteMDP] | None = None) -> st.SearchStrategy[PairWithReduction]:
    """A relabelled copy or a lift: ``M_x`` reduces to ``M_y`` by the returned reduction."""
    return st.one_of(relabellings(base), lifts(base))


@st.composite
def policies(draw: st.DrawFn, m: FiniteMDP) -> Policy:
    """A random stochastic policy of ``m`` (random supports, exact weights)."""
    return tuple(
        tuple(_distribution(draw, m.n_actions, _subset(draw, list(range(m.n_actions))))) for _ in range(m.n_states)
    )


def deterministic_policies(m: FiniteMDP) -> Iterator[tuple[int, ...]]:
    """Every deterministic policy of ``m`` (``A^S`` of them), an action per state: brute force for reference answers."""
    return itertools.product(range(m.n_actions), repeat=m.n_states)


def _rows(draw: st.DrawFn, m: FiniteMDP, on_reachable: str) -> Policy:
    o = optimality(m)
    reach = optimally_reachable(m)
    rows = []
    for s in range(m.n_states):
        optimal = [a for a in range(m.n_actions) if o[s][a]]
        if s in reach:
            support = optimal if on_reachable == "all" else _subset(draw, optimal)
        else:
            support = _subset(draw, list(range(m.n_actions)))
        rows.append(tuple(_distribution(draw, m.n_actions, support)))
    return tuple(rows)


@st.composite
def optimal_on_reachable_policies(draw: st.DrawFn, m: FiniteMDP) -> Policy:
    """A policy playing only ``O_M``-optimal actions on ``R_M`` (some of them, random weights) and
    anything elsewhere: optimal, and the hypothesis of the weakened Theorem 1."""
    return _rows(draw, m, "some")


@st.composite
def covering_policies(draw: st.DrawFn, m: FiniteMDP) -> Policy:
    """A covering optimal policy: on ``R_M`` every ``O_M``-optimal action with a random positive
    weight, elsewhere anything (those states are never visited)."""
    return _rows(draw, m, "all")


def _section(draw: st.DrawFn, psi: tuple[int, ...], n_actions_y: int) -> tuple[int, ...]:
    """A random ``g`` with ``psi(g(a)) = a`` (every expert action has a preimage under a lift)."""
    return tuple(draw(st.sampled_from([a for a, b in enumerate(psi) if b == a_y])) for a_y in range(n_actions_y))


@st.composite
def theorem1_cases(draw: st.DrawFn, base: st.SearchStrategy[FiniteMDP] | None = None) -> ReductionCase:
    """Objects meeting the weakened Theorem 1: a lift (a reduction whose ``phi`` sends the initial
    states into ``R_y``), a random section ``g`` of ``psi``, and ``pi_y`` optimal on ``R_y``."""
    mx, my, reduction = draw(lifts(base))
    return ReductionCase(
        mx, my, reduction, _section(draw, reduction.psi, my.n_actions), draw(optimal_on_reachable_policies(my))
    )


@st.composite
def theorem2_forward_cases(draw: st.DrawFn, max_states: int = 4, max_actions: int = 3) -> ReductionCase:
    """Objects meeting the weakened Theorem 2 (=>): a lift of a goal MDP (one terminal class of optimal
    edges in ``R_y``), the proof's ``g`` (smallest preimage) and a random covering ``pi_y``."""
    mx, my, reduction = draw(lifts(goal_mdps(max_states, max_actions), max_state_copies=2))
    g = tuple(reduction.psi.index(a) for a in range(my.n_actions))
    return ReductionCase(mx, my, reduction, g, draw(covering_policies(my)))


@st.composite
def theorem2_converse_cases(draw: st.DrawFn, max_states: int = 4, max_actions: int = 3) -> AlignmentCase:
    """Objects meeting the weakened Theorem 2 (<=).

    ``M_y`` is a goal MDP started on its cycle (so ``R_y``, the cycle, is recurrent; there is a dummy
    state off the cycle); ``M_x`` a lift of it; ``g`` an injective section of the lift's ``psi`` (the
    lift splits actions only when ``M_y`` has an action never optimal, a dummy action); ``pi_y`` a
    random covering policy; ``f`` the lift's ``phi`` changed at random on states ``pi_x`` never
    reaches in the long run, so that ``f`` is a reduction's ``phi`` only on ``supp(sigma_xx)``.
    """
    my = draw(goal_mdps(max_states, max_actions, start_on_cycle=True, extra_states=1))
    o = optimality(my)
    has_dummy_action = not o.any(axis=0).all()
    c = draw(st.sampled_from([2, 1])) if has_dummy_action else 1
    k = draw(st.sampled_from([2, 1]))  # two copies first: cases that merge states
    lifted, reduction = lift(my, np.random.default_rng(draw(st.integers(0, 2**32 - 1))), k, c)
    mx = _spread_on_optimal_copies(lifted, reduction.phi, my, draw)
    g = _section(draw, reduction.psi, my.n_actions)
    pi_y = draw(covering_policies(my))
    pi_x_support = state_distribution(mx, composite_policy(reduction.phi, g, pi_y, mx.n_actions))
    f = tuple(phi if pi_x_support[s] else draw(st.integers(0, my.n_states - 1)) for s, phi in enumerate(reduction.phi))
    return AlignmentCase(mx, my, f, g, pi_y, reduction)
