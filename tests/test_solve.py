import math
from collections import Counter
from fractions import Fraction

import cvxpy as cp
import numpy as np
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from mdp_strategies import deterministic_policies, mdps, stochastic_policies

from alignability import FiniteMDP
from alignability.chains import InvalidPolicy, occupancy_measure
from alignability.solve import (
    is_optimal_policy,
    optimal_actions,
    optimal_reachable_states,
    optimal_values,
    optimality,
    policy_values,
    q_values,
)

SETTINGS = settings(max_examples=120, derandomize=True, deadline=None)


def expected_return(m: FiniteMDP, pi) -> Fraction:
    """J(pi) from the occupancy measure (exact linear solve), independent of the solver."""
    q = occupancy_measure(m, pi)
    return sum(q[s][a] * m.rewards[s][a] for s in range(m.n_states) for a in range(m.n_actions))


def brute_optimality(m: FiniteMDP) -> tuple[tuple[Fraction, ...], np.ndarray]:
    """V* as the best value over every deterministic policy, and O_M from its definition restricted
    to deterministic optimal policies (enough, see the module docstring): the union of the supports
    of their occupancy measures."""
    policies = list(deterministic_policies(m))
    v_star = tuple(max(vs) for vs in zip(*(policy_values(m, p) for p in policies)))
    returns = {p: expected_return(m, p) for p in policies}
    best = max(returns.values())
    om = np.zeros((m.n_states, m.n_actions), dtype=bool)
    for p, ret in returns.items():
        if ret == best:
            q = occupancy_measure(m, p)
            om |= np.array([[x > 0 for x in row] for row in q])
    return v_star, om


def test_optimal_values_and_optimality_match_brute_force():
    seen = Counter()

    @SETTINGS
    @given(mdps(max_states=4, max_actions=3))
    def check(m):
        v_star, om = brute_optimality(m)
        assert optimal_values(m) == v_star
        assert np.array_equal(optimality(m), om)
        seen["ties"] += bool((optimal_actions(m).sum(axis=1) > 1).any())
        seen["unreached optimal pairs"] += bool((optimal_actions(m) & ~om).any())
        seen["several optimal pairs"] += om.sum() > m.n_states

    check()
    require_cases(seen, {"ties": 6, "unreached optimal pairs": 13, "several optimal pairs": 5})


@SETTINGS
@given(mdps(max_states=6, max_actions=3))
def test_bellman_optimality_holds_exactly(m):
    v, q = optimal_values(m), q_values(m)
    assert all(math.gcd(x.numerator, x.denominator) == 1 and x.denominator > 0 for x in v)  # lowest terms
    for s in range(m.n_states):
        assert all(q[s][a] == m.rewards[s][a] + m.gamma * v[m.transitions[s][a]] for a in range(m.n_actions))
        assert v[s] == max(q[s])
    assert np.array_equal(optimal_actions(m), [[x == v[s] for x in row] for s, row in enumerate(q)])
    assert np.array_equal(optimality(m), optimal_actions(m) & optimal_reachable_states(m)[:, None])


def test_is_optimal_policy_matches_the_expected_return():
    seen = Counter()

    @settings(SETTINGS, max_examples=300)
    @given(st.data())
    def check(data):
        m = data.draw(mdps(max_states=5, max_actions=3))
        if data.draw(st.sampled_from([True, False])):  # start in state 0: optimal play may leave states unvisited
            m = FiniteMDP(m.transitions, m.rewards, [int(s == 0) for s in range(m.n_states)], m.gamma)
        opt = optimal_actions(m)
        pi = [list(row) for row in data.draw(stochastic_policies(m))]
        # Restrict rows to the optimal actions: either exactly on the states optimal play reaches (the policy is
        # then optimal, its other rows random: off the path it may act suboptimally) or on random states.
        on_path, reach = data.draw(st.booleans()), optimal_reachable_states(m)
        for s in range(m.n_states):
            if reach[s] if on_path else data.draw(st.booleans()):
                best = np.flatnonzero(opt[s])
                pi[s] = [Fraction(int(a in best), len(best)) for a in range(m.n_actions)]
        j_star = sum(e * v for e, v in zip(m.initial, optimal_values(m)))
        optimal = expected_return(m, pi) == j_star
        assert expected_return(m, pi) <= j_star
        assert is_optimal_policy(m, pi) == optimal
        seen[optimal] += 1
        seen["off-path suboptimal"] += optimal and not all(
            opt[s][a] for s in range(m.n_states) for a in range(m.n_actions) if pi[s][a]
        )

    check()
    require_cases(seen, {True: 20, False: 20, "off-path suboptimal": 5})


