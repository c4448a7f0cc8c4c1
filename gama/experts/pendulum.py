"""A near-optimal pendulum controller: value iteration on a grid of the pendulum's two-dimensional state.

The pendulum's state ``(θ, θ̇)`` is small enough to solve by dynamic programming: backward induction of
the environment's own reward and dynamics (:class:`gama.envs.pendulum.PendulumEnv`, including the
speed clip) on a ``θ × θ̇`` grid with bilinear interpolation gives the value of having ``horizon`` steps
to go; the controller then picks, at the true continuous state, the torque that maximises reward plus
the interpolated value of the true next state. With ``horizon`` past the swing-up time the greedy policy
no longer depends on the step, so it is stationary (a function of the observation, as imitation needs).
On ``Pendulum-v1`` (target 0) it averages about -130 per episode, better than published deep-RL agents
and within a few percent of a grid four times finer (benchmarks/experts.py, docs/environments.md).
"""

from __future__ import annotations

import functools

import numpy as np

from gama.envs.pendulum import PERMUTATION, PendulumEnv
from gama.envs.wrappers import permutation_matrix
from gama.experts.linear import LinearObservationPolicy

__all__ = ["PendulumValueTable", "PendulumExpert", "permuted_pendulum_expert"]


class PendulumValueTable:
    """Value of ``horizon`` steps to go on a periodic ``n_theta × n_speed`` grid, by value iteration over
    ``n_actions`` evenly spaced torques (the environment's exact reward and semi-implicit Euler step)."""

    def __init__(
        self,
        target: float,
        g: float = 10.0,
        n_theta: int = 128,
        n_speed: int = 81,
        n_actions: int = 11,
        horizon: int = 100,
    ):
        env = PendulumEnv(g=g, target=target)  # validates target and g; supplies the constants
        self.target, self.g, self.dt = env.target, env.g, env.dt
        self.max_speed, self.max_torque, self.m, self.length = env.max_speed, env.max_torque, env.m, env.l
        self.n_theta, self.n_speed = n_theta, n_speed
        theta = np.linspace(-np.pi, np.pi, n_theta, endpoint=False)
        speed = np.linspace(-self.max_speed, self.max_speed, n_speed)
        theta, speed = (a.ravel()[:, None] for a in np.meshgrid(theta, speed, indexing="ij"))
        actions = np.linspace(-self.max_torque, self.max_torque, n_actions)[None, :]
        rewards, corners, weights = self.model(theta, speed, actions)
        values = np.zeros(n_theta * n_speed)
        for _ in range(horizon):
            values = (rewards + (weights * values[corners]).sum(axis=-1)).max(axis=1)
        self.values = values

    def model(self, theta: np.ndarray, speed: np.ndarray, torque: np.ndarray):
        """Reward of ``(θ, θ̇, u)`` and the grid corners and weights that interpolate at the next state."""
        error = (theta - self.target + np.pi) % (2 * np.pi) - np.pi
        reward = -(error**2 + 0.1 * speed**2 + 0.001 * torque**2)
        acceleration = 3 * self.g / (2 * self.length) * np.sin(theta) + 3.0 / (self.m * self.length**2) * torque
        new_speed = np.clip(speed + acceleration * self.dt, -self.max_speed, self.max_speed)
        new_theta = theta + new_speed * self.dt
        ti = ((new_theta + np.pi) % (2 * np.pi)) / (2 * np.pi) * self.n_theta
        si = np.clip(
            (new_speed + self.max_speed) / (2 * self.max_speed) * (self.n_speed - 1), 0, self.n_speed - 1 - 1e-9
        )
        t0, s0 = np.floor(ti).astype(int), np.floor(si).astype(int)
        wt, ws = ti - t0, si - s0
        t0, t1 = t0 % self.n_theta * self.n_speed, (t0 + 1) % self.n_theta * self.n_speed
        corners = np.stack([t0 + s0, t0 + s0 + 1, t1 + s0, t1 + s0 + 1], axis=-1)
        weights = np.stack([(1 - wt) * (1 - ws), (1 - wt) * ws, wt * (1 - ws), wt * ws], axis=-1)
        return reward, corners, weights

    def q_values(self, theta: float, speed: float, torques: np.ndarray) -> np.ndarray:
        """Reward plus interpolated value of the next state, for each torque, at one continuous state."""
        reward, corners, weights = self.model(np.array([theta]), np.array([speed]), torques)
        return reward + (weights * self.values[corners]).sum(axis=-1)


@functools.lru_cache(maxsize=32)
def _table(target: float, g: float, n_theta: int, n_speed: int, n_actions: int, horizon: int) -> PendulumValueTable:
    return PendulumValueTable(target, g, n_theta, n_speed, n_actions, horizon)


class PendulumExpert:
    """Swing up and hold at ``target`` for :class:`gama.envs.pendulum.PendulumEnv` (observation ``[cos, sin, θ̇]``).

    The default grid (128 × 81, 11 torques, 100 steps) takes about a second to solve and is cached per task;
    ``lookahead`` torques (finer than the grid's) are compared at each step.
    """

    def __init__(
        self,
        target: float = 0.0,
        g: float = 10.0,
        n_theta: int = 128,
        n_speed: int = 81,
        n_actions: int = 11,
        horizon: int = 100,
        lookahead: int = 81,
    ):
        self.table = _table(float(target), float(g), n_theta, n_speed, n_actions, horizon)
        self.torques = np.linspace(-self.table.max_torque, self.table.max_torque, lookahead)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the controller is a deterministic function of the observation."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        cos, sin, speed = (float(v) for v in observation)
        q = self.table.q_values(np.arctan2(sin, cos), speed, self.torques)
        return np.array([self.torques[int(np.argmax(q))]], dtype=np.float32)


def permuted_pendulum_expert(target: float = 0.0, g: float = 10.0) -> LinearObservationPolicy:
    """:class:`PendulumExpert` for the permuted pendulum (observation ``(θ̇, cos θ, sin θ)``)."""
    return LinearObservationPolicy(PendulumExpert(target, g), permutation_matrix(PERMUTATION))
