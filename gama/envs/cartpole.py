"""Continuous-force cart-pole swing-up (the expert side of pen<->cart), as the paper's released code defines it.

A cart of mass 0.5 on a track |x| <= 2.4 carries a uniform pole of mass 0.5 and half-length 0.6; a force in
[-20, 20] N pushes the cart; explicit Euler steps of τ = 0.02 s (``tau``; pen<->cart50 steps it at the
pendulum's 0.05 s); g = 9.8. The pole angle θ is 0 upright and
counter-clockwise positive (the pole's tip is at ``x - 2·0.6·sin θ``), as the pendulum's, so the pen<->cart
ground truth keeps angle and angular velocity as they are. Observation ``[x, ẋ, cos θ, sin θ, θ̇]``; reset
from N([0, 0, π, 0], 0.2²) (hanging down); reward ``((cos θ + 1)/2)·cos((x - target)/2.4 · π/2)``; leaving the
track ends the episode with reward -100; 200 steps. ``target`` (0 by default, the paper's task) is where
the cart should balance the pole. ``info["is_success"]``: the pole is within 0.2 rad of upright and the
cart within 0.2 m of the target (read at the last step: the episode ended balanced).

Equations of motion (Lagrangian of a cart and a uniform rod, no friction), with ``c, s = cos θ, sin θ``::

    (M + m) ẍ - m l c θ̈ = F - m l s θ̇²
    -c ẍ + (4/3) l θ̈   = g s
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.error import DependencyNotInstalled

__all__ = ["CartpoleSwingupEnv", "OBSERVATION_LABELS", "ACTION_LABELS"]

OBSERVATION_LABELS = ("x", "x_dot", "cos(theta)", "sin(theta)", "theta_dot")
ACTION_LABELS = ("force",)


class CartpoleSwingupEnv(gym.Env):
    """Swing the pole up from hanging and balance it with the cart at ``target`` (metres from the centre)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    cart_mass = 0.5
    pole_mass = 0.5
    half_length = 0.6
    gravity = 9.8
    max_force = 20.0
    track_limit = 2.4
    crash_reward = -100.0
    success_angle = 0.2  # info["is_success"]: pole within this angle (rad) of upright ...
    success_offset = 0.2  # ... and cart within this distance (m) of the target

    def __init__(self, render_mode: str | None = None, target: float = 0.0, tau: float = 0.02):
        if not (np.isfinite(tau) and 0 < tau <= 0.1):
            raise ValueError(f"tau (the Euler time step, seconds) must be in (0, 0.1], got {tau}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not np.isfinite(target) or abs(target) >= self.track_limit:
            raise ValueError(f"target must be a cart position inside the track (-2.4, 2.4), got {target}")
        self.render_mode = render_mode
        self.target, self.tau = float(target), float(tau)
        self.metadata = {**self.metadata, "render_fps": round(1 / self.tau)}
        self.action_space = gym.spaces.Box(-self.max_force, self.max_force, shape=(1,), dtype=np.float32)
        high = np.array([np.inf, np.inf, 1.0, 1.0, np.inf], dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.state: np.ndarray | None = None  # (x, ẋ, θ, θ̇), θ unwrapped
        self._surface = None

    def accelerations(self, state: np.ndarray, force: float) -> tuple[float, float]:
        """``(ẍ, θ̈)`` at ``state = (x, ẋ, θ, θ̇)`` under ``force`` (the equations in the module docstring)."""
        _, _, theta, theta_dot = state
        m, total, length, g = self.pole_mass, self.cart_mass + self.pole_mass, self.half_length, self.gravity
        c, s = np.cos(theta), np.sin(theta)
        rhs = force - m * length * s * theta_dot**2
        det = total * (4 / 3) * length - m * length * c**2
        x_acc = ((4 / 3) * length * rhs + m * length * c * g * s) / det
        theta_acc = (total * g * s + c * rhs) / det
        return x_acc, theta_acc

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.state = self.np_random.normal(loc=[0.0, 0.0, np.pi, 0.0], scale=0.2)
        return self._observation(), {}

    def step(self, action: np.ndarray):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        force = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -self.max_force, self.max_force))
        x, x_dot, theta, theta_dot = self.state
        x_acc, theta_acc = self.accelerations(self.state, force)
        x, theta = x + self.tau * x_dot, theta + self.tau * theta_dot
        x_dot, theta_dot = x_dot + self.tau * x_acc, theta_dot + self.tau * theta_acc
        self.state = np.array([x, x_dot, theta, theta_dot])
        terminated = bool(abs(x) > self.track_limit)
        if terminated:
            reward = self.crash_reward
        else:
            reward = (np.cos(theta) + 1) / 2 * np.cos((x - self.target) / self.track_limit * np.pi / 2)
        success = (
            not terminated and np.cos(theta) > np.cos(self.success_angle) and abs(x - self.target) < self.success_offset
        )
        return self._observation(), float(reward), terminated, False, {"is_success": bool(success)}

    def _observation(self) -> np.ndarray:
        x, x_dot, theta, theta_dot = self.state
        return np.array([x, x_dot, np.cos(theta), np.sin(theta), theta_dot], dtype=np.float32)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() needs render_mode="rgb_array" at construction')
            return None
        try:
            import pygame
            from pygame import gfxdraw
        except ImportError as error:
            raise DependencyNotInstalled('rendering needs pygame: pip install "gymnasium[classic-control]"') from error
        width, height = 600, 400
        scale = width / (2 * (self.track_limit + 2 * self.half_length))
        if self._surface is None:
            self._surface = pygame.Surface((width, height))
        surface = self._surface
        surface.fill((255, 255, 255))
        x, _, theta, _ = self.state if self.state is not None else (0.0, 0.0, np.pi, 0.0)
        ground = height // 2
        cart_x = width / 2 + x * scale
        gfxdraw.hline(surface, 0, width, ground, (0, 0, 0))
        for edge in (-self.track_limit, self.track_limit):
            gfxdraw.vline(surface, int(width / 2 + edge * scale), ground - 10, ground + 10, (160, 160, 160))
        goal = int(width / 2 + self.target * scale)
        gfxdraw.vline(surface, goal, ground - 5, ground + 5, (40, 160, 40))
        w, h = 50, 30
        cart = [(cart_x - w / 2, ground - h / 2), (cart_x + w / 2, ground - h / 2)]
        cart += [(cart_x + w / 2, ground + h / 2), (cart_x - w / 2, ground + h / 2)]
        gfxdraw.filled_polygon(surface, cart, (0, 0, 0))
        tip = (
            cart_x - 2 * self.half_length * scale * np.sin(theta),
            ground - 2 * self.half_length * scale * np.cos(theta),
        )
        pygame.draw.line(surface, (202, 152, 101), (cart_x, ground), tip, 8)
        gfxdraw.filled_circle(surface, int(cart_x), ground, 4, (129, 132, 203))
        # pygame's y axis points down, which is why "up" above is ground - ...
        return np.transpose(np.array(pygame.surfarray.pixels3d(surface)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        self._surface = None
