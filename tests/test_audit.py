"""The audit: the enumeration of classes, the case tables against the exact checks, the sweep, its certificates,
the Assumption 1 census, the stored counterexamples, and the command line."""

import json
from fractions import Fraction
from importlib import resources
from itertools import permutations, product

import numpy as np
import pytest

from alignability import FiniteMDP
from alignability.alignments import (
    long_run_classes,
    long_run_distribution,
    policy_support,
    sigma_matches,
    sigma_xy,
    sigma_yy,
)
from alignability.assumption1_census import assumption1_census
from alignability.audit import load_counterexamples, recheck, run_audit
from alignability.case_tables import all_maps, equations, policy_graph, tables
from alignability.certificate import UNITS, InvalidState, Range, certify, classes_digest
from alignability.cli import main
from alignability.small_mdps import _structures, canonical_structure, mdps_of_size, small_mdps, structures_from_rewards
from alignability.sweep import _policies, sweep
from alignability.theorem_cases import reduction_equations, theorem2_converse_case
from alignability.theorems import STATEMENTS, variants

CERTIFICATES = resources.files("alignability") / "data" / "certificates"


# -- the classes -----------------------------------------------------------------------------------
def test_enumeration_counts_optimality_classes():
    assert [len(mdps_of_size(n, k)) for n, k in [(1, 1), (1, 2), (2, 1), (1, 3), (3, 1)]] == [1, 2, 4, 3, 15]
    assert len(mdps_of_size(2, 2)) == 74


@pytest.mark.parametrize("rewards, gamma", [((0, 1), Fraction(1, 2)), ((0, 1, 2), Fraction(9, 10))])
def test_every_reward_set_and_discount_gives_the_same_classes(rewards, gamma):
    """The classes built from structures are those of every reward table solved exactly (the long way)."""
    for n, k in [(1, 2), (2, 1), (2, 2), (3, 1)]:
        assert set(structures_from_rewards(n, k, rewards, gamma)) == set(_structures(n, k))


def _isomorphic(a, b) -> bool:
    (ta, oa, sa), (tb, ob, sb) = a, b
    n, k = len(ta), len(ta[0])
    for sp in permutations(range(n)):
        for ap in permutations(range(k)):
            if sp[sa] == sb and all(
                tb[sp[s]][ap[x]] == sp[ta[s][x]] and ob[sp[s]][ap[x]] == oa[s][x] for s in range(n) for x in range(k)
            ):
                return True
    return False


@pytest.mark.parametrize("n, k", [(2, 2), (3, 1)])
def test_canonical_forms_give_the_classes_of_brute_force_isomorphism_tests(n, k):
    raw = [
        (t, o, start)
        for flat in product(range(n), repeat=n * k)
        for t in [tuple(flat[s * k : (s + 1) * k] for s in range(n))]
        for o in product([r for r in product((0, 1), repeat=k) if any(r)], repeat=n)
        for start in range(n)
    ]
    representatives: list = []
    for structure in raw:  # group by pairwise isomorphism tests, no canonical forms
        if not any(_isomorphic(structure, r) for r in representatives):
            representatives.append(structure)
    assert len(representatives) == len(_structures(n, k))
    assert {canonical_structure(*r) for r in representatives} == set(_structures(n, k))


# -- the case tables equal the exact, case-by-case definitions -------------------------------------
def _random_mdp(rng: np.random.Generator, n: int, k: int) -> FiniteMDP:
    start = rng.integers(n)
    rewards = rng.integers(0, 2, (n, k)).tolist()
    return FiniteMDP(rng.integers(0, n, (n, k)).tolist(), rewards, [int(s == start) for s in range(n)], "1/2")


def _sample():
    """Pairs of 2- to 4-state MDPs, with experts whose policies reach several recurrent classes."""
    rng = np.random.default_rng(0)
    small = small_mdps(2, 2)
    selves = [small[i] for i in rng.choice(len(small), 2, replace=False)] + [_random_mdp(rng, 3, 2)]
    branching = FiniteMDP([[1, 2], [1, 1], [2, 2]], [[0, 1], [1, 0], [1, 1]], [1, 0, 0], "1/2")  # 0 -> 1 or 2
    # two steps of branching: absorbed at 2 or 3 with weights 1/4, 3/4 (supports alone cannot tell)
    selves.append(FiniteMDP([[1, 3], [2, 3], [2, 2], [3, 3]], [[0] * 2] * 4, [1, 0, 0, 0], "1/2"))
    experts = [branching] + [_random_mdp(rng, 3, 2) for _ in range(2)] + [small[40]]
    return selves, experts


