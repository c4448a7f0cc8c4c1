"""The paper's Table 1 metric: how far a learned state map is from the ground-truth reduction.

Section 6.1: "we record the average l2 loss between the learned statemap prediction and the ground
truth permutation. As for pen<->cart, we do the same on the dimensions for the pole's angle and
angular velocity." Here: the mean, over held-out self-domain states ``s``, of
``|| map_states(s)[state_dims] - ground_truth.state_map(s) ||_2``, where ``state_dims`` (the expert
observation entries the ground truth covers) come from the pair's :class:`~gama.domains.GroundTruth`.

Which states: :func:`expert_states`, the self domain's states along fresh, noise-free rollouts of its
expert on the alignment tasks (the expert's own behaviour, which no demonstration was drawn from: the
demonstrations add a demonstrator's noise, effort, decision period and warm-up to it). ``gama evaluate``
and ``gama table1`` both score on them; ``gama table1`` also reports the error on held-out demonstrations.

The pendulum and the cart-pole are symmetric under theta -> -theta, so a mirrored map is an equally exact
reduction of some tasks (of pen<->cart's only task); ``up_to_symmetry=True`` scores a map against the
nearest of the ground truth and its listed symmetries, next to the paper's number.

:func:`matching_distance` says how far a map's image of the self demonstrations' states is from the
expert's; at the ground truth, that is how far from it any map must be that carries one onto the other, as
GAMA's discriminators ask: a property of the pair and its data, measured before any map is fitted.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gama.domains import Pair, get_pair
from gama.rollouts import rollout

if TYPE_CHECKING:
    from gama.demos import TaskSet

__all__ = ["EVAL_SEED", "MatchingDistance", "expert_states", "matching_distance", "state_map_error"]

# Evaluation episodes start from reset seeds at and above this one, far from any data-collection seed.
EVAL_SEED = 1_000_003


def expert_states(pair: str | Pair, tasks: Sequence[str] | None = None, episodes: int = 5) -> np.ndarray:
    """The self-domain observations along ``episodes`` noise-free expert rollouts per alignment task, (N, dim_x).

    ``tasks`` defaults to all of the self domain's alignment tasks; task ``t`` (its index among them)
    episode ``k`` starts from ``reset(seed=EVAL_SEED + 1000 * t + k)``, so every call, seed and method
    sees the same states.
    """
    from gama.domains import get_domain

    pair = get_pair(pair) if isinstance(pair, str) else pair
    domain = get_domain(pair.self_domain)
    tasks = list(domain.alignment_tasks) if tasks is None else list(tasks)
    unknown = [t for t in tasks if t not in domain.alignment_tasks]
    if unknown or episodes < 1:
        raise ValueError(
            f"expert_states needs episodes >= 1 (got {episodes}) and alignment tasks of {domain.name!r} "
            f"(unknown: {unknown}; known: {list(domain.alignment_tasks)})"
        )
    states = []
    for task in tasks:
        t = list(domain.alignment_tasks).index(task)
        env = domain.make(task)
        try:
            for k in range(episodes):
                states.append(rollout(env, domain.expert(task), EVAL_SEED + 1000 * t + k)["observations"])
        finally:
            env.close()
    return np.concatenate(states).astype(np.float64)


def state_map_error(
    map_states: Callable[[np.ndarray], np.ndarray], pair: str | Pair, self_obs: np.ndarray, up_to_symmetry: bool = False
) -> float:
    """Table 1's mean l2 distance between ``map_states(self_obs)`` and the ground-truth state map.

    Args:
        map_states: self observations (N, dim_x) -> expert observations (N, dim_y), e.g.
            :meth:`gama.alignment.Alignment.map_states` or a baseline's ``map_states``.
        pair: a registered pair name (or the :class:`Pair`) that has a ground truth.
        self_obs: held-out self-domain observations, (N, dim_x), N >= 1.
        up_to_symmetry: the smallest error over the ground truth and its ``symmetries`` (one map for all
            states, not a per-state choice).
    """
    pair = get_pair(pair) if isinstance(pair, str) else pair
    truth = pair.ground_truth
    if truth is None:
        raise ValueError(f"pair {pair.name!r} has no ground-truth state map, so Table 1's metric is undefined for it")
    self_obs = np.asarray(self_obs, dtype=np.float64)
    if self_obs.ndim != 2 or len(self_obs) == 0:
        raise ValueError(
            f"self_obs must be a non-empty (N, dim_x) array of self observations, got shape {self_obs.shape}"
        )
    predicted = _covered(map_states, truth.state_dims, self_obs)
    truths = (truth.state_map, *truth.symmetries) if up_to_symmetry else (truth.state_map,)
    return min(
        float(np.linalg.norm(predicted - np.asarray(t(self_obs), dtype=np.float64), axis=1).mean()) for t in truths
    )


def _covered(map_states: Callable[[np.ndarray], np.ndarray], dims: Sequence[int], self_obs: np.ndarray) -> np.ndarray:
    """``map_states(self_obs)`` on the ground truth's ``dims``, or a clear error if it is not (N, dim_y)."""
    predicted = np.asarray(map_states(self_obs), dtype=np.float64)
    if predicted.ndim != 2 or len(predicted) != len(self_obs) or predicted.shape[1] <= max(dims):
        raise ValueError(
            f"map_states returned shape {predicted.shape} for {len(self_obs)} observations; it must return full "
            f"expert observations (N, dim_y) covering the ground truth's state_dims {tuple(dims)}"
        )
    return predicted[:, list(dims)]


