"""Known-answer tests for the Table 1 baselines on tiny synthetic domain pairs.

Each pair is registered with domains of its own (no environment is built) and a TaskSet holds the
demonstrations; the correct state map is known by construction, so each test can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import special_ortho_group

from gama.baselines import BASELINES, fitter
from gama.baselines.common import alignment_data
from gama.baselines.gromov import coupling
from gama.demos import Episode as _Episode
from gama.demos import TaskSet as _TaskSet
from gama.domains import Domain, Pair, register_domain, register_pair

# Small hyper-parameters so the neural baselines train in seconds; TINY where only shapes are checked.
FAST = {"if": {"steps_per_round": 250}, "ifo": {"steps": 400}, "gw": {"n_points": 120}}
TINY = {"if": {"rounds": 2, "steps_per_round": 20}, "ifo": {"steps": 20}, "gw": {"n_points": 40}}


def Episode(observations: np.ndarray) -> _Episode:
    """A demonstration with these observations (the baselines read only observations)."""
    return _Episode(observations, np.zeros((len(observations) - 1, 1)), np.zeros(len(observations) - 1))


def TaskSet(pair: str, alignment: dict) -> _TaskSet:
    return _TaskSet(pair, alignment, {}, {})


def _no_expert(task):
    raise AssertionError("the synthetic test domains have no expert; the baselines must not ask for one")


def _register(name: str, dim_x: int, dim_y: int, goal: int = 0) -> None:
    for domain, dim in ((f"{name}-x", dim_x), (f"{name}-y", dim_y)):
        register_domain(
            Domain(domain, "none", tuple(range(dim)), tuple(range(dim, dim + goal)), {"t": {}}, {}, _no_expert)
        )
    register_pair(Pair(name, f"{name}-x", f"{name}-y"))


@pytest.fixture(scope="module", autouse=True)
def _synthetic_pairs(registry):
    for name, dim_x, dim_y, goal in (("syn3", 3, 3, 0), ("syn-goal", 3, 4, 2)):
        _register(name, dim_x, dim_y, goal)


def trajectories(rng: np.random.Generator, n: int, length: int, dim: int) -> list[np.ndarray]:
    """Smooth random trajectories: per-dimension sinusoids with random frequency, phase, amplitude."""
    t = np.linspace(0.0, 1.0, length)[:, None]
    out = []
    for _ in range(n):
        freq, phase, amp = rng.uniform(1, 3, dim), rng.uniform(0, 2 * np.pi, dim), rng.uniform(0.5, 2, dim)
        out.append(amp * np.sin(2 * np.pi * freq * t + phase))
    return out


def time_warp(rng: np.random.Generator, x: np.ndarray) -> np.ndarray:
    """``x`` replayed at a random monotone rate, its length scaled by a factor in [0.7, 1.4]."""
    u = np.linspace(0.0, 1.0, int(len(x) * rng.uniform(0.7, 1.4)))
    s = u + 0.15 * rng.uniform(-1, 1) * np.sin(np.pi * u)
    src = np.linspace(0.0, 1.0, len(x))
    return np.stack([np.interp(s, src, col) for col in x.T], axis=1)


def one_episode_per_task(pair: str, xs: list[np.ndarray], ys: list[np.ndarray]) -> TaskSet:
    """A task set whose task i holds self episode xs[i] and expert episode ys[i] (so the episode pairing is
    forced and only the within-episode correspondence is unknown)."""
    return TaskSet(pair, {f"task{i}": ([Episode(x)], [Episode(y)]) for i, (x, y) in enumerate(zip(xs, ys))})


def error(state_map, states: np.ndarray, truth: np.ndarray) -> float:
    return float(np.linalg.norm(state_map.map_states(states) - truth, axis=1).mean())


PERMUTATION = np.eye(3)[[2, 0, 1]]  # the pen-pen ground truth: y = P x


@pytest.fixture(scope="module")
def held_out() -> np.ndarray:
    return np.concatenate(trajectories(np.random.default_rng(99), 5, 60, 3))


def test_cca_recovers_a_random_linear_map_from_time_aligned_pairs(held_out):
    rng = np.random.default_rng(0)
    matrix = rng.normal(size=(3, 3))
    xs = trajectories(rng, 20, 50, 3)
    task_set = one_episode_per_task("syn3", xs, [x @ matrix.T for x in xs])
    state_map = fitter("cca")(task_set, np.random.default_rng(1))
    scale = np.linalg.norm(held_out @ matrix.T, axis=1).mean()
    assert error(state_map, held_out, held_out @ matrix.T) < 1e-6 * scale


def test_uma_recovers_a_permutation_since_local_geometry_is_preserved(held_out):
    rng = np.random.default_rng(0)
    xs = trajectories(rng, 20, 50, 3)
    # One task with unpaired episodes: UMA uses no pairing at all, only each domain's local geometry.
    task_set = TaskSet("syn3", {"t": ([Episode(x) for x in xs], [Episode(x @ PERMUTATION.T) for x in xs[::-1]])})
    state_map = fitter("uma")(task_set, np.random.default_rng(1), stride=2)
    assert error(state_map, held_out, held_out @ PERMUTATION.T) < 1e-5


@pytest.fixture(scope="module")
def warped_permutation():
    """Expert episodes are permuted self episodes replayed at other rates and lengths."""
    rng = np.random.default_rng(0)
    xs = trajectories(rng, 20, 60, 3)
    return xs, [time_warp(rng, x) for x in xs]


def test_invariant_features_recover_a_permutation_through_time_warping(warped_permutation, held_out):
    xs, warped = warped_permutation
    task_set = one_episode_per_task("syn3", xs, [w @ PERMUTATION.T for w in warped])
    truth = held_out @ PERMUTATION.T
    learned = error(fitter("if")(task_set, np.random.default_rng(1), **FAST["if"]), held_out, truth)
    random = error(fitter("random")(task_set, np.random.default_rng(1)), held_out, truth)
    assert learned < 0.15 * np.linalg.norm(truth, axis=1).mean()
    assert learned < 0.15 * random


def test_ifo_recovers_the_identity_through_time_warping_but_not_a_permutation(warped_permutation, held_out):
    """IfO's DTW compares the two domains' raw states, so it finds the right time alignment only when
    the coordinates already correspond: the identity is recovered, a permutation of them is not (the
    failure the paper attributes to DTW pairings)."""
    xs, warped = warped_permutation
    identity = error(
        fitter("ifo")(one_episode_per_task("syn3", xs, warped), np.random.default_rng(1), **FAST["ifo"]),
        held_out,
        held_out,
    )
    permuted_set = one_episode_per_task("syn3", xs, [w @ PERMUTATION.T for w in warped])
    permuted = error(
        fitter("ifo")(permuted_set, np.random.default_rng(1), **FAST["ifo"]), held_out, held_out @ PERMUTATION.T
    )
    assert identity < 0.1 * np.linalg.norm(held_out, axis=1).mean()
    assert permuted > 5 * identity


def test_gw_coupling_recovers_an_isometry_of_a_generic_cloud():
    """A cloud with no non-trivial isometry onto itself: the coupling is exactly the hidden matching."""
    for seed in range(5):
        rng = np.random.default_rng(seed)
        x = rng.normal(size=(40, 3)) * [1.0, 2.0, 3.0]
        rotation = special_ortho_group.rvs(3, random_state=seed)
        order = rng.permutation(40)
        y = (x @ rotation.T + 1.0)[order]  # y[j] is the image of x[order[j]]
        match = coupling(x, y, rng).argmax(axis=1)
        np.testing.assert_array_equal(order[match], np.arange(40))


def test_gw_coupling_recovers_an_isometry_of_a_mirror_symmetric_cloud_only_up_to_the_mirror():
    """A cloud symmetric under x_0 -> -x_0 has two zero-cost matchings (the true one and the true one
    composed with the mirror); GW cannot tell them apart, and being non-convex it needs restarts. With 30
    restarts it lands on one of the two in at least 8 of 10 clouds, and both answers occur."""
    mirror = np.r_[np.arange(20, 40), np.arange(20)]
    outcomes = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        half = rng.normal(size=(20, 3)) * [1.0, 2.0, 3.0]
        half[:, 0] = np.abs(half[:, 0]) + 0.2
        x = np.concatenate([half, half * [-1.0, 1.0, 1.0]])
        order = rng.permutation(40)
        y = (x @ special_ortho_group.rvs(3, random_state=seed).T)[order]
        found = order[coupling(x, y, rng, restarts=30).argmax(axis=1)]
        outcomes.append("true" if np.all(found == np.arange(40)) else "mirror" if np.all(found == mirror) else "miss")
    assert outcomes.count("miss") <= 2
    assert {"true", "mirror"} <= set(outcomes)


def test_gw_task_labels_break_the_mirror_symmetry():
    """The same mirror-symmetric clouds with the two halves labelled as two tasks: the fused term makes the
    mirror matching (which swaps the tasks) costly, and the true matching is found every time."""
    labels = np.repeat([0, 1], 20)
    for seed in range(10):
        rng = np.random.default_rng(seed)
        half = rng.normal(size=(20, 3)) * [1.0, 2.0, 3.0]
        half[:, 0] = np.abs(half[:, 0]) + 0.2
        x = np.concatenate([half, half * [-1.0, 1.0, 1.0]])
        order = rng.permutation(40)
        y = (x @ special_ortho_group.rvs(3, random_state=seed).T)[order]
        found = order[coupling(x, y, rng, restarts=4, labels=(labels, labels[order])).argmax(axis=1)]
        np.testing.assert_array_equal(found, np.arange(40))


def test_gw_state_map_recovers_a_permutation_of_a_sampled_cloud():
    """When the GW sample is every state (both domains hold the same 120 states), the barycentric map is exact."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=(120, 3)) * [1.0, 2.0, 3.0]
    task_set = TaskSet("syn3", {"t": ([Episode(x)], [Episode(x[rng.permutation(120)] @ PERMUTATION.T)])})
    state_map = fitter("gw")(task_set, np.random.default_rng(1), **FAST["gw"])
    np.testing.assert_allclose(state_map.map_states(x), x @ PERMUTATION.T, atol=1e-5)


