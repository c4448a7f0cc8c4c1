"""Composable observation wrappers whose transformation is exposed as data.

A domain that differs from another only by a linear change of observation coordinates (the permuted
pendulum, a third-person view of a reacher) is the other domain seen through a :class:`LinearObservation`.
The wrapper keeps its matrix, so the ground-truth state map of such a pair is read off the wrapper
instead of being written down twice, and a controller written for the base observation is reused via
:class:`gama.experts.linear.LinearObservationPolicy`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

__all__ = ["LinearMap", "LinearObservation", "PermuteObservation", "permutation_matrix"]


@dataclass(frozen=True, eq=False)
class LinearMap:
    """``x -> matrix @ x + offset`` on one vector ``(n,)`` or on the rows of a batch ``(batch, n)``.

    A picklable callable for ground-truth maps (:class:`gama.domains.GroundTruth`): it checks the input width
    so a map applied to the wrong domain's observations fails with a clear message.
    """

    matrix: np.ndarray
    offset: np.ndarray | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        n = self.matrix.shape[1]
        if x.ndim not in (1, 2) or x.shape[-1] != n:
            raise ValueError(f"expected observations of shape ({n},) or (batch, {n}), got shape {x.shape}")
        y = x @ np.asarray(self.matrix, dtype=np.float64).T
        return y if self.offset is None else y + self.offset


def _box_image(space: gym.spaces.Box, matrix: np.ndarray, offset: np.ndarray) -> gym.spaces.Box:
    """The tightest box containing ``matrix @ o + offset`` for every ``o`` in ``space`` (interval arithmetic)."""
    positive, negative = np.clip(matrix, 0, None), np.clip(matrix, None, 0)
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)

    def bound(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # 0 * inf must contribute 0, not nan: only nonzero coefficients touch a bound.
        with np.errstate(invalid="ignore"):
            terms = np.where(positive != 0, positive * a, 0.0) + np.where(negative != 0, negative * b, 0.0)
        return terms.sum(axis=1) + offset

    return gym.spaces.Box(bound(low, high).astype(space.dtype), bound(high, low).astype(space.dtype), dtype=space.dtype)


class LinearObservation(gym.ObservationWrapper):
    """Observation ``matrix @ o + offset`` of the wrapped environment's observation ``o``.

    ``matrix`` must be square and invertible so that no information is lost (the wrapped domain stays
    alignable to the base one, with ground-truth state map ``o -> matrix @ o + offset``).
    """

    def __init__(self, env: gym.Env, matrix: np.ndarray | Sequence[Sequence[float]], offset: np.ndarray | None = None):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"LinearObservation needs a flat Box observation space, got {space}")
        n = space.shape[0]
        matrix = np.array(matrix, dtype=np.float64)
        if matrix.shape != (n, n):
            raise ValueError(f"matrix must have shape ({n}, {n}) to match the observation, got {matrix.shape}")
        if np.linalg.matrix_rank(matrix) < n:
            raise ValueError("matrix must be invertible (a singular matrix would lose observation information)")
        offset = np.zeros(n) if offset is None else np.array(offset, dtype=np.float64)
        if offset.shape != (n,):
            raise ValueError(f"offset must have shape ({n},), got {offset.shape}")
        self.matrix, self.offset = matrix, offset
        self.matrix.flags.writeable = self.offset.flags.writeable = False
        self.observation_space = _box_image(space, matrix, offset)
        self._undo = LinearMap(np.linalg.inv(matrix), -np.linalg.solve(matrix, offset))

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (self.matrix @ np.asarray(observation, dtype=np.float64) + self.offset).astype(
            self.observation_space.dtype
        )

    def inverse(self, observation: np.ndarray) -> np.ndarray:
        """The wrapped environment's observation(s) behind ``observation`` (rows of a batch, or one vector)."""
        return self._undo(observation).astype(self.env.observation_space.dtype)


def permutation_matrix(order: Sequence[int]) -> np.ndarray:
    """The 0/1 matrix ``P`` with ``(P @ o)[i] = o[order[i]]``."""
    order = list(order)
    if sorted(order) != list(range(len(order))):
        raise ValueError(f"order must be a permutation of 0..{len(order) - 1}, got {order}")
    matrix = np.zeros((len(order), len(order)))
    matrix[np.arange(len(order)), order] = 1.0
    return matrix


class PermuteObservation(LinearObservation):
    """Observation entries reordered: entry ``i`` of the new observation is entry ``order[i]`` of the old one."""

    def __init__(self, env: gym.Env, order: Sequence[int]):
        super().__init__(env, permutation_matrix(order))
        self.order = tuple(int(i) for i in order)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation)[list(self.order)].astype(self.observation_space.dtype)