@dataclass(frozen=True)
class MatchingDistance:
    """:func:`matching_distance`'s estimates: ``distance`` and ``floor`` are means over the alignment tasks
    weighted by their self states; ``by_task[task]`` is that task's ``(distance, floor)``."""

    distance: float
    floor: float
    by_task: dict[str, tuple[float, float]]


def matching_distance(
    pair: str | Pair,
    task_set: TaskSet,
    map_states: Callable[[np.ndarray], np.ndarray] | None = None,
    samples: int = 2000,
    rng: np.random.Generator | None = None,
) -> MatchingDistance:
    """How far a state map's image of the self demonstration states is from the expert demonstration states
    (Wasserstein-1 on the ground truth's ``state_dims``); for the ground truth (``map_states=None``), a lower
    bound on Table 1's error over those states of any map that carries them onto the expert's.

    If ``f`` pushes a task's self states ``mu_x`` onto its expert states ``mu_y`` (the equilibrium of that
    task's discriminator), then ``(f(s), f*(s))`` for ``s ~ mu_x`` couples ``mu_y`` with ``f*_# mu_x``, so
    ``E ||f(s) - f*(s)|| >= W1(f*_# mu_x, mu_y)``. Each task's ``W1`` is estimated by POT's exact optimal
    transport between ``samples`` states a side (fewer if the demonstrations have fewer): the map's image
    of the self states of the first half of the self episodes against the expert states of the second half
    of the expert episodes. Such an estimate is positive even between samples of one distribution, so
    ``floor`` is the same estimate between the expert's two halves: the ground truth's distance near its
    floor says the data let the ground truth be matched, far above it that no matching map is near the
    ground truth (pen<->cart, docs/gama.md). The samples depend only on ``rng``, so maps compared under one
    seed are compared on the same states.
    """
    import ot

    from gama.demos import transitions

    pair = get_pair(pair) if isinstance(pair, str) else pair
    truth = pair.ground_truth
    if truth is None:
        raise ValueError(f"pair {pair.name!r} has no ground-truth state map, so there is nothing to compare with")
    if task_set.pair != pair.name:
        raise ValueError(f"task_set holds pair {task_set.pair!r}, not {pair.name!r}; load the pair's own task set")
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    rng = np.random.default_rng(0) if rng is None else rng
    dims = truth.state_dims
    image = truth.state_map if map_states is None else lambda s: _covered(map_states, dims, s)

    def sample(episodes, project: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        states = transitions(episodes)[0].astype(np.float64)
        picked = states[rng.choice(len(states), min(samples, len(states)), replace=False)]
        return np.asarray(project(picked), dtype=np.float64)

    def w1(a: np.ndarray, b: np.ndarray) -> float:
        return float(ot.emd2(ot.unif(len(a)), ot.unif(len(b)), ot.dist(a, b, metric="euclidean"), numItermax=10**7))

    by_task, weights = {}, []
    for task, (self_demos, expert_demos) in task_set.alignment.items():
        if len(self_demos) < 2 or len(expert_demos) < 2:
            raise ValueError(
                f"task {task!r} needs at least 2 self and 2 expert episodes (has {len(self_demos)} and "
                f"{len(expert_demos)}): the floor compares two halves of the expert's episodes"
            )
        half_x, half_y = len(self_demos) // 2, len(expert_demos) // 2
        mapped = sample(self_demos[:half_x], image)
        expert = [sample(e, lambda s: s[:, list(dims)]) for e in (expert_demos[:half_y], expert_demos[half_y:])]
        by_task[task] = (w1(mapped, expert[1]), w1(expert[0], expert[1]))
        weights.append(sum(len(e) for e in self_demos))
    distance, floor = np.average(np.array(list(by_task.values())), axis=0, weights=weights)
    return MatchingDistance(float(distance), float(floor), by_task)
