"""The public hypothesis strategies build what they promise (and not vacuously)."""

from collections import Counter

from cases import require_cases
from hypothesis import given, settings

from alignability import check_reduction, is_covering
from alignability.alignments import optimally_reachable, state_distribution
from alignability.chains import policy_chain, recurrent_classes
from alignability.predicates import covering_policy
from alignability.strategies import (
    alignable_pairs,
    covering_policies,
    goal_mdps,
    lifts,
    mdps,
    optimal_on_reachable_policies,
    relabellings,
    theorem2_converse_cases,
)
from alignability.theorem_cases import supported_on_optimal

N = 40


def test_relabellings_are_permutations():
    @settings(max_examples=N, derandomize=True)
    @given(relabellings())
    def prop(pair):
        assert check_reduction(pair.mx, pair.my, *pair.reduction)
        assert sorted(pair.reduction.phi) == list(range(pair.my.n_states))

    prop()


def test_lifts_are_reductions_that_merge_states():
    seen = Counter()

    @settings(max_examples=N, derandomize=True)
    @given(lifts())
    def prop(pair):
        check = check_reduction(pair.mx, pair.my, *pair.reduction)
        assert check, check.violations
        seen["merging"] += len(set(pair.reduction.phi)) < pair.mx.n_states
        seen["all"] += 1

    prop()
    require_cases(seen, {"merging": 0.25 * seen["all"]})


def test_alignable_pairs_draw_both_kinds():
    seen = Counter()

    @settings(max_examples=N, derandomize=True)
    @given(alignable_pairs(mdps(max_states=3)))
    def prop(pair):
        assert check_reduction(pair.mx, pair.my, *pair.reduction)
        seen[pair.mx.n_states == pair.my.n_states] += 1

    prop()
    require_cases(seen, {True: 1, False: 1})


def test_goal_mdps_have_one_optimal_terminal_class():
    @settings(max_examples=N, derandomize=True)
    @given(goal_mdps())
    def prop(m):
        pi = covering_policy(m)
        reach = optimally_reachable(m)
        classes = [c for c in recurrent_classes(policy_chain(m, pi)) if c <= reach]
        assert len(classes) == 1

    prop()


def test_goal_mdps_started_on_the_cycle_make_R_recurrent():
    @settings(max_examples=N, derandomize=True)
    @given(goal_mdps(start_on_cycle=True, extra_states=1))
    def prop(m):
        mu = state_distribution(m, covering_policy(m))
        assert all(mu[s] for s in optimally_reachable(m))
        assert len(optimally_reachable(m)) < m.n_states  # a dummy state

    prop()


def test_policy_strategies():
    @settings(max_examples=N, derandomize=True)
    @given(mdps().flatmap(lambda m: covering_policies(m).map(lambda p: (m, p))))
    def covering(case):
        assert is_covering(*case)

    @settings(max_examples=N, derandomize=True)
    @given(mdps().flatmap(lambda m: optimal_on_reachable_policies(m).map(lambda p: (m, p))))
    def optimal_on_reachable(case):
        m, pi = case
        assert supported_on_optimal(m, pi, optimally_reachable(m))

    covering()
    optimal_on_reachable()


def test_converse_cases_change_f_off_the_support():
    seen = Counter()

    @settings(max_examples=N, derandomize=True)
    @given(theorem2_converse_cases())
    def prop(case):
        seen["changed"] += case.f != case.reduction.phi
        seen["all"] += 1

    prop()
    require_cases(seen, {"changed": 1})
