"""The example MDPs: Figure 2, the joint example, and the constructors used by tests and benchmarks."""

import json
from importlib import resources

import numpy as np
import pytest

from alignability import FiniteMDP, optimality
from alignability.generators import figure2, figure2_wait, joint_example, lift, random_mdp, relabel, star, torus
from alignability.reductions import check_reduction, count_joint_reductions, count_reductions


def test_figure2_matches_the_caption():
    mx, my, (phi, psi) = figure2()
    assert phi[0] == phi[1] == my.state_names.index("a")  # phi(1) = phi(2) = a
    green = my.action_names.index("green")
    assert psi[mx.action_names.index("blue")] == psi[mx.action_names.index("red")] == green
    ox = optimality(mx)
    assert ox[:, :2].all() and not ox[:, 2].any()  # blue and red optimal everywhere, grey nowhere
    assert check_reduction(mx, my, phi, psi)


def test_joint_example_shares_fewer_reductions_than_each_pair():
    pairs = joint_example()
    each = [count_reductions(x, y) for x, y in pairs]
    assert count_joint_reductions(pairs) == 1 < min(each)
    assert each == [9, 8]


@pytest.mark.parametrize(("name", "make"), [("figure2", lambda: figure2()[:2]), ("figure2_wait", figure2_wait)])
def test_shipped_json_files_are_the_examples(name, make):
    data = resources.files("alignability") / "data"
    for side, m in zip("xy", make()):
        assert json.loads((data / f"{name}_{side}.json").read_text()) == m.to_dict()


def test_relabel_permutes_and_validates():
    rng = np.random.default_rng(0)
    m = random_mdp(6, 3, rng)
    sp, ap = rng.permutation(6), rng.permutation(3)
    r = relabel(m, sp, ap)
    for s in range(6):
        assert r.initial[sp[s]] == m.initial[s]
        for a in range(3):
            assert r.transitions[sp[s]][ap[a]] == sp[m.transitions[s][a]]
            assert r.rewards[sp[s]][ap[a]] == m.rewards[s][a]
    assert check_reduction(m, r, sp.tolist(), ap.tolist()).is_permutation
    with pytest.raises(ValueError, match="state_perm"):
        relabel(m, [0, 0, 1, 2, 3, 4], ap)


def test_lift_sizes_and_projection():
    rng = np.random.default_rng(1)
    base = random_mdp(4, 2, rng)
    lifted, (phi, psi) = lift(base, rng, 3, 2)
    assert (lifted.n_states, lifted.n_actions) == (12, 4)
    assert phi == tuple(s // 3 for s in range(12)) and psi == (0, 0, 1, 1)
    assert check_reduction(lifted, base, phi, psi)


def test_torus_and_star_shapes():
    t = torus(3, 4)
    assert t.n_states == 12 and t.transitions[0] == (8, 4, 3, 1)  # up, down, left, right wrap around
    assert optimality(t).all()
    s = star(5, 3)
    assert s.transitions[0] == (0, 0, 0) and all(row == (0, 0, 0) for row in s.transitions)
    assert s.initial[0] == 0 and sum(s.initial) == 1 and optimality(s).all()


def test_random_mdp_is_deterministic_given_the_generator():
    a = random_mdp(20, 4, np.random.default_rng(7))
    b = random_mdp(20, 4, np.random.default_rng(7))
    assert a == b and isinstance(a, FiniteMDP)
    assert a != random_mdp(20, 4, np.random.default_rng(8))
