"""A controller for one observation layout reused on a linear change of it (the permuted pendulum, a reacher seen
in third person: :class:`gama.envs.wrappers.LinearObservation`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gama.envs.wrappers import LinearMap
from gama.rollouts import Policy

__all__ = ["LinearObservationPolicy"]


@dataclass
class LinearObservationPolicy:
    """A controller written for observations ``o`` acting on ``matrix @ o + offset`` (what
    :class:`LinearObservation` with the same matrix and offset shows): it undoes the map, then calls ``policy``."""

    policy: Policy
    matrix: np.ndarray
    offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._undo = LinearMap(
            np.linalg.inv(self.matrix), None if self.offset is None else -np.linalg.solve(self.matrix, self.offset)
        )

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.policy.act(self._undo(observation).astype(np.float32))
