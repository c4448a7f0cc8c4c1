"""Table 1's metric (gama.metrics.state_map_error) on maps whose error is known in closed form."""

import numpy as np
import pytest

from gama.domains import GroundTruth, Pair
from gama.metrics import state_map_error

PERM = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)

# pen<->pen style: a permutation covering every expert entry.
PERMUTED = Pair("t-x", "t-x", "t-y", GroundTruth(state_map=lambda s: s @ PERM.T, state_dims=(0, 1, 2)))
# pen<->cart style: a 3-dim self state scored on expert entries 2..4 of a 5-dim expert observation.
PARTIAL = Pair("t-x2", "t-x", "t-y2", GroundTruth(state_map=lambda s: s, state_dims=(2, 3, 4)))


def _states(n=500, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 3))


def test_ground_truth_scores_zero():
    assert state_map_error(lambda s: s @ PERM.T, PERMUTED, _states()) == 0.0


def test_constant_offset_scores_its_length():
    offset = np.array([0.3, -0.4, 0.0])  # |offset| = 0.5
    assert state_map_error(lambda s: s @ PERM.T + offset, PERMUTED, _states()) == pytest.approx(0.5)


def test_error_is_a_mean_of_per_state_l2_norms():
    states = _states(200, seed=1)
    noise = np.random.default_rng(2).normal(size=states.shape)
    expected = np.mean([np.sqrt(np.sum(n**2)) for n in noise])
    assert state_map_error(lambda s: s @ PERM.T + noise, PERMUTED, states) == pytest.approx(expected)


def test_only_the_ground_truths_dims_count():
    states = _states()

    def cart_like(s, junk):
        return np.concatenate([junk * np.ones((len(s), 2)), s + 0.1], axis=1)  # cart dims are junk

    assert state_map_error(lambda s: cart_like(s, 0.0), PARTIAL, states) == pytest.approx(0.1 * np.sqrt(3))
    assert state_map_error(lambda s: cart_like(s, 1e6), PARTIAL, states) == pytest.approx(0.1 * np.sqrt(3))


def test_mirror_solution_is_penalised():
    """The pendulum's mirror image (sin and velocity negated) is a valid reduction but not the ground truth."""
    states = _states()
    mirror = np.diag([1.0, -1.0, -1.0])
    error = state_map_error(lambda s: (s @ mirror) @ PERM.T, PERMUTED, states)
    assert error == pytest.approx(np.linalg.norm(2 * states[:, 1:], axis=1).mean())


def test_up_to_symmetry_scores_against_the_nearest_listed_map():
    """The registered pairs list the mirror; a mirrored map then scores 0 up to symmetry (and only then)."""
    from gama.domains import get_pair

    states = np.random.default_rng(3).uniform(-1, 1, size=(300, 3))
    for name, matrix in (("pen-pen", PERM), ("pen-cart", np.eye(3))):
        pair = get_pair(name)
        mirrored = matrix @ np.diag([1.0, -1.0, -1.0])
        pad = 5 - 3 if name == "pen-cart" else 0

        def full(s, m=mirrored, pad=pad):
            return np.concatenate([np.zeros((len(s), pad)), s @ m.T], axis=1)

        assert state_map_error(full, pair, states) > 1.0
        assert state_map_error(full, pair, states, up_to_symmetry=True) == pytest.approx(0.0, abs=1e-12)
        assert state_map_error(
            lambda s, m=matrix, pad=pad: np.concatenate([np.zeros((len(s), pad)), s @ m.T], 1),
            pair,
            states,
            up_to_symmetry=True,
        ) == pytest.approx(0.0, abs=1e-12)


def test_bad_inputs_have_clear_errors():
    with pytest.raises(ValueError, match="no ground-truth"):
        state_map_error(lambda s: s, Pair("t-none", "t-x", "t-y"), _states())
    with pytest.raises(ValueError, match="non-empty"):
        state_map_error(lambda s: s, PERMUTED, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="full expert observations"):
        state_map_error(lambda s: s[:, :2], PERMUTED, _states())


