"""gama.finite: GAMA on finite MDPs against alignability's exact quantities, and the discrete experiment."""

import csv
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import torch

from alignability import (
    FiniteMDP,
    check_reduction,
    count_reductions,
    joint_reductions,
    occupancy_measure,
    policy_chain,
    stationary_distribution,
    triple_distribution,
)
from alignability.alignments import optimally_reachable
from alignability.generators import figure2, random_mdp, relabel
from alignability.occupancy_support import reached_states
from benchmarks import discrete_alignment
from gama.finite import (
    FiniteAlignment,
    FiniteConfig,
    align_exact,
    align_exact_prefixes,
    exact_objective,
    exact_targets,
)
from gama.finite_chains import cesaro_limit, composite_policy, occupancy, triple
from gama.finite_chains import policy_chain as torch_chain

DOCS = Path(__file__).resolve().parents[1] / "docs" / "finite-alignment.md"


def _ring_with_goal() -> FiniteMDP:
    """3 states on a ring (forward, stay); staying pays in states 1 and 2: no symmetry is left. (Not every
    such ring is learned: docs/experiments/finite-alignment.md counts the local optima.)"""
    return FiniteMDP([[1, 0], [2, 1], [0, 2]], [[0, 0], [0, 1], [0, 1]], [Fraction(1, 3)] * 3, Fraction(9, 10))


@pytest.mark.parametrize("state_perm", [(0, 1, 2), (2, 0, 1), (1, 0, 2)])
def test_exact_mode_recovers_the_planted_permutation(state_perm):
    my = _ring_with_goal()
    mx = relabel(my, state_perm, (1, 0))
    assert count_reductions(mx, my) == 1  # the hypothesis: the planted map is the only reduction
    planted = (tuple(int(i) for i in np.argsort(state_perm)), (1, 0))
    learned = align_exact([(mx, my)], FiniteConfig(steps=100, restarts=4), seed=0)
    assert learned.reduction == planted
    assert all(learned.check([(mx, my)]))
    assert learned.losses[-1] < learned.losses[0]


def test_prefixes_batch_equals_separate_fits():
    """Training N = 1, 2 as one batch gives each the maps of its own call (the experiment relies on it)."""
    my = _ring_with_goal()
    other = FiniteMDP(my.transitions, [[1, 0], [0, 0], [0, 0]], my.initial, my.gamma)
    tasks = [(relabel(m, (2, 0, 1), (1, 0)), m) for m in (my, other)]
    config = FiniteConfig(steps=30, restarts=3)
    batch = align_exact_prefixes(tasks, [1, 2], config, seed=5)
    for n, fit in zip((1, 2), batch):
        alone = align_exact(tasks[:n], config, seed=5)
        np.testing.assert_allclose(fit.f, alone.f, atol=1e-12)
        np.testing.assert_allclose(fit.g, alone.g, atol=1e-12)
        np.testing.assert_allclose(fit.losses, alone.losses, rtol=1e-10)
    assert not np.allclose(batch[0].f, batch[1].f)  # the two problems differ, so the check above can fail


def _exact_policy(m: FiniteMDP, rng: np.random.Generator) -> tuple[tuple[Fraction, ...], ...]:
    """A random exact stochastic policy with some zeros (so chains have transient states and classes)."""
    rows = []
    for _ in range(m.n_states):
        w = rng.integers(0, 3, size=m.n_actions)
        w[rng.integers(m.n_actions)] += 1
        rows.append(tuple(Fraction(int(x), int(w.sum())) for x in w))
    return tuple(rows)


def _successors(m: FiniteMDP) -> torch.Tensor:
    return torch.nn.functional.one_hot(torch.tensor(m.next_state.tolist()), m.n_states).double()


