"""Reductions against a brute-force enumeration of all maps, on tiny MDPs, plus known reductions."""

import itertools
import math
from collections import Counter
from fractions import Fraction

import numpy as np
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st

from alignability import FiniteMDP, is_optimal_policy, optimal_actions, optimal_values, optimality, policy_values
from alignability.generators import figure2, joint_example, lift, random_mdp, relabel, star, torus
from alignability.reductions import (
    InvalidReduction,
    Reduction,
    action_section,
    adapt_policy,
    alignable,
    check_reduction,
    count_joint_reductions,
    count_permutations,
    count_reductions,
    joint_reductions,
    permutations,
    reduces_to,
    reductions,
)
from alignability.refinement import refine
from alignability.search import Problem

# -- a literal reading of Definition 1, independent of the library's search ----------------------


def by_definition(mx, my, phi, psi):
    ox, oy = optimality(mx), optimality(my)
    for sx, ax, sy, ay in itertools.product(
        range(mx.n_states), range(mx.n_actions), range(my.n_states), range(my.n_actions)
    ):
        if oy[phi[sx], psi[ax]] and not ox[sx, ax]:  # eq. 1
            return False
        if oy[sy, ay] and (sy not in phi or ay not in psi):  # eq. 2
            return False
        if oy[sy, ay] and phi[sx] == sy and psi[ax] == ay and my.transitions[sy][ay] != phi[mx.transitions[sx][ax]]:
            return False  # eq. 3
    return True


def is_reduction_fast(ox, oy, px, py, phi, psi):
    """Definition 1 on arrays (the same reading as :func:`by_definition`, vectorised)."""
    hit = oy[np.ix_(phi, psi)]
    if (hit & ~ox).any():
        return False
    if not (set(np.flatnonzero(oy.any(axis=1))) <= set(phi) and set(np.flatnonzero(oy.any(axis=0))) <= set(psi)):
        return False
    return bool((py[np.ix_(phi, psi)] == np.asarray(phi)[px])[hit].all())


def brute_force(pairs, bijective=False):
    """Every pair of maps (all S_y^S_x x A_y^A_x of them, or all bijections) that passes Definition 1."""
    mx, my = pairs[0]
    arrays = [(optimality(x), optimality(y), x.next_state, y.next_state) for x, y in pairs]
    if bijective:
        if (mx.n_states, mx.n_actions) != (my.n_states, my.n_actions):
            return set()
        phis = itertools.permutations(range(my.n_states))
        psis = list(itertools.permutations(range(my.n_actions)))
    else:
        phis = itertools.product(range(my.n_states), repeat=mx.n_states)
        psis = list(itertools.product(range(my.n_actions), repeat=mx.n_actions))
    return {
        Reduction(phi, psi)
        for phi in phis
        for psi in psis
        if all(is_reduction_fast(*arr, list(phi), list(psi)) for arr in arrays)
    }


@st.composite
def tiny_mdp(draw, n_states, n_actions):
    transitions = draw(
        st.lists(
            st.lists(st.integers(0, n_states - 1), min_size=n_actions, max_size=n_actions),
            min_size=n_states,
            max_size=n_states,
        )
    )
    rewards = draw(
        st.lists(
            st.lists(st.integers(0, 1), min_size=n_actions, max_size=n_actions), min_size=n_states, max_size=n_states
        )
    )
    support = draw(st.sets(st.integers(0, n_states - 1), min_size=1))
    initial = [Fraction(1, len(support)) if s in support else 0 for s in range(n_states)]
    return FiniteMDP(transitions, rewards, initial, Fraction(1, 2))


def same_size_pairs():
    """Two tiny MDPs with the same numbers of states (1-4) and actions (1-3): candidates for a permutation."""
    return st.integers(1, 4).flatmap(
        lambda n: st.integers(1, 3).flatmap(lambda a: st.tuples(tiny_mdp(n, a), tiny_mdp(n, a)))
    )


