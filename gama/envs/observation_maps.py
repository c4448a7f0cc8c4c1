"""Observation transforms with an exact, exposed linear map (third-person views, permutations).

``LinearObservation(env, matrix, dims)`` replaces ``obs[dims]`` by ``matrix @ obs[dims]`` and keeps
the other entries. The matrix is public, so a domain pair can state its ground-truth state map
exactly (paper, Table 1: reach2 <-> reach2-tp scores a learned map against it).
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["LinearObservation"]


class LinearObservation(gym.ObservationWrapper):
    """Observe ``matrix @ obs[dims]`` in place of ``obs[dims]``; the dynamics are untouched.

    Args:
        env: an environment with a one-dimensional Box observation.
        matrix: a square, invertible (len(dims) x len(dims)) matrix.
        dims: the observation entries it acts on (default: all).
    """

    def __init__(self, env: gym.Env, matrix: np.ndarray, dims: Sequence[int] | None = None):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"LinearObservation needs a one-dimensional Box observation space, got {space}")
        self.dims = tuple(range(space.shape[0])) if dims is None else tuple(int(d) for d in dims)
        if len(set(self.dims)) != len(self.dims) or not all(0 <= d < space.shape[0] for d in self.dims):
            raise ValueError(f"dims must be distinct indices in [0, {space.shape[0]}), got {self.dims}")
        self.matrix = np.array(matrix, dtype=np.float64)
        n = len(self.dims)
        if self.matrix.shape != (n, n):
            raise ValueError(
                f"matrix must be {n} x {n} (one row and column per entry of dims), got {self.matrix.shape}"
            )
        if np.linalg.matrix_rank(self.matrix) < n:
            raise ValueError("matrix must be invertible: a singular view would lose state information")
        self.matrix.setflags(write=False)
        idx = list(self.dims)
        low, high = space.low.astype(np.float64), space.high.astype(np.float64)
        low[idx], high[idx] = _image_bounds(self.matrix, low[idx], high[idx])
        self.observation_space = spaces.Box(low.astype(space.dtype), high.astype(space.dtype), dtype=space.dtype)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        out = np.array(observation, copy=True)
        out[list(self.dims)] = self.matrix @ observation[list(self.dims)]
        return out

    def invert(self, observation: np.ndarray) -> np.ndarray:
        """The wrapped environment's observation that this wrapper shows as ``observation``."""
        out = np.array(observation, dtype=np.float64, copy=True)
        out[..., list(self.dims)] = np.linalg.solve(self.matrix, out[..., list(self.dims)].T).T
        return out


def _image_bounds(matrix: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tightest box holding ``matrix @ x`` for ``low <= x <= high`` (infinite bounds allowed)."""
    rows = [
        (
            sum((w * (lo if w > 0 else hi) for w, lo, hi in zip(row, low, high) if w != 0), 0.0),
            sum((w * (hi if w > 0 else lo) for w, lo, hi in zip(row, low, high) if w != 0), 0.0),
        )
        for row in matrix
    ]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