@pytest.mark.parametrize("seed", range(6))
def test_occupancies_match_alignability(seed):
    rng = np.random.default_rng(seed)
    m = random_mdp(5, 3, rng) if seed % 2 else figure2()[0]
    pi = _exact_policy(m, rng)
    e, p = _successors(m), torch.tensor(np.array(pi, dtype=float))
    eta = torch.tensor(np.array(m.initial, dtype=float))
    q = occupancy(e, p, eta, float(m.gamma))
    np.testing.assert_allclose(q.numpy(), np.array(occupancy_measure(m, pi), dtype=float), rtol=1e-12, atol=1e-12)
    mu = cesaro_limit(torch_chain(e, p), eta)
    exact_mu = stationary_distribution(policy_chain(m, pi), m.initial)
    np.testing.assert_allclose(mu.numpy(), np.array(exact_mu, dtype=float), atol=1e-12)
    # sigma_yy is the co-domain triple with identity maps
    sigma = triple(mu, torch.eye(m.n_states).double(), p, torch.eye(m.n_actions).double(), e)
    exact_sigma = np.zeros(sigma.shape)
    for key, value in triple_distribution(m, pi).items():
        exact_sigma[key] = float(value)
    np.testing.assert_allclose(sigma.numpy(), exact_sigma, atol=1e-12)


def test_cesaro_limit_covers_periodic_and_several_classes():
    """The hypotheses of the comparison above held: a periodic chain and a chain with two classes."""
    mx = figure2()[0]
    periodic = ((1, 0, 0),) * 4  # always blue: 1 -> 3 -> 4 -> 1, period 3, state 2 transient
    split = ((1, 0, 0), (0, 0, 1), (1, 0, 0), (Fraction(1, 2), 0, Fraction(1, 2)))
    for pi, start in ((periodic, (1, 0, 0, 0)), (split, (0, 1, 0, 0))):
        exact = stationary_distribution(policy_chain(mx, pi), start)
        got = cesaro_limit(
            torch_chain(_successors(mx), torch.tensor(pi, dtype=torch.float64)), torch.tensor(start).double()
        )
        np.testing.assert_allclose(got.numpy(), np.array(exact, dtype=float), atol=1e-12)
    assert stationary_distribution(policy_chain(mx, periodic), 0) == (Fraction(1, 3), 0, Fraction(1, 3), Fraction(1, 3))
    assert stationary_distribution(policy_chain(mx, split), 1)[1] == 1


def test_occupancies_are_differentiable():
    m = random_mdp(4, 2, np.random.default_rng(3))
    e = _successors(m)
    eta = torch.tensor(np.array(m.initial, dtype=float))
    logits = torch.randn(4, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0), requires_grad=True)

    def both(theta):
        p = torch.softmax(theta, -1)
        return occupancy(e, p, eta, 0.9), cesaro_limit(torch_chain(e, p), eta)

    assert torch.autograd.gradcheck(both, (logits,))


def test_objectives_vanish_at_a_reduction_and_not_elsewhere():
    mx, my, (phi, psi) = figure2()
    targets = exact_targets([(mx, my)])
    scale = 30.0
    f = torch.softmax(scale * torch.nn.functional.one_hot(torch.tensor(phi), 3).double(), -1)
    g = torch.softmax(scale * torch.tensor([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).double(), -1)  # a section of psi
    bc, js = exact_objective(targets, f, g)
    assert float(bc.sum() + js.sum()) < 1e-9
    wrong = torch.softmax(scale * torch.nn.functional.one_hot(torch.tensor((0, 1, 1, 2)), 3).double(), -1)
    bc, js = exact_objective(targets, wrong, g)
    assert float(js.sum()) > 1e-2
    assert composite_policy(f, targets.pi_y[0], g).sum(-1).allclose(torch.ones(4).double())


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="sigma"):
        FiniteConfig(sigma="abel")
    with pytest.raises(ValueError, match="restarts"):
        FiniteConfig(restarts=0)


