from collections import Counter
from fractions import Fraction

import numpy as np
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from mdp_strategies import REWARDS, deterministic_policies, mdps, stochastic_policies

from alignability import FiniteMDP, InvalidMDP
from alignability.chains import is_ergodic, is_irreducible, occupancy_measure, policy_chain, recurrent_classes
from alignability.predicates import (
    covering_policy,
    deterministic_transitions,
    disjoint_cycles,
    dummy_actions,
    dummy_states,
    every_policy_irreducible,
    has_dummy_state_and_action,
    is_covering,
    is_deterministic,
    is_deterministic_policy,
    is_paper_unichain,
    is_standard_unichain,
    optimal_policies_ergodic,
)
from alignability.solve import is_optimal_policy, optimal_values, optimality

SETTINGS = settings(max_examples=120, derandomize=True, deadline=None)


@st.composite
def cycle_mdps(draw, max_states: int = 5) -> FiniteMDP:
    """MDPs whose every action leads to the same successor, the successors forming one cycle, with one
    state's actions sometimes redirected (so that the property can fail)."""
    n = draw(st.integers(1, max_states))
    k = draw(st.integers(1, 3))
    order = draw(st.permutations(range(n)))
    nxt = {order[i]: order[(i + 1) % n] for i in range(n)}
    transitions = [[nxt[s]] * k for s in range(n)]
    if draw(st.booleans()):
        s, a = draw(st.integers(0, n - 1)), draw(st.integers(0, k - 1))
        transitions[s][a] = draw(st.integers(0, n - 1))
    rewards = [[draw(st.sampled_from(REWARDS)) for _ in range(k)] for _ in range(n)]
    return FiniteMDP(transitions, rewards, [1] + [0] * (n - 1), "9/10")


any_mdps = st.one_of(mdps(max_states=5, max_actions=3), cycle_mdps())


def returns(m: FiniteMDP, pi) -> Fraction:
    q = occupancy_measure(m, pi)
    return sum(q[s][a] * m.rewards[s][a] for s in range(m.n_states) for a in range(m.n_actions))


def test_standard_unichain_is_no_two_disjoint_cycles_by_brute_force():
    seen = Counter()

    @SETTINGS
    @given(any_mdps, st.data())
    def check(m, data):
        brute = all(len(recurrent_classes(policy_chain(m, p))) == 1 for p in deterministic_policies(m))
        assert is_standard_unichain(m) == brute
        witness = disjoint_cycles(m)
        if witness is not None:  # a policy playing both cycles has two recurrent classes
            c1, c2 = witness
            assert not set(c1) & set(c2)
            policy = [0] * m.n_states
            for cycle in (c1, c2):
                for u, v in zip(cycle, cycle[1:] + cycle[:1]):
                    policy[u] = m.transitions[u].index(v)
            assert len(recurrent_classes(policy_chain(m, policy))) >= 2
        else:  # and then stochastic policies have a single recurrent class too
            assert len(recurrent_classes(policy_chain(m, data.draw(stochastic_policies(m))))) == 1
        seen[brute] += 1

    check()
    require_cases(seen, {True: 30, False: 13})


def test_every_policy_irreducible_matches_brute_force():
    seen = Counter()

    @SETTINGS
    @given(any_mdps, st.data())
    def check(m, data):
        brute = all(is_irreducible(policy_chain(m, p)) for p in deterministic_policies(m))
        assert every_policy_irreducible(m) == brute
        if brute:
            assert is_irreducible(policy_chain(m, data.draw(stochastic_policies(m))))
        seen[brute] += 1

    check()
    require_cases(seen, {True: 17, False: 24})