def test_expert_states_are_the_experts_own_rollouts_the_same_every_call():
    from gama.domains import get_domain
    from gama.metrics import expert_states

    states = expert_states("pen-pen", ["swingup"], episodes=2)
    assert states.shape == (2 * 201, 3)  # two full 200-step episodes, reset state included
    assert np.array_equal(states, expert_states("pen-pen", ["swingup"], episodes=2))
    upright = np.cos(np.arctan2(states[200:201, 1], states[200:201, 0]))
    assert upright.min() > 0.9  # the expert, noise-free, ends its episode near the top
    assert len(expert_states("pen-pen", episodes=1)) == 201 * len(get_domain("pen").alignment_tasks)
    with pytest.raises(ValueError, match="unknown: \\['nope'\\]"):
        expert_states("pen-pen", ["nope"])
    with pytest.raises(ValueError, match="episodes >= 1"):
        expert_states("pen-pen", episodes=0)


def _task_set(pair: Pair, self_runs: list[np.ndarray], expert_runs: list[np.ndarray]):
    from gama.demos import Episode, TaskSet

    def episodes(runs):
        return [Episode(r, np.zeros((len(r) - 1, 1)), np.zeros(len(r) - 1)) for r in runs]

    return TaskSet(pair.name, {"t": (episodes(self_runs), episodes(expert_runs))}, {}, {})


def test_matching_distance_of_a_translated_expert_is_the_translation():
    """Every expert state is the ground truth's image shifted by v: W1 of a translate is |v| exactly, the
    expert's two halves hold the same states, so the floor is 0, and the shifted map's distance is 0."""
    from gama.metrics import matching_distance

    base = np.random.default_rng(4).normal(size=(31, 3))  # one 30-step episode, repeated
    shift = np.array([0.3, 0.0, -0.4])
    task_set = _task_set(PERMUTED, [base] * 4, [base @ PERM.T + shift] * 4)
    result = matching_distance(PERMUTED, task_set, samples=1000)  # more than there are: every state is used
    assert result.distance == pytest.approx(0.5, rel=1e-5)
    assert result.floor == pytest.approx(0.0, abs=1e-6)
    assert result.by_task == {"t": (result.distance, result.floor)}
    shifted = matching_distance(PERMUTED, task_set, lambda s: s @ PERM.T + shift, samples=1000)
    assert shifted.distance == pytest.approx(0.0, abs=1e-6)  # the map that carries one set onto the other
    with pytest.raises(ValueError, match="full expert observations"):
        matching_distance(PERMUTED, task_set, lambda s: s[:, :2])


def test_matching_distance_is_what_a_distribution_matching_map_must_pay():
    """Self states x ~ U[0, 1], expert states distributed as x^2, ground truth the identity: the matching map
    x -> x^2 errs by E|x - x^2| = 1/6, which is also W1(U, law of x^2), and the estimate finds it. The states
    are a fine grid dealt round-robin to 40 episodes, so either half of the episodes spans the distribution
    and the estimate's sampling error is small."""
    from gama.metrics import matching_distance

    line = Pair("t-line", "t-x", "t-y", GroundTruth(state_map=lambda s: s, state_dims=(0,)))
    grid = (np.arange(4000) + 0.5) / 4000
    self_runs = [np.append(grid[j::40], 0.0)[:, None] for j in range(40)]  # the appended state is never a tuple's
    expert_runs = [run**2 for run in self_runs]
    result = matching_distance(line, _task_set(line, self_runs, expert_runs), samples=2000)
    assert result.distance == pytest.approx(1 / 6, abs=0.01)
    assert result.floor < 0.01
    assert state_map_error(lambda s: s**2, line, grid[:, None]) == pytest.approx(1 / 6, abs=1e-3)
    same = matching_distance(line, _task_set(line, self_runs, self_runs), samples=2000)  # halves interleave
    assert same.distance < 0.01  # where the ground truth matches, the bound is at its floor


def test_matching_distance_bad_inputs_have_clear_errors():
    from gama.metrics import matching_distance

    runs = [np.zeros((3, 3))] * 2
    with pytest.raises(ValueError, match="no ground-truth"):
        matching_distance(Pair("t-none", "t-x", "t-y"), _task_set(Pair("t-none", "t-x", "t-y"), runs, runs))
    with pytest.raises(ValueError, match="holds pair 't-x2'"):
        matching_distance(PERMUTED, _task_set(PARTIAL, runs, runs))
    with pytest.raises(ValueError, match="at least 2 self and 2 expert episodes"):
        matching_distance(PERMUTED, _task_set(PERMUTED, runs, runs[:1]))
    with pytest.raises(ValueError, match="samples must be >= 2"):
        matching_distance(PERMUTED, _task_set(PERMUTED, runs, runs), samples=1)