def _documented_columns() -> list[str]:
    section = DOCS.read_text().split("### The table's columns", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `(\w+)` \|", section, flags=re.M)


def test_experiment_table_has_the_documented_columns(tmp_path, capsys):
    out = tmp_path / "run"
    assert discrete_alignment.main(["--quick", "--episodes", "2", "--out", str(out)]) == 0
    with open(out.with_suffix(".csv")) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == _documented_columns() == list(discrete_alignment.COLUMNS)
    assert {int(r["seed"]) for r in rows} == set(range(5))
    assert {int(r["n_tasks"]) for r in rows} == set(discrete_alignment.N_VALUES)
    assert {r["mode"] for r in rows} == {"exact", "sampled"}
    for r in rows:  # the exact columns are consistent with each other
        assert (r["subset"] == "True") == (r["gamma_n"] == r["gamma_n_and_target"])
        assert (r["in_gamma_n"] == "True") == (r["n_violations"] == "0")
    assert out.with_suffix(".png").stat().st_size > 0
    assert "learned in Γ(N)" in capsys.readouterr().out


def test_experiment_bad_option_is_one_line_and_exit_2(capsys):
    assert discrete_alignment.main(["--instances", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--instances" in err


@pytest.mark.parametrize("family", ["half-start", "off-path"])
def test_partial_support_families_are_valid(family):
    """Nine tasks on shared dynamics, a start on part of the states, and the planted map a reduction of each."""
    unseen = []
    for seed in range(6):
        inst = discrete_alignment.instance(seed, family)
        (mx0, my0), n = inst.tasks[0], discrete_alignment.N_VALUES[-1]
        assert len(inst.tasks) == n + 1
        for mx, my in inst.tasks:
            assert (mx.transitions, my.transitions) == (mx0.transitions, my0.transitions)
            assert 0 < sum(1 for p in mx.initial if p) < mx.n_states
            assert check_reduction(mx, my, *inst.planted)
        unseen.append(discrete_alignment.n_unseen(inst.tasks[:n]))
        if family == "off-path":  # state 3 is reachable from the start, but only off every optimal policy
            uniform = [[Fraction(1, 2)] * 2] * my0.n_states
            assert 3 in reached_states(my0, uniform)
            assert all(3 not in optimally_reachable(my) for _, my in inst.tasks)
    assert min(unseen) >= (family == "off-path") and max(unseen) > 0  # some states no objective can see
    assert discrete_alignment.n_unseen(discrete_alignment.instance(0, "ring").tasks[:1]) == 0  # full support


def _hard(phi: tuple[int, ...], psi: tuple[int, ...], n_states_y: int) -> FiniteAlignment:
    """A learned alignment whose read-off is ``(phi, psi)``, ``psi`` a permutation: one-hot ``f``, ``g = psi^-1``."""
    f = np.eye(n_states_y)[list(phi)]
    g = np.eye(len(psi))[np.argsort(psi)]
    return FiniteAlignment(f, g, 0.0, np.zeros(1))


def test_failure_cause_separates_unseen_from_seen_states():
    """The planted map of an off-path instance, changed only at the self state it sends to the expert's
    absorbing state (which no objective sees), is an ``unseen`` failure; changed at a state the objectives
    see as well, a ``seen`` one."""
    inst = discrete_alignment.instance(1, "off-path")
    tasks, members = inst.tasks[:2], list(joint_reductions(inst.tasks[:2]))
    phi, psi = inst.planted
    pit = phi.index(3)
    core = [s for s in range(4) if s != pit]
    unseen = tuple(phi[core[0]] if s == pit else phi[s] for s in range(4))
    learned = _hard(unseen, psi, 4)
    assert learned.reduction == (unseen, psi)
    assert pit not in discrete_alignment.seen_states(tasks, learned)  # the hypothesis: the change is unseen
    row = discrete_alignment._outcome(inst, 2, learned, members)
    assert not row["in_gamma_n"] and row["cause"] == "unseen"
    seen = tuple(phi[core[1]] if s == core[0] else phi[core[0]] if s == core[1] else v for s, v in enumerate(unseen))
    row = discrete_alignment._outcome(inst, 2, _hard(seen, psi, 4), members)
    assert not row["in_gamma_n"] and row["cause"] == "seen"
    assert discrete_alignment._outcome(inst, 2, _hard(phi, psi, 4), members)["cause"] == ""  # in Γ(N): no cause


def test_experiment_resumes_where_it_stopped(tmp_path, capsys):
    out = tmp_path / "run"
    common = ["--quick", "--families", "half-start", "off-path", "--episodes", "2", "--out", str(out)]
    assert discrete_alignment.main([*common, "--instances", "1"]) == 0
    assert discrete_alignment.main([*common, "--instances", "2", "--resume"]) == 0
    assert "2 instances (1 run now)" in capsys.readouterr().out
    with open(out.with_suffix(".csv")) as fh:
        rows = list(csv.DictReader(fh))
    assert sorted({(r["seed"], r["family"]) for r in rows}) == [("0", "half-start"), ("1", "off-path")]
    assert {r["start_states"] for r in rows} == {"2", "3"}
    out.with_suffix(".csv").write_text("seed,other\n")
    assert discrete_alignment.main([*common, "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_unknown_family_names_the_field():
    with pytest.raises(ValueError, match="family"):
        discrete_alignment.instance(0, "torus")