def test_large_random_mdp_values_are_in_lowest_terms_and_satisfy_bellman():
    rng = np.random.default_rng(1)
    n = 3000
    m = FiniteMDP(rng.integers(0, n, (n, 3)), (rng.integers(-9, 10, (n, 3)) / 4).tolist(), [1] + [0] * (n - 1), "7/8")
    v, q = optimal_values(m), q_values(m)
    assert all(math.gcd(x.numerator, x.denominator) == 1 for x in v)
    assert all(v[s] == max(q[s]) for s in range(n))
    assert v == policy_values(m, tuple(int(np.argmax(row)) for row in optimal_actions(m)))


def test_values_match_the_linear_program_solved_with_cvxpy():
    rng = np.random.default_rng(0)
    for n, k in [(30, 3), (60, 4)]:
        m = FiniteMDP(rng.integers(0, n, (n, k)), rng.integers(-5, 6, (n, k)), [1] + [0] * (n - 1), "9/10")
        v = cp.Variable(n)
        nxt, r = m.next_state, np.array(m.rewards, dtype=float)
        constraints = [v[nxt[:, a]] * float(m.gamma) + r[:, a] <= v for a in range(k)]
        cp.Problem(cp.Minimize(cp.sum(v)), constraints).solve()
        np.testing.assert_allclose(v.value, [float(x) for x in optimal_values(m)], atol=1e-5)


def tie_mdp() -> FiniteMDP:
    """State 0: action 0 earns 3/10 then stops (absorbing 0-reward state 2); action 1 earns 1/10 and
    moves to state 1, worth 2/5 (self-loop reward 1/5, gamma 1/2): Q = 1/10 + 1/2 * 2/5 = 3/10, a tie."""
    return FiniteMDP([[2, 1], [1, 1], [2, 2]], [["3/10", "1/10"], ["1/5", "1/5"], [0, 0]], [1, 0, 0], "1/2")


def test_exact_ties_are_kept_where_a_float_argmax_breaks_them():
    m = tie_mdp()
    # a float solver: value iteration to convergence, then the argmax set
    r, g, nxt = np.array(m.rewards, dtype=float), float(m.gamma), m.next_state
    v = np.zeros(m.n_states)
    for _ in range(200):
        v = (r + g * v[nxt]).max(axis=1)
    q = r + g * v[nxt]
    assert list(np.flatnonzero(q[0] == q[0].max())) == [1]  # floats: 0.3 < 0.30000000000000004
    assert q_values(m)[0] == (Fraction(3, 10), Fraction(3, 10))
    assert optimal_actions(m)[0].tolist() == [True, True]
    assert optimality(m)[0].tolist() == [True, True]
    assert is_optimal_policy(m, (0, 0, 0)) and is_optimal_policy(m, (1, 0, 0))


def test_differences_below_float_resolution_are_decided_exactly():
    eps = Fraction(1, 10**30)  # 1 and 1 + eps are the same float
    m = FiniteMDP([[0, 0], [1, 1]], [[1, 1 + eps], [0, 0]], [1, 0], "1/2")
    assert optimal_actions(m)[0].tolist() == [False, True]
    assert optimal_values(m)[0] == 2 * (1 + eps)
    assert not is_optimal_policy(m, (0, 0))


def test_rewards_too_large_for_floats_are_solved_exactly():
    big = 10**400
    m = FiniteMDP([[1, 0], [0, 1]], [[big, 0], [0, big + 1]], [1, 0], "1/2")
    v_star, om = brute_optimality(m)
    assert optimal_values(m) == v_star and np.array_equal(optimality(m), om)


def test_solution_is_cached_and_read_only():
    m = tie_mdp()
    for fn in (optimal_actions, optimality, optimal_reachable_states):
        assert fn(m) is fn(m)
        with pytest.raises(ValueError):
            fn(m)[0] = False


@pytest.mark.parametrize(
    "policy, needle", [((0, 0), "has 2 entries"), ((0, 5, 0), r"policy\[1\]"), ((0, True, 0), r"policy\[1\]")]
)
def test_bad_policies_are_rejected(policy, needle):
    with pytest.raises(InvalidPolicy, match=needle):
        policy_values(tie_mdp(), policy)