def test_optimal_policies_ergodic_matches_brute_force_and_forces_one_state():
    seen = Counter()

    @settings(SETTINGS, max_examples=80)
    @given(st.one_of(mdps(max_states=4, max_actions=3), cycle_mdps()))
    def check(m):
        j_star = sum(e * v for e, v in zip(m.initial, optimal_values(m)))
        optimal = [p for p in deterministic_policies(m) if returns(m, p) == j_star]
        brute = all(is_ergodic(policy_chain(m, p)) for p in optimal) and is_ergodic(policy_chain(m, covering_policy(m)))
        assert optimal_policies_ergodic(m) == brute
        # the paper's unichain property (with deterministic dynamics) holds only for one-state MDPs,
        # which have no room for a dummy state: Assumption 1 is unsatisfiable
        assert is_paper_unichain(m) == (m.n_states == 1)
        assert not (is_paper_unichain(m) and has_dummy_state_and_action(m))
        seen["one state"] += m.n_states == 1
        seen["every policy irreducible, several states"] += every_policy_irreducible(m) and m.n_states > 1

    check()
    require_cases(seen, {"one state": 6, "every policy irreducible, several states": 7})


def test_covering_policy_is_covering_and_its_occupancy_support_is_the_optimality_function():
    @SETTINGS
    @given(mdps(max_states=5, max_actions=3))
    def check(m):
        pi = covering_policy(m)
        assert is_optimal_policy(m, pi) and is_covering(m, pi)
        support = np.array([[x > 0 for x in row] for row in occupancy_measure(m, pi)])
        assert np.array_equal(support, optimality(m))

    check()


def test_is_covering_matches_its_definition():
    seen = Counter()

    @SETTINGS
    @given(st.data())
    def check(data):
        m = data.draw(mdps(max_states=4, max_actions=3))
        cover = covering_policy(m)
        pi = [cover[s] if data.draw(st.booleans()) else row for s, row in enumerate(data.draw(stochastic_policies(m)))]
        optimal = returns(m, pi) == sum(e * v for e, v in zip(m.initial, optimal_values(m)))
        covers = all(pi[s][a] > 0 for s, a in zip(*np.nonzero(optimality(m))))
        assert is_covering(m, pi) == (optimal and covers)
        seen[optimal, covers] += 1

    check()
    require_cases(seen, {(True, True): 5, (True, False): 2, (False, True): 4})


def test_dummies_on_a_small_example():
    # state 2 is never reached by an optimal policy; action 1 is never optimal where it matters
    m = FiniteMDP([[0, 2], [0, 1], [2, 2]], [[1, 0], [0, 0], [0, 0]], [1, 0, 0], "1/2")
    assert dummy_states(m) == [1, 2] and dummy_actions(m) == [1]
    assert has_dummy_state_and_action(m)
    one = FiniteMDP([[0]], [[1]], [1], "1/2")
    assert dummy_states(one) == [] and not has_dummy_state_and_action(one)


@SETTINGS
@given(mdps(max_states=5, max_actions=3))
def test_dummies_match_the_optimality_function(m):
    om = optimality(m)
    assert dummy_states(m) == [s for s in range(m.n_states) if not om[s].any()]
    assert dummy_actions(m) == [a for a in range(m.n_actions) if not om[:, a].any()]


def test_deterministic_kernels():
    m = FiniteMDP([[1, 0], [1, 1]], [[0, 0], [0, 0]], [1, 0], "1/2")
    kernel = [[[int(t == nxt) for t in range(2)] for nxt in row] for row in m.transitions]
    assert is_deterministic(kernel) and deterministic_transitions(kernel) == m.transitions
    kernel[1][0] = ["1/2", "1/2"]
    assert not is_deterministic(kernel)
    with pytest.raises(InvalidMDP, match=r"kernel\[1\]\[0\]: reaches states \[0, 1\]"):
        deterministic_transitions(kernel)
    with pytest.raises(InvalidMDP, match=r"kernel\[0\]\[1\]: is not a distribution"):
        is_deterministic([[[1, 0], ["1/2", "1/3"]], [[1, 0], [0, 1]]])
    with pytest.raises(InvalidMDP, match=r"kernel\[0\]\[0\]: has 1 entries"):
        is_deterministic([[[1]], [[1]]])


def test_deterministic_policies():
    m = FiniteMDP([[1, 0], [1, 1]], [[0, 0], [0, 0]], [1, 0], "1/2")
    assert is_deterministic_policy(m, (1, 0)) and is_deterministic_policy(m, [[0, 1], [1, 0]])
    assert not is_deterministic_policy(m, [[0, 1], ["1/2", "1/2"]])
