"""The transfer baselines' time-step-wise proxy reward (paper, appendix "Baseline Implementation Details",
"Transfer Learning") and one environment over several target tasks, so that one goal-conditioned policy learns
them all.

A baseline's learned state map ``f: self observations -> expert observations`` places the agent's state where the
expert-domain target demonstrations live; :class:`ComparisonSpace` restricts both to the expert's agent dims (the
goal is copied by every map, so it carries no signal) and divides each dim by the demonstration states' spread, so
that positions and joint velocities count alike. :class:`ProxyReward` then pays, at step ``t``, minus the distance
between the embedded agent state and the demonstration state at step ``t``. :class:`MultiTaskEnv` draws a task
per episode from its seeded generator; wrap each task's env first (``ProxyReward`` with that task's
demonstrations, or nothing for the env's own reward), then join them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from gama.baselines.common import Standardizer

__all__ = ["ComparisonSpace", "ProxyReward", "MultiTaskEnv"]


@dataclass(frozen=True)
class ComparisonSpace:
    """Where agent and demonstration states are compared: ``map_states`` (self observations -> expert
    observations, a baseline's state map), then the expert observation's ``dims``, z-scored by ``scale``."""

    map_states: Callable[[np.ndarray], np.ndarray]
    dims: tuple[int, ...]
    scale: Standardizer

    @classmethod
    def fit(
        cls, map_states: Callable[[np.ndarray], np.ndarray], expert_states: Sequence[np.ndarray], dims: Sequence[int]
    ) -> ComparisonSpace:
        """Scale each of ``dims`` by its spread over every state of ``expert_states`` (the demonstrations the
        reward follows, arrays (T + 1, expert obs dim)); a constant dim keeps scale 1."""
        dims = tuple(int(d) for d in dims)
        return cls(map_states, dims, Standardizer.fit(np.concatenate([s[:, list(dims)] for s in expert_states])))

    def expert(self, states: np.ndarray) -> np.ndarray:
        """Expert observations (..., expert obs dim) in the comparison space."""
        return self.scale(np.asarray(states, dtype=np.float64)[..., list(self.dims)])

    def embed(self, observations: np.ndarray) -> np.ndarray:
        """Self observations (..., self obs dim) in the comparison space, through the state map."""
        return self.expert(self.map_states(observations))


class ProxyReward(gym.Wrapper):
    """Replaces the reward of step ``t`` (``t = 1`` for the first ``step``) by ``-min_i ||embed(o_t) - d_i[t]||``:
    ``o_t`` the observation the step leads to, ``d_i[t]`` demonstration ``i``'s state at step ``t`` in the same
    space (its last state once ``t`` passes its end).

    With several demonstrations the nearest one counts at each step (decision, docs/dail-baselines.md): the
    reward is deterministic, at most 0, and exactly 0 along any one demonstration, so reproducing a demonstration
    scores best. (The paper averages squared distances over the demonstrations, which is best at their mean
    state, a state no demonstration need visit; one demonstration drawn per episode would be a target the policy
    cannot see.) The distance is the l2 norm, not its square, as the reacher's own reward ``-||fingertip - goal||``.

    Args:
        env: the self-domain environment of one task.
        embed: self observations (n, obs dim) -> (n, m) comparison-space points (:meth:`ComparisonSpace.embed`).
        demonstrations: arrays (T_i + 1, m), the task's demonstrations already in that space.
    """

    def __init__(self, env: gym.Env, embed: Callable[[np.ndarray], np.ndarray], demonstrations: Sequence[np.ndarray]):
        super().__init__(env)
        if not demonstrations:
            raise ValueError("ProxyReward needs at least one demonstration to follow")
        shapes = {np.shape(d)[1:] for d in demonstrations}
        if len(shapes) != 1 or len(next(iter(shapes))) != 1:
            raise ValueError(
                f"demonstrations must be (T + 1, m) arrays of one width m, got shapes "
                f"{[np.shape(d) for d in demonstrations]}"
            )
        horizon = max(len(d) for d in demonstrations)
        # (T_max + 1, n_demos, m), each demonstration held at its last state past its end
        self.demonstrations = np.stack(
            [np.concatenate([d, np.repeat(d[-1:], horizon - len(d), axis=0)]) for d in map(np.asarray, demonstrations)],
            axis=1,
        )
        self.embed = embed
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.t = 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        self.t += 1
        reference = self.demonstrations[min(self.t, len(self.demonstrations) - 1)]
        point = np.asarray(self.embed(np.asarray(obs)[None]), dtype=np.float64).reshape(1, -1)
        return obs, -float(np.linalg.norm(reference - point, axis=1).min()), terminated, truncated, info


class MultiTaskEnv(gym.Env):
    """One env over several tasks' envs (same observation and action spaces): each ``reset`` draws a task
    uniformly from ``np_random`` (seeded by ``reset(seed=...)``, as gymnasium's envs are), then resets that task's
    env from a seed drawn from the same generator, so the seed of the first reset fixes every later episode.
    The current task is ``task`` and ``info["task"]`` of the reset."""

    def __init__(self, envs: Mapping[str, gym.Env]):
        if not envs:
            raise ValueError("MultiTaskEnv needs at least one task's env")
        self.envs = dict(envs)
        self.tasks = list(self.envs)
        first = self.envs[self.tasks[0]]
        for name, env in self.envs.items():
            if env.observation_space != first.observation_space or env.action_space != first.action_space:
                raise ValueError(
                    f"task {name!r}: its observation and action spaces differ from task "
                    f"{self.tasks[0]!r}'s; one policy needs one layout"
                )
        self.observation_space, self.action_space = first.observation_space, first.action_space
        self.task: str | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.task = self.tasks[int(self.np_random.integers(len(self.tasks)))]
        obs, info = self.envs[self.task].reset(seed=int(self.np_random.integers(2**31)), options=options)
        return obs, {**info, "task": self.task}

    def step(self, action):
        if self.task is None:
            raise gym.error.ResetNeeded("MultiTaskEnv: call reset() before step()")
        return self.envs[self.task].step(action)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