def test_exact_improvement_rounds_fix_float_proposals(monkeypatch):
    """Rewards differing by 1e-30 are equal in floats: the float proposal is often wrong and exact
    (incremental) policy-iteration rounds must fix it; checked against brute force."""
    import alignability.solve as solve

    calls = Counter()
    evaluate = solve._evaluate

    def counting(*args):
        calls["rounds"] += 1
        evaluate(*args)

    monkeypatch.setattr(solve, "_evaluate", counting)
    tiny = Fraction(1, 10**30)
    seen = Counter()

    @SETTINGS
    @given(st.data())
    def check(data):
        n, k = data.draw(st.integers(2, 4)), data.draw(st.integers(2, 3))
        transitions = [[data.draw(st.integers(0, n - 1)) for _ in range(k)] for _ in range(n)]
        rewards = [[data.draw(st.sampled_from([1, 1 + tiny, 1 - tiny, 0])) for _ in range(k)] for _ in range(n)]
        m = FiniteMDP(transitions, rewards, [1] + [0] * (n - 1), data.draw(st.sampled_from(["9/10", "1/2"])))
        calls["rounds"] = 0
        v_star, om = brute_optimality(m)
        calls["rounds"] = 0
        assert optimal_values(m) == v_star and np.array_equal(optimality(m), om)
        seen["several rounds"] += calls["rounds"] > 1

    check()
    require_cases(seen, {"several rounds": 20})


@pytest.mark.parametrize("gamma", ["999999/1000000", Fraction(1) - Fraction(1, 10**20)])
def test_discounts_close_to_one(gamma):
    m = FiniteMDP([[1, 2], [0, 1], [2, 0]], [[0, "1/3"], [1, 0], [0, "1/2"]], [1, 0, 0], gamma)
    v_star, om = brute_optimality(m)
    assert optimal_values(m) == v_star and np.array_equal(optimality(m), om)


def test_discount_below_float_range_is_solved_exactly():
    """gamma = 1e-400 is 0.0 as a float, so a float filter would miss the future term gamma V(1) ~ 1e-200."""
    g = Fraction(1, 10**400)
    tie = g * 10**200 / (1 - g)  # Q(0, 0) = gamma V(1) = Q(0, 1)
    m = FiniteMDP([[1, 2], [1, 1], [2, 2]], [[0, tie], [10**200, 10**200], [0, 0]], [1, 0, 0], g)
    assert optimal_actions(m)[0].tolist() == [True, True]
    v_star, om = brute_optimality(m)
    assert optimal_values(m) == v_star and np.array_equal(optimality(m), om)


def _chain(n: int, gamma: str = "1/2") -> FiniteMDP:
    """``n`` states in a line ending in a self-loop with reward 1: ``V(s) = 2**-(n-1-s) * 2``, so the exact values take
    about ``n**2 / 2`` bits in all."""
    rewards = [[0]] * (n - 1) + [[1]]
    return FiniteMDP([[min(s + 1, n - 1)] for s in range(n)], rewards, [1] + [0] * (n - 1), gamma)


def test_values_past_the_size_bound_are_refused_not_run_out_of_memory(monkeypatch):
    """A 10^5-state chain's exact values would take 600 MB; past MAX_EXACT_BITS the solver stops with a message
    naming the cause. Here the bound is lowered to 10,000 bits: a 100-state chain (5,000 bits) passes, 200 do not."""
    from alignability import solve

    monkeypatch.setattr(solve, "MAX_EXACT_BITS", 10_000)
    assert optimal_values(_chain(100))[0] == Fraction(2, 2**99)
    with pytest.raises(solve.ExactSizeError, match=r"pass 10,000 bits .* after 1\d\d of 200 states: .* q\*\*L"):
        optimal_values(_chain(200))
    with pytest.raises(solve.ExactSizeError):
        policy_values(_chain(200), [0] * 200)


def test_progress_appears_on_a_terminal_only_after_the_delay(monkeypatch):
    """Long exact work shows a bar on a terminal (here a fake one, with no delay); a pipe, or work shorter than the
    delay, gets none."""
    import io
    import sys

    from alignability import progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    for delay, stderr, shown in ((0, Terminal(), True), (0, io.StringIO(), False), (60, Terminal(), False)):
        monkeypatch.setattr(progress, "DELAY", delay)
        monkeypatch.setattr(sys, "stderr", stderr)
        optimal_values(_chain(50))
        assert ("solving exactly" in stderr.getvalue()) is shown, (delay, stderr.getvalue())