@pytest.fixture(scope="module")
def goal_task_set() -> TaskSet:
    """syn-goal: self observations (3 agent dims + 2 goal dims), expert (4 agent + 2 goal), two tasks."""
    rng = np.random.default_rng(5)
    tasks = {}
    for task in ("a", "b"):
        xs = [np.concatenate([t, rng.normal(size=(len(t), 2))], axis=1) for t in trajectories(rng, 6, 30, 3)]
        ys = [np.concatenate([t, np.ones((len(t), 2))], axis=1) for t in trajectories(rng, 5, 40, 4)]
        tasks[task] = ([Episode(x) for x in xs], [Episode(y) for y in ys])
    return TaskSet("syn-goal", tasks)


@pytest.mark.parametrize("name", list(BASELINES))
def test_every_baseline_maps_self_observations_to_expert_observations(name, goal_task_set):
    state_map = fitter(name)(goal_task_set, np.random.default_rng(0), **TINY.get(name, {}))
    obs = np.concatenate([ep.observations for ep in goal_task_set.alignment["a"][0]])[:17]
    out = state_map.map_states(obs)
    assert out.shape == (17, 6) and out.dtype == np.float32 and np.isfinite(out).all()
    np.testing.assert_array_equal(out[:, 4:], obs[:, 3:])  # the goal is copied, not mapped
    np.testing.assert_allclose(state_map.map_states(obs[0]), out[0], rtol=1e-5, atol=1e-6)  # one at a time
    with pytest.raises(ValueError, match=r"obs_x must be self observations of shape \(N, 5\)"):
        state_map.map_states(obs[:, :3])


