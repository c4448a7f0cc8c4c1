from collections import Counter
from fractions import Fraction
from math import gcd

import networkx as nx
import numpy as np
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from mdp_strategies import mdps, stochastic_policies

from alignability import FiniteMDP
from alignability.chains import (
    InvalidPolicy,
    communicating_classes,
    is_ergodic,
    is_irreducible,
    occupancy_measure,
    period,
    policy_chain,
    recurrent_classes,
    stationary_distribution,
    stochastic_policy,
    transient_states,
    triple_distribution,
)
from alignability.solve import policy_values

SETTINGS = settings(max_examples=150, derandomize=True, deadline=None)


def support_graph(P) -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_nodes_from(range(len(P)))
    g.add_edges_from((s, t) for s, row in enumerate(P) for t, p in enumerate(row) if p)
    return g


def brute_period(P, s: int) -> int:
    """gcd of the return times t <= 4 n^2 of state s, from boolean matrix powers."""
    a = np.array([[bool(p) for p in row] for row in P])
    power, g = np.eye(len(P), dtype=bool), 0
    for t in range(1, 4 * len(P) ** 2 + 1):
        power = (power.astype(int) @ a.astype(int)) > 0
        if power[s, s]:
            g = gcd(g, t)
    return g


def cesaro_float(P, start, steps: int = 2000) -> np.ndarray:
    a = np.array([[float(p) for p in row] for row in P])
    x, total = np.array([float(p) for p in start]), np.zeros(len(P))
    for _ in range(steps):
        total += x
        x = x @ a
    return total / steps


def matvec(x, P):
    return tuple(sum(x[s] * P[s][t] for s in range(len(P))) for t in range(len(P)))


def test_two_cycle_is_periodic_and_cesaro_limit_is_uniform():
    m = FiniteMDP([[1, 2], [0, 0], [2, 1]], [[0, 0], [0, 0], [0, 0]], [1, 0, 0], "9/10")
    P = policy_chain(m, (0, 0, 0))
    assert recurrent_classes(P) == [frozenset({0, 1}), frozenset({2})]
    assert period(P, {0, 1}) == 2 and period(P, {2}) == 1
    assert not is_irreducible(P) and transient_states(P) == frozenset()
    assert stationary_distribution(P, 0) == (Fraction(1, 2), Fraction(1, 2), 0)
    mixed = policy_chain(m, [["1/2", "1/2"], [1, 0], [0, 1]])
    assert is_irreducible(mixed) and is_ergodic(mixed)  # cycles of lengths 2 and 3
    assert stationary_distribution(mixed, 2) == (Fraction(2, 5), Fraction(2, 5), Fraction(1, 5))


def test_absorption_splits_the_start_mass():
    # state 0 moves to the absorbing states 1 and 2 with probability 1/3 and 2/3, or stays
    m = FiniteMDP([[0, 1, 2], [1, 1, 1], [2, 2, 2]], [[0] * 3] * 3, [1, 0, 0], "1/2")
    P = policy_chain(m, [["1/2", "1/6", "1/3"], [1, 0, 0], [1, 0, 0]])
    assert transient_states(P) == frozenset({0})
    assert stationary_distribution(P, 0) == (0, Fraction(1, 3), Fraction(2, 3))


def test_chain_structure_matches_networkx_and_matrix_powers():
    seen = Counter()

    @SETTINGS
    @given(st.data())
    def check(data):
        m = data.draw(mdps(max_states=6))
        P = policy_chain(m, data.draw(stochastic_policies(m)))
        assert all(sum(row) == 1 for row in P)
        g = support_graph(P)
        classes = recurrent_classes(P)
        assert set(communicating_classes(P)) == {frozenset(c) for c in nx.strongly_connected_components(g)}
        assert set(classes) == {frozenset(c) for c in nx.attracting_components(g)}
        assert transient_states(P) == frozenset(range(m.n_states)) - set().union(*classes)
        for cls in classes:
            assert period(P, cls) == brute_period(P, min(cls))
        assert is_irreducible(P) == nx.is_strongly_connected(g)
        assert is_ergodic(P) == (nx.is_strongly_connected(g) and brute_period(P, 0) == 1)
        seen["periodic"] += any(period(P, c) > 1 for c in classes)
        seen["several classes"] += len(classes) > 1
        seen["transient"] += bool(transient_states(P))
        seen["ergodic"] += is_ergodic(P)

    check()
    require_cases(seen, {"periodic": 6, "several classes": 9, "transient": 20, "ergodic": 10})


