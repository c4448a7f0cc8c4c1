"""The consistent search (:mod:`alignability.consistency`) against the plain search and brute force: the same
reductions, listed in the same order, counted alike; and the pruning it rests on is sound and not vacuous."""

import itertools
from collections import Counter

import numpy as np
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from test_reductions import brute_force, same_size_pairs, task_pairs, tiny_pair

from alignability import consistency
from alignability.consistency import Domains
from alignability.covering import covering_count
from alignability.generators import lift, random_mdp
from alignability.reductions import check_reduction, count_reductions, joint_reductions, reduces_to, reductions
from alignability.search import Problem


def domains_of(problem: Problem, psi: tuple[int, ...], compat) -> Domains | None:
    """The consistent candidates of ``psi``, or None where they show there is no reduction."""
    relation = problem.relation(psi, compat)
    return None if relation is None else problem.domains(relation)


def dead_ends(problem: Problem, listed: list) -> tuple[int, int]:
    """Candidates the plain search starts from (per ``psi``, per state) that no reduction uses, so that trying
    one is a dead end; and how many of them the pruning removes. Checks the pruning's soundness on the way:
    every candidate a reduction uses is kept."""
    used = {(r.psi, s, t) for r in listed for s, t in enumerate(r.phi)}
    dead = removed = 0
    for psi, compat in problem.psi_maps():
        domains = domains_of(problem, psi, compat)
        for s in range(problem.nx):
            kept = set() if domains is None else domains.sets[s]
            for t in compat.pool(s):
                assert (psi, s, t) not in used or t in kept, "the pruning removed a candidate a reduction uses"
                dead += (psi, s, t) not in used
                removed += (psi, s, t) not in used and t not in kept
    return dead, removed


def same_as_plain(pairs, bijective: bool) -> list:
    """The consistent search lists what the plain one lists, in the same order, and counts it alike."""
    fast, slow = Problem(pairs, bijective), Problem(pairs, bijective, pruning=False)
    listed = list(fast.solutions())
    assert listed == list(slow.solutions())
    assert fast.count() == slow.count() == len(listed)
    return listed


def test_consistent_search_lists_the_plain_searchs_reductions_in_its_order():
    stats = Counter()

    @settings(max_examples=150, derandomize=True)
    @given(tiny_pair(max_x=5, max_y=3, max_a=2))
    def check(pair):
        listed = same_as_plain([pair], bijective=False)
        assert set(listed) == brute_force([pair])
        dead, removed = dead_ends(Problem([pair], False), listed)
        stats["some"] += bool(listed)
        stats["some, with dead ends"] += bool(listed) and dead > 0
        stats["some, dead ends pruned"] += bool(listed) and removed > 0
        stats["some, dead ends left to the search"] += bool(listed) and dead > removed

    check()
    require_cases(
        stats,
        {
            "some": 35,
            "some, with dead ends": 17,
            "some, dead ends pruned": 6,
            "some, dead ends left to the search": 11,
        },
    )


def test_consistent_search_on_permutations():
    """Where eq. 1 is an inequality (|O_x| != |O_y|) the consistent search runs, injective; where it is an
    equality the refined signatures do, and both agree with the plain search and brute force."""
    stats = Counter()

    @settings(max_examples=80, derandomize=True)
    @given(same_size_pairs())
    def check(pair):
        listed = same_as_plain([pair], bijective=True)
        assert set(listed) == brute_force([pair], bijective=True)
        consistent = Problem([pair], True).consistent
        stats["consistent"] += consistent
        stats["consistent, some"] += consistent and bool(listed)

    check()
    require_cases(stats, {"consistent": 15, "consistent, some": 3})


def test_consistent_search_on_joint_reductions():
    stats = Counter()

    @settings(max_examples=100, derandomize=True)
    @given(task_pairs())
    def check(pairs):
        listed = same_as_plain(pairs, bijective=False)
        assert set(listed) == set.intersection(*(brute_force([p]) for p in pairs))
        stats["some"] += bool(listed)

    check()
    require_cases(stats, {"some": 46})


@pytest.mark.parametrize(
    ("n", "actions", "state_copies", "action_copies"),
    [(3, 3, 3, 1), (4, 3, 2, 2), (8, 3, 2, 1), (5, 4, 10, 1), (10, 4, 10, 1), (20, 4, 4, 1), (10, 3, 5, 2)],
)
@pytest.mark.parametrize("seed", range(3))
def test_lifted_mdps_against_the_plain_search(n, actions, state_copies, action_copies, seed):
    """Lifts of random MDPs (up to 1,776 reductions, and dead ends): the same list, order and count as the plain
    search."""
    rng = np.random.default_rng(seed)
    base = random_mdp(n, actions, rng, reward_levels=3)
    lifted, projection = lift(base, rng, state_copies, action_copies)
    listed = same_as_plain([(lifted, base)], bijective=False)
    assert projection in listed