def test_equations_table_equals_reduction_equations():
    selves, experts = _sample()
    checked = 0
    for my in experts:
        for size in {(m.n_states, m.n_actions) for m in selves}:
            block = [m for m in selves if (m.n_states, m.n_actions) == size]
            phis, psis = all_maps(size[0], my.n_states), all_maps(size[1], my.n_actions)
            table = equations(tables(block), tables([my]), phis[None], psis[None])
            for i, mx in enumerate(block):
                for p, q in product(range(len(phis)), range(len(psis))):
                    exact = reduction_equations(mx, my, tuple(phis[p]), tuple(psis[q]))
                    assert (table["eq1_optimality"][i, p, q], table["eq3_dynamics"][i, p, q]) == exact[::2]
                    assert table["eq2_surjectivity"][i, p, q] == exact[1]
                    checked += all(exact)
    assert checked > 20  # some maps were reductions


def test_policy_graph_equals_the_exact_objectives_and_supports():
    """Objective 1, the long-run support and objective 2 from supports, against Fractions: objective 2 from the
    exact triple distributions, the support from the exact Cesàro limit."""
    selves, experts = _sample()
    seen = {"objective2": 0, "several classes": 0, "decided by sigma": 0}
    for my in experts:
        for pi in _policies(my):
            support = policy_support(pi)
            table = np.zeros((my.n_states, my.n_actions), dtype=bool)
            for s, actions in enumerate(support):
                table[s, list(actions)] = True
            classes = long_run_classes(my, support)
            long_run = np.array([bool(p) for p in long_run_distribution(my, pi)])
            assert list(long_run) == [s in set().union(*classes) for s in range(my.n_states)]
            for size in {(m.n_states, m.n_actions) for m in selves}:
                block = [m for m in selves if (m.n_states, m.n_actions) == size]
                fs = all_maps(size[0], my.n_states)
                for g in product(range(size[1]), repeat=my.n_actions):
                    values = policy_graph(tables(block), tables([my]), fs, g, table, long_run)
                    for i, mx in enumerate(block):
                        for j, f in enumerate(map(tuple, fs.tolist())):
                            case = theorem2_converse_case(mx, my, f, g, pi)
                            assert values["objective1"][i, j] == case.objective1
                            exact = sigma_xy(mx, f, g, pi) == sigma_yy(my, pi)
                            assert sigma_matches(mx, my, f, g, pi) == exact
                            if len(classes) == 1:
                                assert values["objective2"][i, j] == exact
                            else:
                                assert exact <= values["objective2"][i, j]  # necessary only
                                seen["several classes"] += 1
                                seen["decided by sigma"] += values["objective2"][i, j] and not exact
                            seen["objective2"] += exact
                            visited = {s for s, p in enumerate(long_run_distribution(mx, case.objectives.policy)) if p}
                            assert set(np.flatnonzero(values["visited"][i, j])) == visited
    assert seen["objective2"] > 200 and seen["several classes"] > 200 and seen["decided by sigma"] > 0, seen


# -- the sweep and its certificates ----------------------------------------------------------------
def test_sweep_weakened_statements_hold_and_drops_fail():
    mdps = small_mdps(2, 2)[:16]
    tallies = sweep(mdps, mdps)
    for theorem in STATEMENTS:
        assert tallies[theorem]["paper"].met == 0  # vacuous: Assumption 1 never holds
        weak = tallies[theorem]["weakened"]
        assert weak.met > 20 and weak.held == weak.met and weak.nontrivial > 0, (theorem, weak)
        refuted = [name for name, t in tallies[theorem].items() if t.met > t.held]
        assert refuted, theorem
        for name in refuted:
            assert tallies[theorem][name].counterexamples[0]["verdict"] == "counterexample"


def test_the_committed_certificate_of_the_smallest_range_is_reproduced():
    """The 2 x 2 sweep's counts (equal to the pair-by-pair sweep this one replaced) and classes, exactly."""
    committed = json.loads((CERTIFICATES / "self-2x2--expert-2x2.json").read_text())
    assert certify(Range()) == committed
    weak = committed["statements"]["theorem1"]["weakened"]
    assert (weak["cases"], weak["met"], weak["held"], weak["nontrivial"]) == (1954057, 18719, 18719, 8754)