@SETTINGS
@given(st.data())
def test_stationary_distribution_is_the_cesaro_limit(data):
    m = data.draw(mdps(max_states=5))
    P = policy_chain(m, data.draw(stochastic_policies(m)))
    start = m.initial
    mu = stationary_distribution(P, start)
    assert sum(mu) == 1 and all(p >= 0 for p in mu)
    assert matvec(mu, P) == mu  # invariant
    assert stationary_distribution(P, matvec(start, P)) == mu  # the Cesàro limit forgets one step
    assert all(mu[s] == 0 for s in transient_states(P))
    np.testing.assert_allclose([float(p) for p in mu], cesaro_float(P, start), atol=1e-2)


@SETTINGS
@given(st.data())
def test_occupancy_measure_is_the_discounted_visit_count(data):
    m = data.draw(mdps(max_states=5))
    pi = data.draw(stochastic_policies(m))
    q = occupancy_measure(m, pi)
    assert sum(map(sum, q)) == 1 / (1 - m.gamma)
    d = [sum(row) for row in q]
    P = policy_chain(m, pi)
    # flow equation: d = eta + gamma d P
    assert tuple(e + m.gamma * x for e, x in zip(m.initial, matvec(d, P))) == tuple(d)
    assert all(q[s][a] == d[s] * Fraction(pi[s][a]) for s in range(m.n_states) for a in range(m.n_actions))


@SETTINGS
@given(st.data())
def test_occupancy_gives_the_return_of_a_deterministic_policy(data):
    m = data.draw(mdps(max_states=5))
    pi = tuple(data.draw(st.integers(0, m.n_actions - 1)) for _ in range(m.n_states))
    q = occupancy_measure(m, pi)
    ret = sum(q[s][a] * m.rewards[s][a] for s in range(m.n_states) for a in range(m.n_actions))
    assert ret == sum(e * v for e, v in zip(m.initial, policy_values(m, pi)))


@SETTINGS
@given(st.data())
def test_triple_distribution_marginals(data):
    m = data.draw(mdps(max_states=5))
    pi = data.draw(stochastic_policies(m))
    sigma = triple_distribution(m, pi)
    mu = stationary_distribution(policy_chain(m, pi), m.initial)
    assert sum(sigma.values()) == 1 and all(p > 0 for p in sigma.values())
    for s in range(m.n_states):
        assert sum(p for (x, _, _), p in sigma.items() if x == s) == mu[s]
    for s, a, t in sigma:
        assert t == m.transitions[s][a] and pi[s][a] > 0
    # the next-state marginal is mu too, since mu is invariant
    for t in range(m.n_states):
        assert sum(p for (_, _, y), p in sigma.items() if y == t) == mu[t]


def test_deterministic_and_point_mass_policies_agree():
    m = FiniteMDP([[1, 0], [1, 0]], [[1, 0], [0, 1]], ["1/2", "1/2"], "1/2")
    assert stochastic_policy(m, (1, 0)) == ((0, 1), (1, 0))
    assert policy_chain(m, (1, 0)) == policy_chain(m, [[0, 1], [1, 0]])


@pytest.mark.parametrize(
    "pi, needle",
    [
        ((0,), "expected 2 entries"),
        ((0, 2), r"policy\[1\]: action 2"),
        ([[1, 0], ["1/2", "1/3"]], r"policy\[1\]: .* not a distribution"),
        ([[1, 0], [2, -1]], r"policy\[1\]"),
        ([[1, 0], [1]], r"policy\[1\]: expected"),
        ([[1, 0], [float("nan"), 0]], r"policy\[1\]\[0\]"),
    ],
)
def test_bad_policies_name_the_entry(pi, needle):
    m = FiniteMDP([[1, 0], [1, 0]], [[1, 0], [0, 1]], ["1/2", "1/2"], "1/2")
    with pytest.raises(InvalidPolicy, match=needle):
        stochastic_policy(m, pi)


def test_bad_chains_and_classes_are_rejected():
    with pytest.raises(InvalidPolicy, match=r"chain\[0\]"):
        recurrent_classes([[Fraction(1, 2), 0], [0, 1]])
    with pytest.raises(InvalidPolicy, match="communicating class"):
        period([[0, 1], [0, 1]], {0})  # no cycle through 0
    with pytest.raises(InvalidPolicy, match="start"):
        stationary_distribution([[1]], [2])
