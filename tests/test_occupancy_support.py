"""alignability.occupancy_support: the objectives see a state map only on the states its policy reaches.

The self side is exhaustive over alignability.small_mdps.small_mdps(2, 2) (81 MDPs, one per optimality
structure, point-mass starts): every self MDP, every state map f, every injective action map g, and every expert
policy of alignability.sweep._policies (deterministic, uniform, covering) of every expert MDP. What the objectives
read of the expert MDP is its size and pi_y, so it runs once per expert size and policy. The 1 : 2-weighted
covering policies of alignability.sweep._covering_policies are left out to keep it fast; with them, and with every
expert on the reduction side, the same checks held (16 s of CPU). The reduction side, which needs the expert MDP,
runs on every self MDP against every fifth expert (EXPERTS), with the covering expert policy.
"""

from collections import defaultdict
from fractions import Fraction
from functools import cache
from itertools import product

import pytest

from alignability import FiniteMDP, covering_policy
from alignability.alignments import sigma_xy
from alignability.occupancy_support import discounted_sigma_xy, reached_states, visibility, visible_states
from alignability.small_mdps import small_mdps
from alignability.sweep import _policies
from alignability.theorem_cases import theorem2_converse_case

MDPS = small_mdps(2, 2)
EXPERTS = MDPS[::5]  # the reduction side's experts: a fifth of them keeps the test fast


def _injective(mx: FiniteMDP, my: FiniteMDP) -> list[tuple[int, ...]]:
    return [g for g in product(range(mx.n_actions), repeat=my.n_actions) if len(set(g)) == len(g)]


def _state_maps(mx: FiniteMDP, my: FiniteMDP) -> list[tuple[int, ...]]:
    return list(product(range(my.n_states), repeat=mx.n_states))


def _changed(f: tuple[int, ...], f2: tuple[int, ...]) -> set[int]:
    return {s for s, (a, b) in enumerate(zip(f, f2)) if a != b}


@cache
def _self_side() -> dict[str, int]:
    """Every self MDP, f, injective g and expert policy: each key of ``visibility`` determines its objective,
    and changing ``f`` off ``R`` changes nothing. Returns the counts that show the checks were not vacuous."""
    experts: dict[tuple[int, int], tuple[FiniteMDP, set]] = {}
    for my in MDPS:
        _, policies = experts.setdefault((my.n_states, my.n_actions), (my, set()))
        policies.update(_policies(my))
    counts: dict[str, int] = defaultdict(int)
    for mx, (my, policies) in product(MDPS, experts.values()):
        maps = _state_maps(mx, my)
        for g, pi_y in product(_injective(mx, my), sorted(policies)):
            seen = {f: visibility(mx, my, f, g, pi_y) for f in maps}
            values = {
                f: (
                    theorem2_converse_case(mx, my, f, g, pi_y).objective1,
                    frozenset(sigma_xy(mx, f, g, pi_y).items()),
                    frozenset(discounted_sigma_xy(mx, my, f, g, pi_y).items()),
                )
                for f in maps
            }
            for key, column in (("objective1", 0), ("cesaro", 1), ("discounted", 2)):
                groups = defaultdict(set)
                for f in maps:
                    groups[getattr(seen[f], key)].add(values[f][column])
                assert all(len(v) == 1 for v in groups.values()), (mx, my, g, pi_y, key)
            for f, f2 in product(maps, maps):
                changed = _changed(f, f2)
                counts["pairs"] += bool(changed)
                if changed and changed.isdisjoint(seen[f].reached):  # f changed only where the objectives cannot see
                    assert seen[f2] == seen[f] and values[f2] == values[f], (mx, my, f, f2, g, pi_y)
                    counts["changed off R"] += 1
                elif changed and changed.isdisjoint(seen[f].recurrent) and values[f][1] != values[f2][1]:
                    counts["changed on R - C only, sigma_xy differs"] += 1
                elif len(changed) == 1 and values[f][:2] != values[f2][:2]:
                    counts["one state of R changed, an objective differs"] += 1
    return dict(counts)


@cache
def _pair_side() -> dict[str, int]:
    """Every pair, f, injective g and the covering expert policy: changing ``f`` off ``R`` leaves both
    objectives (objective 2 against this expert's ``sigma_yy``) and can flip whether a reduction has ``phi = f``."""
    counts: dict[str, int] = defaultdict(int)
    reached = {}  # R depends on the expert only through pi_y's rows: computed once per self MDP, f, g and rows
    for (i, mx), my in product(enumerate(MDPS), EXPERTS):
        pi_y = covering_policy(my)
        maps = _state_maps(mx, my)
        for g, f in product(_injective(mx, my), maps):
            if (i, f, g, pi_y) not in reached:
                reached[i, f, g, pi_y] = visible_states(mx, my, f, g, pi_y)
        for g in _injective(mx, my):
            cases = {f: theorem2_converse_case(mx, my, f, g, pi_y) for f in maps}
            for f, f2 in product(maps, maps):
                changed = _changed(f, f2)
                if changed and changed.isdisjoint(reached[i, f, g, pi_y]):
                    a, b = cases[f], cases[f2]
                    assert (a.objective1, a.objective2) == (b.objective1, b.objective2), (mx, my, f, f2, g)
                    met = a.objective1 and a.objective2
                    counts["both objectives met"] += met
                    counts["flips phi = f"] += met and a.reduction_with_phi_equal_f != b.reduction_with_phi_equal_f
    return dict(counts)


def test_objectives_depend_on_f_only_through_the_visible_states():
    counts = _self_side()
    assert counts["pairs"] > 10_000  # the sweep ran over the whole space
    assert counts["changed off R"] > 1_000  # a state really was outside R and f was changed there, often


def test_the_reduction_conditions_see_what_the_objectives_do_not():
    """At maps meeting both objectives, changing ``f`` off ``R`` flips whether some reduction has ``phi = f``
    (and ``psi . g = id``) in many cases: the objectives cannot decide those states, the reduction's conditions do."""
    counts = _pair_side()
    assert counts["both objectives met"] > 500
    assert counts["flips phi = f"] > 100


def test_neither_set_can_be_dropped():
    """``f`` off ``C`` but on ``R`` still moves ``sigma_xy`` (through the actions ``pi_x`` plays there), and
    changing ``f`` at one state of ``R`` can move an objective: neither ``C`` alone nor less than ``R`` would do."""
    counts = _self_side()
    assert counts["changed on R - C only, sigma_xy differs"] > 0
    assert counts["one state of R changed, an objective differs"] > 0


def test_reached_states_is_reachability_under_the_played_actions():
    m = FiniteMDP([[1, 0], [2, 1], [2, 0]], [[0, 0]] * 3, [1, 0, 0], Fraction(1, 2))
    assert reached_states(m, [1, 0, 0]) == {0}
    assert reached_states(m, [0, 1, 0]) == {0, 1}
    assert reached_states(m, [(Fraction(1, 2), Fraction(1, 2)), (1, 0), (1, 0)]) == {0, 1, 2}
    assert visible_states(m, m, [0, 1, 2], [0, 1], [1, 0, 0]) == {0}


def test_bad_maps_name_the_field():
    m = FiniteMDP([[0]], [[0]], [1], Fraction(1, 2))
    with pytest.raises(ValueError, match="f"):
        visibility(m, m, [1], [0], [0])
    with pytest.raises(ValueError, match="g"):
        visible_states(m, m, [0], [3], [0])
