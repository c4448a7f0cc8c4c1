"""Theorems 1-2 as exact statements: the objects, the constructions, the checkers and their properties."""

from collections import Counter
from fractions import Fraction
from itertools import product

import pytest
from cases import require_cases
from hypothesis import event, given, settings
from hypothesis import strategies as st

from alignability import FiniteMDP, check_reduction, is_optimal_policy, triple_distribution
from alignability.alignments import (
    alignment_from_reduction,
    codomain_distribution,
    composite_policy,
    objectives,
    policy_support,
    reduction_from_alignment,
    state_distribution,
)
from alignability.generators import figure2
from alignability.predicates import covering_policy
from alignability.strategies import mdps, policies, theorem1_cases, theorem2_converse_cases, theorem2_forward_cases
from alignability.theorem_cases import plays_optimally, reduction_equations, satisfies_assumption1
from alignability.theorems import STATEMENTS, check_theorem1, check_theorem2_converse, check_theorem2_forward, variants

F = Fraction


def test_composite_policy_sums_expert_actions_sent_to_the_same_self_action():
    pi_y = ((F(1, 3), F(2, 3)), (F(1), F(0)))
    assert composite_policy((1, 0, 0), (0, 0), pi_y, 2) == ((1, 0), (1, 0), (1, 0))
    assert composite_policy((1, 0), (1, 0), pi_y, 3) == ((0, 1, 0), (F(2, 3), F(1, 3), 0))


def test_codomain_distribution_records_the_sampled_expert_action():
    # M_x: one state, one action (a self-loop); g sends both expert actions to it
    mx = FiniteMDP([[0]], [[0]], [1], "1/2")
    my = FiniteMDP([[0, 0]], [[0, 0]], [1], "1/2")
    pi_y = ((F(1, 4), F(3, 4)),)
    assert codomain_distribution(mx, my, (0,), (0, 0), pi_y) == {(0, 0, 0): F(1, 4), (0, 1, 0): F(3, 4)}


def test_cesaro_limits_of_a_periodic_chain():
    # a 2-cycle: Pr(s_t) oscillates, the Cesaro limit is (1/2, 1/2)
    m = FiniteMDP([[1], [0]], [[0], [0]], [1, 0], "1/2")
    assert state_distribution(m, [0, 0]) == (F(1, 2), F(1, 2))


@settings(max_examples=40, derandomize=True)
@given(st.data())
def test_sigma_xy_is_the_pushforward_of_sigma_xx_for_injective_g(data):
    """Lemma 4 of the paper, through an independent code path (the chains module's triple distribution)."""
    mx = data.draw(mdps(max_states=4, max_actions=3))
    my = data.draw(mdps(max_states=3, max_actions=mx.n_actions))
    f = tuple(data.draw(st.integers(0, my.n_states - 1)) for _ in range(mx.n_states))
    g = tuple(data.draw(st.permutations(range(mx.n_actions)))[: my.n_actions])
    pi_y = data.draw(policies(my))
    inverse = {a: b for b, a in enumerate(g)}
    pushed: dict = {}
    for (s, a, t), p in triple_distribution(mx, composite_policy(f, g, pi_y, mx.n_actions)).items():
        key = (f[s], inverse[a], f[t])
        pushed[key] = pushed.get(key, 0) + p
    assert codomain_distribution(mx, my, f, g, pi_y) == pushed


@settings(max_examples=60, derandomize=True)
@given(st.data())
def test_fast_paths_agree_with_the_reference_functions(data):
    """The sweeps' cached characterisations equal is_optimal_policy and check_reduction."""
    mx = data.draw(mdps(max_states=3, max_actions=2))
    my = data.draw(mdps(max_states=3, max_actions=2))
    pi = data.draw(policies(mx))
    assert plays_optimally(mx, policy_support(pi)) == is_optimal_policy(mx, pi)
    phi = tuple(data.draw(st.integers(0, my.n_states - 1)) for _ in range(mx.n_states))
    psi = tuple(data.draw(st.integers(0, my.n_actions - 1)) for _ in range(mx.n_actions))
    check = check_reduction(mx, my, phi, psi)
    failed = {v.condition for v in check.violations}
    assert reduction_equations(mx, my, phi, psi) == tuple(
        c not in failed for c in ("optimality", "surjectivity", "dynamics")
    )


def test_figure2_certificates():
    mx, my, reduction = figure2()
    t1 = check_theorem1(mx, my, reduction, alignment_from_reduction(mx, my, reduction)[1], covering_policy(my))
    forward = check_theorem2_forward(mx, my, reduction)
    f, g, pi_y = alignment_from_reduction(mx, my, reduction)
    converse = check_theorem2_converse(mx, my, f, g, pi_y)
    for check in (t1, forward):
        assert check.verdict("weakened") == "certificate", check.report()
        assert check.verdict("paper") == "vacuous"  # Assumption 1 admits no MDP
    assert forward.values["sigma_xy"] == forward.values["sigma_yy"]
    if converse.hypotheses["g_injective"]:
        assert converse.verdict("weakened") in ("certificate", "vacuous")