@pytest.mark.parametrize("seed", range(3))
def test_the_quotients_give_the_search_without_them(monkeypatch, seed):
    """The forward fixed point on the quotients (each side's bisimulation refined by the signatures, revised in place)
    against the one on every pair of states: the same candidates for every ``psi``, so the same reductions in the
    same order and the same count. The lifts collapse to their base (states bisimilar up to the copies)."""
    rng = np.random.default_rng(seed)
    base = random_mdp(12, 3, rng, reward_levels=3)
    lifted, projection = lift(base, rng, 5, 1)

    def candidates(quotient_from: int) -> tuple[list, list, int, int]:
        monkeypatch.setattr(consistency, "QUOTIENT_FROM", quotient_from)
        problem = Problem([(lifted, base)], bijective=False)
        relations = [problem.relation(psi, compat) for psi, compat in problem.psi_maps()]
        lists = [None if r is None else r.lists() for r in relations]
        return lists, list(problem.solutions()), problem.count(), max(len(set(r.x_class)) for r in relations if r)

    quotients, every_pair = candidates(0), candidates(10**9)
    assert quotients[:3] == every_pair[:3] and projection in quotients[1]
    assert quotients[3] < lifted.n_states == every_pair[3]  # the hypothesis: the quotient is smaller


def test_masks_over_63_bits():
    """Joint reductions of 22 copies of one pair of 3-action MDPs (66 eq. 1 mask bits, kept as Python ints): the
    reductions of the pair."""
    rng = np.random.default_rng(4)
    base = random_mdp(4, 3, rng, reward_levels=2)
    lifted, _ = lift(base, rng, 3, 1)
    listed = list(reductions(lifted, base))
    assert listed and list(joint_reductions([(lifted, base)] * 22)) == listed


def test_counting_multiplies_independent_parts():
    """Lifts (4 copies of each of 8 states) whose states with several candidates split into independent parts,
    the count being the product of the parts' counts: it equals the number listed (15 to 961 here)."""
    for seed in (0, 1, 6, 7, 11, 12, 15):
        rng = np.random.default_rng(seed)
        base = random_mdp(8, 3, rng, reward_levels=3)
        lifted, _ = lift(base, rng, 4, 1)
        problem = Problem([(lifted, base)], bijective=False)
        parts = [len(problem._parts(d)) for psi, c in problem.psi_maps() if (d := domains_of(problem, psi, c))]
        assert parts and min(parts) >= 2, parts  # the hypothesis: the count is a product here
        assert problem.count() == sum(1 for _ in reductions(lifted, base))


def test_a_lift_the_plain_search_is_stuck_on():
    """400 -> 40 states (10 copies of each state): the plain search does not find a first reduction in minutes,
    the consistent one lists the first ones, all reductions, and counts them (as inclusion-exclusion per block)."""
    rng = np.random.default_rng(9)
    base = random_mdp(40, 4, rng, reward_levels=3)
    lifted, _ = lift(base, rng, 10, 1)
    first = list(itertools.islice(reductions(lifted, base), 50))
    assert first[0] == reduces_to(lifted, base) and len(set(first)) == 50
    assert all(check_reduction(lifted, base, *r) for r in first)
    assert count_reductions(lifted, base) == 378_754_380_714_165_984


def test_covering_count_matches_enumeration():
    @settings(max_examples=300, derandomize=True)
    @given(
        st.integers(1, 5).flatmap(
            lambda v: st.tuples(
                st.lists(st.lists(st.integers(0, v - 1), unique=True).map(sorted), max_size=5),
                st.sets(st.integers(0, v - 1)),
            )
        )
    )
    def check(case):
        domains, cover = case
        expected = sum(1 for pick in itertools.product(*domains) if cover <= set(pick))
        assert covering_count(domains, cover) == expected

    check()


def test_the_search_shows_its_progress_on_a_terminal(monkeypatch):
    """The psi search over many actions shows its count and depth on a terminal (a fake one, with no delay)."""
    import io
    import sys

    from alignability import FiniteMDP, progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(progress, "DELAY", 0)
    monkeypatch.setattr(sys, "stderr", Terminal())
    m = FiniteMDP([[0] * 4], [[0] * 4], [1], "1/2")
    assert count_reductions(m, m) == 24  # every permutation of the 4 actions
    assert "searching psi over 4 actions" in sys.stderr.getvalue() and "depth=" in sys.stderr.getvalue()