@st.composite
def tiny_pair(draw, max_x=4, max_y=3, max_a=2):
    """Half the time unrelated MDPs, half the time a lift of the second MDP (reductions likely)."""
    if draw(st.booleans()):
        nx, ny = draw(st.integers(1, max_x)), draw(st.integers(1, max_y))
        ax, ay = draw(st.integers(1, max_a)), draw(st.integers(1, max_a))
        return draw(tiny_mdp(nx, ax)), draw(tiny_mdp(ny, ay))
    ny, ay = draw(st.integers(1, 2)), draw(st.integers(1, max_a))
    my = draw(tiny_mdp(ny, ay))
    k = draw(st.integers(1, max_x // ny))
    c = draw(st.integers(1, max(1, max_a // ay)))
    mx, _ = lift(my, np.random.default_rng(draw(st.integers(0, 2**32 - 1))), k, c)
    return mx, my


@st.composite
def task_pairs(draw):
    """2-3 tasks on shared domains: one lifted dynamics over one base dynamics, rewards and starts per task.
    The larger sizes come first (hypothesis favours the first choice), so that most cases have reductions for
    the tasks to disagree on."""
    ny, ay, k = (draw(st.sampled_from([2, 1])) for _ in range(3))
    seed = draw(st.integers(0, 2**32 - 1))
    base = draw(tiny_mdp(ny, ay))
    pairs = []
    for _ in range(draw(st.integers(2, 3))):
        task = draw(tiny_mdp(ny, ay))
        my = FiniteMDP(base.transitions, task.rewards, task.initial, task.gamma)
        mx, _ = lift(my, np.random.default_rng(seed), k)
        pairs.append((mx, my))
    return pairs


def test_search_matches_brute_force():
    stats = Counter()

    @settings(max_examples=120, derandomize=True)
    @given(tiny_pair())
    def check(pair):
        mx, my = pair
        listed = list(reductions(mx, my))
        assert len(listed) == len(set(listed)), "a reduction was listed twice"
        expected = brute_force([pair])
        assert set(listed) == expected
        assert count_reductions(mx, my) == len(expected)
        assert (reduces_to(mx, my) is not None) == bool(expected)
        stats["some"] += bool(expected)
        stats["several"] += len(expected) >= 2

    check()
    require_cases(stats, {"some": 30, "several": 6})


def test_permutations_match_brute_force():
    stats = Counter()

    @settings(max_examples=80, derandomize=True)
    @given(same_size_pairs())
    def check(pair):
        mx, my = pair
        listed = list(permutations(mx, my))
        expected = brute_force([pair], bijective=True)
        assert len(listed) == len(set(listed)) and set(listed) == expected
        assert count_permutations(mx, my) == len(expected)
        stats["some"] += bool(expected)

    check()
    require_cases(stats, {"some": 14})


def test_joint_reductions_match_intersection_of_brute_force():
    stats = Counter()

    @settings(max_examples=200, derandomize=True)
    @given(task_pairs())
    def check(pairs):
        each = [brute_force([p]) for p in pairs]
        shared = set.intersection(*each)
        listed = list(joint_reductions(pairs))
        assert len(listed) == len(set(listed)) and set(listed) == shared
        assert count_joint_reductions(pairs) == len(shared)
        stats["shared"] += bool(shared)
        stats["smaller"] += bool(shared) and len(shared) < min(map(len, each))

    check()
    require_cases(stats, {"shared": 10, "smaller": 2})


def test_check_reduction_agrees_with_definition():
    stats = Counter()

    @settings(max_examples=150, derandomize=True)
    @given(tiny_pair(), st.data())
    def check(pair, data):
        mx, my = pair
        phi = data.draw(st.lists(st.integers(0, my.n_states - 1), min_size=mx.n_states, max_size=mx.n_states))
        psi = data.draw(st.lists(st.integers(0, my.n_actions - 1), min_size=mx.n_actions, max_size=mx.n_actions))
        result = check_reduction(mx, my, phi, psi)
        assert bool(result) == by_definition(mx, my, phi, psi)
        arrays = optimality(mx), optimality(my), mx.next_state, my.next_state
        assert bool(result) == is_reduction_fast(*arrays, phi, psi)
        stats[bool(result)] += 1
        for v in result.violations:
            assert v.condition in ("optimality", "surjectivity", "dynamics") and str(v)

    check()
    require_cases(stats, {True: 10, False: 10})


# -- colour refinement (the search's signatures where eq. 1 is an equality) -----------------------


def test_refined_colours_are_preserved_by_a_relabelling():
    stats = Counter()

    @settings(max_examples=60, derandomize=True)
    @given(st.integers(1, 40), st.integers(1, 3), st.integers(1, 3), st.integers(0, 2**32 - 1))
    def check(n, a, levels, seed):
        rng = np.random.default_rng(seed)
        m = random_mdp(n, a, rng, reward_levels=levels)
        sp, ap = rng.permutation(n), rng.permutation(a)
        my = relabel(m, sp, ap)
        ox, oy = optimality(m), optimality(my)
        colours = refine(
            np.zeros(2 * n, dtype=np.int64),
            [np.concatenate([ox, oy[:, ap]])],
            [np.concatenate([m.next_state, my.next_state[:, ap] + n])],
        )
        assert (colours[:n] == colours[n:][sp]).all()
        stats["split"] += len(set(colours.tolist())) > 1

    check()
    require_cases(stats, {"split": 20})


def test_refined_search_equals_state_by_state_search():
    """The refined signatures (and the one-candidate check they allow) give the same permutations, in the
    same order, and the same counts as the search without refinement; both kinds of case occur."""
    stats = Counter()

    @settings(max_examples=80, derandomize=True)
    @given(st.integers(1, 30), st.integers(1, 3), st.integers(1, 3), st.integers(0, 2), st.integers(0, 2**32 - 1))
    def check(n, a, levels, kind, seed):
        rng = np.random.default_rng(seed)
        m = torus(2 + n % 3, 2 + n % 2) if kind == 2 else random_mdp(n, a, rng, reward_levels=levels)
        my = relabel(m, rng.permutation(m.n_states), rng.permutation(m.n_actions)) if kind else m
        fast, plain = Problem([(m, my)], True), Problem([(m, my)], True, refinement=False)
        assert list(fast.solutions()) == list(plain.solutions())
        assert fast.count() == plain.count()
        for _, compat in fast.psi_maps():
            stats["one candidate" if compat.matching() is not None else "searched"] += 1

    check()
    require_cases(stats, {"one candidate": 17, "searched": 20})


# -- counting interchangeable states in closed form ----------------------------------------------


def with_twins(m, rng, copies):
    """``m`` plus copies of some states that nothing enters (twins of each other)."""
    n = m.n_states
    sources = rng.integers(n, size=copies)
    transitions = [list(r) for r in m.transitions] + [list(m.transitions[s]) for s in sources]
    rewards = [list(r) for r in m.rewards] + [list(m.rewards[s]) for s in sources]
    initial = [Fraction(1, n + copies)] * (n + copies)
    return FiniteMDP(transitions, rewards, initial, m.gamma)


@pytest.mark.parametrize("seed", range(12))
def test_twin_counting_matches_enumeration(seed):
    rng = np.random.default_rng(seed)
    base = random_mdp(3, 2, rng, reward_levels=1 + seed % 2)
    mx = with_twins(base, rng, copies=int(rng.integers(2, 5)))
    my = base if seed % 3 else with_twins(base, rng, copies=1)
    assert count_reductions(mx, my) == sum(1 for _ in reductions(mx, my))
    assert count_permutations(mx, mx) == sum(1 for _ in permutations(mx, mx))


@pytest.mark.parametrize(("leaves", "actions"), [(1, 1), (2, 2), (3, 2), (4, 2), (3, 3)])
def test_star_counts_match_brute_force(leaves, actions):
    s = star(leaves, actions)
    expected = brute_force([(s, s)])
    assert (
        count_reductions(s, s)
        == count_permutations(s, s)
        == len(expected)
        == math.factorial(leaves) * math.factorial(actions)
    )


def test_star_of_ten_leaves_is_counted_without_listing():
    s = star(10, 4)
    assert count_reductions(s, s) == count_permutations(s, s) == math.factorial(10) * math.factorial(4) == 87_091_200


@pytest.mark.parametrize(("n", "m"), [(2, 2), (2, 3), (3, 3)])
def test_torus_permutations(n, m):
    t = torus(n, m)
    listed = list(permutations(t, t))
    assert count_permutations(t, t) == len(listed) == len(set(listed)) == count_reductions(t, t)
    if n * m <= 6:
        assert set(listed) == brute_force([(t, t)], bijective=True)


def test_torus_5x5_has_200_permutations():
    t = torus(5)
    assert count_permutations(t, t) == count_reductions(t, t) == 200  # 25 translations x 8 symmetries of the square


# -- known reductions ----------------------------------------------------------------------------


def test_relabelled_mdp_has_its_relabelling_among_its_permutations():
    stats = Counter()

    @settings(max_examples=40, derandomize=True)
    @given(st.integers(1, 8), st.integers(1, 3), st.integers(0, 2**32 - 1))
    def check(n, a, seed):
        rng = np.random.default_rng(seed)
        m = random_mdp(n, a, rng, reward_levels=int(rng.integers(1, 3)))
        sp, ap = rng.permutation(n).tolist(), rng.permutation(a).tolist()
        listed = list(permutations(m, relabel(m, sp, ap)))
        assert Reduction(tuple(sp), tuple(ap)) in listed
        stats["nontrivial"] += sp != sorted(sp)

    check()
    require_cases(stats, {"nontrivial": 9})


def test_identity_is_always_a_permutation():
    @settings(max_examples=40, derandomize=True)
    @given(st.integers(1, 6).flatmap(lambda n: st.integers(1, 3).flatmap(lambda a: tiny_mdp(n, a))))
    def check(m):
        identity = Reduction(tuple(range(m.n_states)), tuple(range(m.n_actions)))
        assert check_reduction(m, m, *identity).is_permutation
        assert identity in set(permutations(m, m))

    check()


@pytest.mark.parametrize(("seed", "state_copies", "action_copies"), [(0, 3, 1), (1, 3, 2), (2, 2, 2), (3, 4, 1)])
def test_lifted_mdp_reduces_to_its_base(seed, state_copies, action_copies):
    rng = np.random.default_rng(seed)
    base = random_mdp(3, 2, rng)
    lifted, projection = lift(base, rng, state_copies, action_copies)
    assert check_reduction(lifted, base, *projection)
    assert projection in set(reductions(lifted, base))
    assert alignable(lifted, base)[0] == "x>=y"


def test_figure2_and_joint_example():
    mx, my, r = figure2()
    assert check_reduction(mx, my, *r) and not check_reduction(mx, my, *r).is_permutation
    assert count_reductions(mx, my) == 9
    pairs = joint_example()
    assert [count_reductions(*p) for p in pairs] == [9, 8]
    assert list(joint_reductions(pairs)) == [r]


# -- violations and bad input ---------------------------------------------------------------------


def test_violations_name_condition_and_witness():
    mx, my, _ = figure2()
    result = check_reduction(mx, my, (0, 1, 1, 2), (0, 0, 1))  # phi(2) = b breaks the dynamics at 4 -red-> 2
    assert not result
    dyn = [v for v in result.violations if v.condition == "dynamics"]
    assert (3, 1) in {(v.state_x, v.action_x) for v in dyn}
    result = check_reduction(mx, my, (0, 0, 1, 2), (0, 0, 0))  # grey -> green: grey is not optimal in M_x
    assert {v.condition for v in result.violations} >= {"optimality", "dynamics"}
    assert any(v.condition == "optimality" and v.action_x == 2 and v.action_y == 0 for v in result.violations)
    result = check_reduction(mx, my, (0, 0, 0, 0), (1, 1, 1))
    surj = [v for v in result.violations if v.condition == "surjectivity"]
    assert {v.state_y for v in surj} >= {1, 2} and 0 in {v.action_y for v in surj}


@pytest.mark.parametrize(
    ("phi", "psi", "message"),
    [
        ((0, 0, 1), (0, 0, 1), "phi: has 3 entries"),
        ((0, 0, 1, 5), (0, 0, 1), r"phi\[3\]: 5 is out of range"),
        ((0, 0, 1, 2), (0, 0), "psi: has 2 entries"),
        ((0, 0, 1, 2), (0, 0, 2), r"psi\[2\]: 2 is out of range"),
        ((0, 0, 1.0, 2), (0, 0, 1), r"phi\[2\]"),
    ],
)
def test_bad_maps_get_clear_errors(phi, psi, message):
    mx, my, _ = figure2()
    with pytest.raises(InvalidReduction, match=message):
        check_reduction(mx, my, phi, psi)


def test_joint_reductions_reject_mismatched_sizes():
    mx, my, _ = figure2()
    with pytest.raises(ValueError, match=r"pairs\[1\]"):
        list(joint_reductions([(mx, my), (my, my)]))


# -- Theorem 1: adapted policies ------------------------------------------------------------------


def optimal_greedy(m):
    v = optimal_values(m)
    return tuple(
        next(a for a in range(m.n_actions) if m.rewards[s][a] + m.gamma * v[m.transitions[s][a]] == v[s])
        for s in range(m.n_states)
    )


def objective(m, det):
    return sum(p * v for p, v in zip(m.initial, policy_values(m, det)))


@pytest.mark.parametrize("seed", range(6))
def test_adapted_policy_is_optimal_on_lifted_mdps(seed):
    rng = np.random.default_rng(seed)
    base = random_mdp(4, 2, rng, reward_levels=3)
    lifted, projection = lift(base, rng, 3, 2)
    g = action_section(projection, base.n_actions)
    pi_x = adapt_policy(projection, g, optimal_greedy(base), lifted.n_states, lifted.n_actions)
    det = tuple(row.index(1) for row in pi_x)  # deterministic in, deterministic out
    assert objective(lifted, det) == sum(p * v for p, v in zip(lifted.initial, optimal_values(lifted)))


def test_adapt_policy_mixes_stochastic_rows_and_validates():
    mx, my, r = figure2()
    pi_y = ((Fraction(1, 3), Fraction(2, 3)),) * 3
    pi_x = adapt_policy(r, (1, 2), pi_y)
    assert pi_x[0] == (0, Fraction(1, 3), Fraction(2, 3))
    with pytest.raises(InvalidReduction, match=r"g\[0\]"):
        adapt_policy(r, (5, 2), pi_y)
    with pytest.raises(InvalidReduction, match=r"pi_y\[0\]"):
        adapt_policy(r, (1, 2), ((Fraction(1, 2), Fraction(1, 3)),) * 3)


@pytest.mark.parametrize("seed", range(4))
def test_adapted_stochastic_policy_is_optimal(seed):
    rng = np.random.default_rng(seed)
    base = random_mdp(4, 3, rng, reward_levels=2)
    lifted, projection = lift(base, rng, 2, 2)
    opt = optimal_actions(base)
    pi_y = tuple(tuple(Fraction(int(o), int(row.sum())) for o in row) for row in opt)  # uniform over optimal actions
    pi_x = adapt_policy(projection, action_section(projection, base.n_actions), pi_y)
    assert is_optimal_policy(base, pi_y) and is_optimal_policy(lifted, pi_x)


def test_search_over_more_actions_than_the_recursion_limit():
    """The search for psi goes one level per action of M_x on an explicit stack, not Python's: an MDP with more
    actions than the recursion limit (the limit lowered here, so the MDP stays small) is searched, not a
    RecursionError (``alignability reductions X X`` on a one-state MDP with 10**6 actions gave one)."""
    import inspect
    import sys

    n = 150
    mdp = FiniteMDP.from_dict({"transitions": [[0] * n], "rewards": [[0] * n], "initial": [1], "gamma": "1/2"})
    limit = sys.getrecursionlimit()
    try:
        sys.setrecursionlimit(len(inspect.stack()) + 100)
        found = list(itertools.islice(reductions(mdp, mdp), 2))
    finally:
        sys.setrecursionlimit(limit)
    assert len(found) == 2