@pytest.mark.parametrize("name", list(BASELINES))
def test_every_baseline_is_deterministic_given_its_generator(name, goal_task_set):
    obs = np.concatenate([ep.observations for ep in goal_task_set.alignment["b"][0]])
    fit = fitter(name)
    first = fit(goal_task_set, np.random.default_rng(7), **TINY.get(name, {})).map_states(obs)
    again = fit(goal_task_set, np.random.default_rng(7), **TINY.get(name, {})).map_states(obs)
    np.testing.assert_array_equal(first, again)


def test_random_map_depends_on_the_seed(goal_task_set):
    obs = goal_task_set.alignment["a"][0][0].observations
    a, b = (fitter("random")(goal_task_set, np.random.default_rng(s)).map_states(obs) for s in (0, 1))
    assert not np.allclose(a, b)


def test_bad_input_errors_name_the_problem(goal_task_set):
    with pytest.raises(KeyError, match="unknown baseline 'tpil'"):
        fitter("tpil")
    empty = TaskSet("syn-goal", {"a": (goal_task_set.alignment["a"][0], [])})
    with pytest.raises(ValueError, match="alignment task 'a'"):
        alignment_data(empty)


@pytest.mark.parametrize("name", list(BASELINES))
def test_every_baseline_refuses_a_nan_before_fitting(name, goal_task_set):
    """Each baseline fits through alignment_data, which checks the demonstrations as align() does."""
    expert = goal_task_set.alignment["b"][1]
    observations = expert[2].observations.copy()
    observations[3, 1] = np.nan
    edited = {**goal_task_set.alignment, "b": (goal_task_set.alignment["b"][0], [*expert[:2], Episode(observations)])}
    with pytest.raises(ValueError, match="alignment task 'b', expert episode 2: observations hold NaN"):
        fitter(name)(TaskSet("syn-goal", edited), np.random.default_rng(0), **TINY.get(name, {}))
