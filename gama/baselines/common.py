"""What every baseline shares: the agent-dim trajectories of an alignment task set, and the StateMap
they return: self observations -> expert observations, like ``gama.alignment.Alignment.map_states`` (the
map acts on the agent dims; goal entries are copied, as the paper's reacher maps do)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from gama.demos import check_demonstrations

__all__ = ["StateMap", "AlignmentData", "alignment_data", "FunctionStateMap", "Standardizer"]


class StateMap(Protocol):
    """A learned state correspondence, like ``gama.alignment.Alignment``: numpy in, numpy out."""

    def map_states(self, obs_x: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class AlignmentData:
    """The agent-dim observation trajectories of an alignment task set.

    ``tasks[name] = (self_trajectories, expert_trajectories)``, each a list of float64 arrays
    (T + 1, n_agent_dims); the self and expert lists of a task are unpaired and unaligned.
    """

    pair: str
    self_obs_dim: int
    self_agent_dims: tuple[int, ...]
    self_goal_dims: tuple[int, ...]
    expert_obs_dim: int
    expert_agent_dims: tuple[int, ...]
    expert_goal_dims: tuple[int, ...]
    tasks: Mapping[str, tuple[list[np.ndarray], list[np.ndarray]]]

    @property
    def self_states(self) -> np.ndarray:
        """All self agent-dim observations, stacked (n, dim_x)."""
        return np.concatenate([t for xs, _ in self.tasks.values() for t in xs])

    @property
    def expert_states(self) -> np.ndarray:
        """All expert agent-dim observations, stacked (n, dim_y)."""
        return np.concatenate([t for _, ys in self.tasks.values() for t in ys])


def alignment_data(task_set: Any) -> AlignmentData:
    """Agent-dim trajectories of ``task_set.alignment`` (a ``gama.demos.TaskSet``), with the dims its pair's
    domains declare. Raises ``ValueError`` naming the task when a task has no demonstrations on a side, or naming the
    episode and field where a value is not finite or beyond ``gama.demos.MAX_ABS_VALUE`` (every baseline fits
    through here, so none trains on such data, whatever built the task set)."""
    check_demonstrations(task_set)
    pair = task_set.spec
    dom_x, dom_y = pair.domains
    if len(dom_x.goal_dims) != len(dom_y.goal_dims):
        raise ValueError(
            f"pair {pair.name!r}: self goal dims {dom_x.goal_dims} and expert goal dims {dom_y.goal_dims} differ "
            "in number, so a state map cannot copy the goal across"
        )
    tasks: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    obs_dims = None
    for name, (self_eps, expert_eps) in task_set.alignment.items():
        if not self_eps or not expert_eps:
            raise ValueError(
                f"task set {task_set.pair!r}, alignment task {name!r}: needs at least one self and one expert "
                f"episode (has {len(self_eps)} and {len(expert_eps)}); regenerate it with gama.datasets.make_task_set"
            )
        obs_dims = self_eps[0].observations.shape[1], expert_eps[0].observations.shape[1]
        tasks[name] = (
            [np.asarray(e.observations, dtype=np.float64)[:, list(dom_x.agent_dims)] for e in self_eps],
            [np.asarray(e.observations, dtype=np.float64)[:, list(dom_y.agent_dims)] for e in expert_eps],
        )
    if not tasks:
        raise ValueError(f"task set {task_set.pair!r} has no alignment tasks; a baseline needs at least one")
    return AlignmentData(
        task_set.pair,
        int(obs_dims[0]),
        tuple(dom_x.agent_dims),
        tuple(dom_x.goal_dims),
        int(obs_dims[1]),
        tuple(dom_y.agent_dims),
        tuple(dom_y.goal_dims),
        tasks,
    )


@dataclass(frozen=True)
class Standardizer:
    """Per-dimension z-scoring (constant dims keep scale 1), fitted on a sample of states."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, states: np.ndarray) -> Standardizer:
        std = states.std(axis=0)
        return cls(states.mean(axis=0), np.where(std > 1e-8, std, 1.0))

    def __call__(self, states: np.ndarray) -> np.ndarray:
        return (states - self.mean) / self.scale

    def inverse(self, z: np.ndarray) -> np.ndarray:
        return z * self.scale + self.mean


class FunctionStateMap:
    """A StateMap from a function on self agent dims (batch, n_agent_x) to expert agent dims (batch, n_agent_y).

    ``map_states`` takes self observations (N, obs_dim_x) or one (obs_dim_x,) and returns expert
    observations (N, obs_dim_y) float32: agent entries from the function, goal entries copied.
    """

    def __init__(self, data: AlignmentData, function: Callable[[np.ndarray], np.ndarray], name: str):
        self.pair = data.pair
        self.name = name
        self._data = data
        self._function = function

    def map_states(self, obs_x: np.ndarray) -> np.ndarray:
        d = self._data
        obs = np.asarray(obs_x, dtype=np.float64)
        batch = obs[None] if obs.ndim == 1 else obs
        if batch.ndim != 2 or batch.shape[1] != d.self_obs_dim:
            raise ValueError(
                f"{self.name} state map for {self.pair!r}: obs_x must be self observations of shape "
                f"(N, {d.self_obs_dim}) or ({d.self_obs_dim},), got {obs.shape}"
            )
        out = np.empty((len(batch), d.expert_obs_dim), dtype=np.float32)
        out[:, list(d.expert_agent_dims)] = np.asarray(self._function(batch[:, list(d.self_agent_dims)])).reshape(
            len(batch), len(d.expert_agent_dims)
        )
        out[:, list(d.expert_goal_dims)] = batch[:, list(d.self_goal_dims)]
        return out[0] if obs.ndim == 1 else out
