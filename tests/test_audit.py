"""The audit: exhaustive enumeration, the Assumption 1 census, the sweep, stored counterexamples, CLI."""

import json

from alignability.assumption1_census import assumption1_census
from alignability.audit import load_counterexamples, recheck, run_audit, sweep
from alignability.cli import main
from alignability.small_mdps import mdps_of_size, small_mdps
from alignability.theorems import STATEMENTS, variants


def test_enumeration_counts_optimality_classes():
    assert [len(mdps_of_size(n, k)) for n, k in [(1, 1), (1, 2), (2, 1), (1, 3)]] == [1, 2, 4, 3]
    assert len(mdps_of_size(2, 2)) == 74


def test_assumption1_admits_no_mdp():
    census = assumption1_census(3, 2)
    assert census["transition_structures"] == 1 + 1 + 4 + 16 + 27 + 729
    # only single cycles through all states with one successor per state keep every policy irreducible
    assert census["every_policy_irreducible"] == census["of_which_single_successor_cycle"] == 8
    assert census["mdps_tested"] > 0 and census["satisfying"] == []


def test_sweep_weakened_statements_hold_and_drops_fail():
    mdps = small_mdps(2, 2)[:16]
    pairs = [(mx, my) for mx in mdps for my in mdps]
    for theorem in STATEMENTS:
        tallies = sweep(theorem, pairs, keep=1)
        assert tallies["paper"].met == 0  # vacuous: Assumption 1 never holds
        weak = tallies["weakened"]
        assert weak.met > 20 and weak.held == weak.met and weak.nontrivial > 0, (theorem, weak)
        refuted = [name for name, t in tallies.items() if t.met > t.held]
        assert refuted, theorem
        for name in refuted:
            assert tallies[name].counterexamples[0].verdict(name) == "counterexample"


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


def test_run_audit_data_and_cli(capsys):
    data = run_audit(1, 2, census_states=2, census_actions=2)
    assert data["mdps"] == 3 and data["pairs"] == 9
    assert all(f["refutes"] for f in data["fixtures"])
    assert {row["theorem"] for row in data["theorems"]} == set(STATEMENTS)
    assert main(["audit", "--max-states", "1", "--max-actions", "2", "--census-states", "2", "--json"]) == 0
    parsed = json.loads(capsys.readouterr().out)
    assert parsed["pairs"] == 9
    assert main(["audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--drop-one"]) == 0
    text = capsys.readouterr().out
    assert "Assumption 1" in text and "theorem2-converse" in text and "still refutes" in text
