"""Running a policy: the :class:`Policy` protocol every controller here follows (experts, cloned policies, GAMA-PA's
composite) and a uniform-random one, one episode of it (:func:`rollout`), and its mean return over seeded episodes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

__all__ = ["Policy", "UniformPolicy", "rollout", "mean_return"]


class Policy(Protocol):
    """A (possibly stateful) controller: ``reset`` at the start of an episode, then ``act``."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: np.ndarray) -> np.ndarray: ...


class UniformPolicy:
    """Actions drawn uniformly from the action box, seeded per episode: the normalised scale's 0."""

    def __init__(self, space: gym.spaces.Box):
        self.low, self.high = space.low, space.high
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.rng.uniform(self.low, self.high).astype(np.float32)


def rollout(env: gym.Env, policy: Policy, seed: int) -> dict[str, Any]:
    """One episode of ``policy`` in ``env`` from ``reset(seed=seed)``: observations (T+1, d), actions, return."""
    policy.reset(seed)
    obs, _ = env.reset(seed=seed)
    observations, actions, total = [obs], [], 0.0
    done = False
    while not done:
        action = np.asarray(policy.act(obs), dtype=np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        actions.append(action)
        total += float(reward)
        done = terminated or truncated
    return {"observations": np.asarray(observations), "actions": np.asarray(actions), "return": total}


def mean_return(env: gym.Env, policy: Policy, seeds: Sequence[int]) -> float:
    """The mean undiscounted return of ``policy`` over one episode per seed (GAMA-PA's evaluation: 5 seeds)."""
    return float(np.mean([rollout(env, policy, int(s))["return"] for s in seeds]))
