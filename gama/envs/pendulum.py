"""The pendulum of the pen<->pen and pen<->cart pairs: gymnasium's ``Pendulum-v1`` system with a target angle.

Observation ``[cos θ, sin θ, θ̇]`` (θ = 0 upright, counter-clockwise positive), torque in [-2, 2],
time step 0.05, episodes of 200 steps, reset θ ~ U[-π, π], θ̇ ~ U[-1, 1]: all exactly ``Pendulum-v1``.
The one addition is the task: the reward ``-(angle(θ - target)² + 0.1 θ̇² + 0.001 u²)`` asks to swing up
and hold the pole at ``target`` (``target = 0`` is ``Pendulum-v1``'s reward, bit for bit). A tilted pole
is held by a constant torque ``(m g l / 2) sin(target)``, so only targets with
``|sin(target)| <= 2 max_torque / (m g l)`` (|target| <= 0.41 rad at g = 10) can be held at all.

The permuted pendulum (the expert side of pen<->pen) is this pendulum seen through
``P = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]``: observation ``(θ̇, cos θ, sin θ)``.
"""

from __future__ import annotations

import numpy as np
from gymnasium.envs.classic_control import pendulum as gym_pendulum

from gama.envs.wrappers import PermuteObservation

__all__ = ["PendulumEnv", "PERMUTATION", "make_permuted_pendulum", "max_target", "OBSERVATION_LABELS"]

OBSERVATION_LABELS = ("cos(theta)", "sin(theta)", "theta_dot")
ACTION_LABELS = ("torque",)
# Entry i of the permuted observation is entry PERMUTATION[i] of the pendulum's: (θ̇, cos θ, sin θ).
PERMUTATION = (2, 0, 1)


def max_target(g: float = 10.0, m: float = 1.0, length: float = 1.0, max_torque: float = 2.0) -> float:
    """The largest |target| angle the torque limit can hold still: ``asin(2 max_torque / (m g l))``."""
    return float(np.arcsin(min(1.0, 2.0 * max_torque / (m * g * length))))


class PendulumEnv(gym_pendulum.PendulumEnv):
    """``Pendulum-v1`` whose reward measures the angle from ``target`` (radians) instead of from upright."""

    def __init__(self, render_mode: str | None = None, g: float = 10.0, target: float = 0.0):
        if not np.isfinite(g) or g <= 0:
            raise ValueError(f"g must be a positive gravity (m/s^2), got {g}")
        super().__init__(render_mode=render_mode, g=g)
        limit = max_target(g, self.m, self.l, self.max_torque)
        if not np.isfinite(target) or abs(target) > limit:
            raise ValueError(
                f"target must be an angle in [-{limit:.4f}, {limit:.4f}] rad (the torque limit cannot hold the "
                f"pole further from upright at g={g}), got {target}"
            )
        self.target = float(target)

    def step(self, action: np.ndarray):
        theta, theta_dot = self.state
        u = np.clip(action, -self.max_torque, self.max_torque)[0]  # as Pendulum-v1 computes it
        observation, _, terminated, truncated, info = super().step(action)
        cost = gym_pendulum.angle_normalize(theta - self.target) ** 2 + 0.1 * theta_dot**2 + 0.001 * u**2
        return observation, -float(cost), terminated, truncated, info


def make_permuted_pendulum(render_mode: str | None = None, g: float = 10.0, target: float = 0.0) -> PermuteObservation:
    """The permuted pendulum: :class:`PendulumEnv` observed as ``(θ̇, cos θ, sin θ)``."""
    return PermuteObservation(PendulumEnv(render_mode=render_mode, g=g, target=target), PERMUTATION)
