"""A near-optimal pendulum controller: bang-bang energy pumping, then LQR around the target.

Far from the target the controller pumps energy at full torque towards the energy of the pole at rest
at the target (the time-optimal way to swing up under a torque limit); once the state enters the
LQR's quadratic basin it switches to the discrete-time LQR whose cost is the environment's reward
(``angle² + 0.1 θ̇² + 0.001 u²``) around the best holdable equilibrium, with the constant torque
that holds a tilted pole as feed-forward. On ``Pendulum-v1`` (target 0) it averages about -140 per
episode, better than published deep-RL agents (see docs/environments.md).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

from gama.envs.pendulum import PERMUTATION
from gama.envs.wrappers import LinearObservationPolicy, permutation_matrix

__all__ = ["PendulumExpert", "permuted_pendulum_expert"]


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi


class PendulumExpert:
    """Swing-up and hold at ``target`` for :class:`gama.envs.pendulum.PendulumEnv` (observation ``[cos, sin, θ̇]``).

    ``basin`` is the LQR switching level: LQR acts when ``e' S e < basin`` (``S`` the Riccati solution,
    ``e`` the deviation from the equilibrium); 4 was the best of 0.1-100 on 50 episodes.
    """

    def __init__(self, target: float = 0.0, g: float = 10.0, basin: float = 4.0):
        m, length, dt, self.max_torque = 1.0, 1.0, 0.05, 2.0  # Pendulum-v1's constants
        self.omega2, gain = 3 * g / (2 * length), 3 / (m * length**2)  # θ̈ = omega2 sin θ + gain u
        hold = m * g * length / 2  # torque that holds the pole horizontal
        # The rest state with the best reward: angle cost against the torque needed to hold it there.
        self.equilibrium = scipy.optimize.minimize_scalar(
            lambda th: (th - target) ** 2 + 0.001 * (hold * np.sin(th)) ** 2,
            bounds=(target - 0.5, target + 0.5),
            method="bounded",
            options={"xatol": 1e-12},
        ).x
        self.feedforward = -hold * np.sin(self.equilibrium)
        if abs(self.feedforward) > self.max_torque:
            raise ValueError(f"target {target} cannot be held with torque <= {self.max_torque}")
        # Pendulum-v1 integrates semi-implicitly: θ̇' = θ̇ + dt θ̈, θ' = θ + dt θ̇'. Linearise at the equilibrium.
        c = np.cos(self.equilibrium)
        a = np.array([[1 + self.omega2 * c * dt**2, dt], [self.omega2 * c * dt, 1.0]])
        b = np.array([[gain * dt**2], [gain * dt]])
        q, r = np.diag([1.0, 0.1]), np.array([[0.001]])
        self.riccati = scipy.linalg.solve_discrete_are(a, b, q, r)
        self.gain = np.linalg.solve(r + b.T @ self.riccati @ b, b.T @ self.riccati @ a)[0]
        self.target_energy = self.omega2 * (np.cos(self.equilibrium) - 1)
        self.basin = basin

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the controller is a deterministic function of the observation."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        cos, sin, theta_dot = (float(v) for v in observation)
        theta = np.arctan2(sin, cos)
        error = np.array([_wrap(theta - self.equilibrium), theta_dot])
        if error @ self.riccati @ error < self.basin:
            u = self.feedforward - self.gain @ error
        else:  # dE/dt = gain θ̇ u for E = θ̇²/2 + omega2 (cos θ - 1): push along θ̇ to gain, against to lose
            energy = 0.5 * theta_dot**2 + self.omega2 * (cos - 1)
            u = self.max_torque if theta_dot * (self.target_energy - energy) >= 0 else -self.max_torque
        return np.array([np.clip(u, -self.max_torque, self.max_torque)], dtype=np.float32)


def permuted_pendulum_expert(target: float = 0.0, g: float = 10.0) -> LinearObservationPolicy:
    """:class:`PendulumExpert` for the permuted pendulum (observation ``(θ̇, cos θ, sin θ)``)."""
    return LinearObservationPolicy(PendulumExpert(target, g), permutation_matrix(PERMUTATION))