def test_objectives_on_a_relabelled_copy():
    my = FiniteMDP([[1, 0], [0, 1]], [[1, 0], [1, 0]], [1, 0], "1/2")  # a 2-cycle on action 0
    mx = FiniteMDP([[0, 1], [1, 0]], [[0, 1], [0, 1]], [0, 1], "1/2")  # the same, states and actions swapped
    result = objectives(mx, my, (1, 0), (1, 0), covering_policy(my))
    assert result.optimal and result.matched
    assert result.sigma_yy == {(0, 0, 1): F(1, 2), (1, 0, 0): F(1, 2)}
    assert objectives(mx, my, (0, 1), (1, 0), covering_policy(my)).matched  # the rotation of the cycle
    collapsed = objectives(mx, my, (0, 0), (1, 0), covering_policy(my))
    assert collapsed.optimal and collapsed.sigma_xy == {(0, 0, 0): 1} and not collapsed.matched


def test_converse_construction_uses_dummies_off_the_support():
    # M_y: state 0 loops (reward 1, action 0), state 1 is a dummy; action 1 is a dummy action
    my = FiniteMDP([[0, 1], [0, 1]], [[1, 0], [0, 0]], [1, 0], "1/2")
    # M_x: states 0 (loop, recurrent) and 1 (never reached); f sends the unreachable state anywhere
    mx = FiniteMDP([[0, 1], [1, 1]], [[1, 0], [0, 0]], [1, 0], "1/2")
    pi_y = covering_policy(my)
    assert reduction_from_alignment(mx, my, (0, 0), (0, 1), pi_y) == ((0, 1), (0, 1))
    check = check_theorem2_converse(mx, my, (0, 0), (0, 1), pi_y)
    assert check.verdict("weakened") == "certificate"
    # the paper's conclusion "phi = f everywhere" fails: (f, psi) is never a reduction here
    assert check.verdict("paper-conclusion") == "counterexample"
    with pytest.raises(ValueError, match="injective"):
        reduction_from_alignment(mx, my, (0, 0), (0, 0), pi_y)


def test_bad_input_names_the_field():
    mx, my, reduction = figure2()
    with pytest.raises(ValueError, match=r"^f: has 1 entries"):
        codomain_distribution(mx, my, (0,), (0,) * my.n_actions, covering_policy(my))
    with pytest.raises(ValueError, match=r"^g\[0\]: 99 is out of range"):
        objectives(mx, my, reduction.phi, (99,) * my.n_actions, covering_policy(my))
    with pytest.raises(ValueError, match=r"^reduction.psi"):
        check_theorem1(mx, my, (reduction.phi, (0,)), (0,) * my.n_actions, covering_policy(my))
    with pytest.raises(ValueError, match="psi_rule"):
        reduction_from_alignment(mx, my, reduction.phi, (0,) * my.n_actions, covering_policy(my), "other")


def test_paper_unichain_mdps_never_have_a_dummy_state():
    """The core of the Assumption 1 argument on the only candidates: one-state MDPs."""
    for rewards in product((0, 1), repeat=2):
        m = FiniteMDP([[0, 0]], [list(rewards)], [1], "1/2")
        assert not satisfies_assumption1(m)


# -- the weakened statements, property-based (the cases are built to meet the hypotheses) ----------
N = 40


def _run(strategy, check, theorem):
    """Run ``check`` on ``N`` generated cases; return the verdict counts and merging-state counts."""
    seen: Counter = Counter()

    @settings(max_examples=N, derandomize=True)
    @given(strategy)
    def prop(case):
        result = check(case)
        verdict = result.verdict("weakened")
        event(verdict)
        seen[verdict] += 1
        seen["paper " + result.verdict("paper")] += 1
        phi = case.reduction.phi
        seen["merging"] += verdict == "certificate" and len(set(phi)) < len(phi)
        assert verdict != "counterexample", result.report("weakened")
        for name in variants(theorem):
            seen[f"[{name}] {result.verdict(name)}"] += 1

    prop()
    total = seen["certificate"] + seen["vacuous"]
    assert total >= N
    require_cases(seen, {"certificate": 0.45 * total})  # the hypotheses held: the test is not vacuous
    require_cases(seen, {"merging": 0.2 * total})  # and in many cases the reduction merges states
    assert seen["paper vacuous"] == total  # the paper's statement never applies
    return seen


def test_theorem1_weakened_holds():
    _run(theorem1_cases(), lambda c: check_theorem1(c.mx, c.my, c.reduction, c.g, c.pi_y), "theorem1")


def test_theorem2_forward_weakened_holds():
    _run(
        theorem2_forward_cases(),
        lambda c: check_theorem2_forward(c.mx, c.my, c.reduction, c.pi_y),
        "theorem2-forward",
    )


def test_theorem2_converse_weakened_holds():
    seen = _run(
        theorem2_converse_cases(),
        lambda c: check_theorem2_converse(c.mx, c.my, c.f, c.g, c.pi_y),
        "theorem2-converse",
    )
    # the paper's literal conclusion (phi = f everywhere) fails in some generated cases
    require_cases(seen, {"[paper-conclusion] counterexample": 1})


def test_every_statement_names_computed_facts():
    mx, my, reduction = figure2()
    f, g, pi_y = alignment_from_reduction(mx, my, reduction)
    checks = {
        "theorem1": check_theorem1(mx, my, reduction, g, pi_y),
        "theorem2-forward": check_theorem2_forward(mx, my, reduction),
        "theorem2-converse": check_theorem2_converse(mx, my, f, g, pi_y),
    }
    for theorem, variant_map in STATEMENTS.items():
        for name in variants(theorem):
            report = checks[theorem].report(name)
            assert report["verdict"] in ("certificate", "counterexample", "vacuous")
        assert set(variant_map) >= {"paper", "weakened"}
