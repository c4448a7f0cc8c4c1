"""Hypothesis strategies for small FiniteMDPs and policies, shared by the alignability tests."""

from fractions import Fraction
from itertools import product

from hypothesis import strategies as st

from alignability import FiniteMDP

GAMMAS = (Fraction(1, 2), Fraction(9, 10), Fraction(1, 3), Fraction(2, 3))
# few distinct reward values, so that exact ties between actions are common
REWARDS = st.sampled_from([Fraction(0), Fraction(1), Fraction(1, 2), Fraction(3, 10), Fraction(-1), Fraction(2)])


@st.composite
def mdps(draw, max_states: int = 5, max_actions: int = 3, min_states: int = 1) -> FiniteMDP:
    """A random small MDP: uniform next states, rewards from a small set, an initial distribution."""
    n = draw(st.integers(min_states, max_states))
    k = draw(st.integers(1, max_actions))
    transitions = [[draw(st.integers(0, n - 1)) for _ in range(k)] for _ in range(n)]
    rewards = [[draw(REWARDS) for _ in range(k)] for _ in range(n)]
    weights = [draw(st.integers(0, 3)) for _ in range(n)]
    if not any(weights):
        weights[draw(st.integers(0, n - 1))] = 1
    initial = [Fraction(w, sum(weights)) for w in weights]
    return FiniteMDP(transitions, rewards, initial, draw(st.sampled_from(GAMMAS)))


@st.composite
def stochastic_policies(draw, m: FiniteMDP) -> tuple[tuple[Fraction, ...], ...]:
    """A random stochastic policy of ``m`` with some zero entries (random supports)."""
    rows = []
    for _ in range(m.n_states):
        weights = [draw(st.integers(0, 2)) for _ in range(m.n_actions)]
        if not any(weights):
            weights[draw(st.integers(0, m.n_actions - 1))] = 1
        rows.append(tuple(Fraction(w, sum(weights)) for w in weights))
    return tuple(rows)


def deterministic_policies(m: FiniteMDP):
    """Every deterministic policy of ``m`` (A^S of them): for brute-force reference answers."""
    return product(range(m.n_actions), repeat=m.n_states)