def test_the_committed_certificates_are_of_todays_classes_and_hold_the_weakened_statements():
    """Every committed certificate names the classes the enumeration gives today (count and digest), its counts
    are consistent, and no weakened statement has a counterexample."""
    files = sorted(p.name for p in CERTIFICATES.iterdir() if p.name.endswith(".json"))
    assert files == ["self-2x2--expert-2x2.json", "self-2x2--expert-3x2.json", "self-3x2--expert-2x2.json"]
    for name in files:
        cert = json.loads((CERTIFICATES / name).read_text())
        sweep_range = Range(tuple(cert["range"]["self"]), tuple(cert["range"]["expert"]))
        assert f"{sweep_range.name}.json" == name
        selves, experts = sweep_range.mdps()
        assert (cert["self_classes"], cert["expert_classes"]) == (len(selves), len(experts))
        assert cert["classes_digest"] == classes_digest(selves + experts)
        for theorem, by_variant in cert["statements"].items():
            assert by_variant["weakened"]["met"] > 0 and by_variant["weakened"]["counterexamples"] == 0, theorem
            for row in by_variant.values():
                assert row["cases"] >= row["met"] >= row["held"] and row["counterexamples"] == row["met"] - row["held"]


def test_a_killed_sweep_resumes_to_the_same_certificate(tmp_path):
    small = Range((2, 2), (2, 1))
    whole = certify(small)
    state = tmp_path / "state"
    assert certify(small, state=state) == whole
    lines = (state / UNITS).read_bytes().split(b"\n")
    assert len(lines) == 6  # one unit per expert class (5), and the final newline
    (state / UNITS).write_bytes(b"\n".join(lines[:2]) + b"\n" + lines[2][:17])  # killed mid-write
    assert certify(small, jobs=2, state=state) == whole
    assert len((state / UNITS).read_bytes().split(b"\n")) == 6


def test_a_state_folder_of_another_sweep_is_refused(tmp_path, capsys):
    state = tmp_path / "state"
    certify(Range((1, 1), (1, 2)), state=state)
    with pytest.raises(InvalidState, match="another sweep"):
        certify(Range((1, 2), (1, 2)), state=state)
    (state / UNITS).write_text('{"expert": 0, "tallies": {}}\n{"expert": 1}\n')
    with pytest.raises(InvalidState, match="line 1: tallies must name"):
        certify(Range((1, 1), (1, 2)), state=state)
    (state / UNITS).write_text("not json\n")  # only a last line without its newline may be cut off
    with pytest.raises(InvalidState, match="line 1: not JSON"):
        certify(Range((1, 1), (1, 2)), state=state)
    link = tmp_path / "link"
    link.symlink_to(state)
    assert main(["audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--state", str(link)]) == 2
    assert capsys.readouterr().err.startswith(f"alignability: error: --state {link}: not a folder")
    missing = tmp_path / "no such folder" / "cert.json"
    assert (
        main(
            ["audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--certificate", str(missing)]
        )
        == 2
    )
    assert (
        capsys.readouterr().err == f"alignability: error: --certificate {missing}: name a file in an existing folder\n"
    )


# -- the census, the stored counterexamples, the command line --------------------------------------
def test_assumption1_admits_no_mdp():
    census = assumption1_census(3, 2)
    assert census["transition_structures"] == 1 + 1 + 4 + 16 + 27 + 729
    # only single cycles through all states with one successor per state keep every policy irreducible
    assert census["every_policy_irreducible"] == census["of_which_single_successor_cycle"] == 8
    assert census["mdps_tested"] > 0 and census["satisfying"] == []


def test_every_dropped_hypothesis_has_a_stored_minimal_counterexample():
    fixtures = load_counterexamples()
    expected = {
        (theorem, name) for theorem in STATEMENTS for name in variants(theorem) if name not in ("paper", "weakened")
    }
    assert {(f["theorem"], f["variant"]) for f in fixtures} == expected
    for fixture in fixtures:
        result = recheck(fixture)
        assert result["refutes"], (fixture["name"], result)
        assert result["hypotheses"] == fixture["hypotheses"] and result["conclusions"] == fixture["conclusions"]


def test_run_audit_data_and_cli(capsys, tmp_path):
    data = run_audit(Range((1, 2), (1, 2)), census_states=2, census_actions=2)
    assert data["certificate"]["self_classes"] == 3 and data["certificate"]["pairs"] == 9
    assert all(f["refutes"] for f in data["fixtures"])
    assert set(data["certificate"]["statements"]) == set(STATEMENTS)
    cert = tmp_path / "cert.json"
    argv = ["audit", "--max-states", "1", "--max-actions", "2", "--expert-max-states", "2", "--census-states", "2"]
    assert main([*argv, "--json", "--certificate", str(cert)]) == 0
    parsed = json.loads(capsys.readouterr().out)
    assert parsed["certificate"]["pairs"] == 3 * 81 and parsed["certificate"] == json.loads(cert.read_text())
    assert parsed["certificate"]["range"] == {"self": [1, 2], "expert": [2, 2]}
    assert main(["audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1"]) == 0
    text = capsys.readouterr().out
    assert "Assumption 1" in text and "theorem2-converse" in text and "still refutes" in text
    assert "[without objective2]" in text
