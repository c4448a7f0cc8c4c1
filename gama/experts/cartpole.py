"""A near-optimal cart-pole swing-up controller: energy shaping (Åström and Furuta, 2000), then LQR.

Swing-up: the pole's energy relative to upright rest, ``E = ½ (4/3) m l² θ̇² + m g l (cos θ - 1)``, changes
as ``dE/dt = m l θ̇ cos θ · a`` with ``a`` the cart's acceleration, so the controller accelerates the cart
by ``sat(k_E (E* - E) sign(θ̇ cos θ))`` and adds a spring-damper ``-k_x (x - target) - k_v ẋ`` that keeps
the cart on the track; the force that produces that acceleration follows from the equations of motion.
Near upright (cos θ above a threshold, |θ̇| small) a discrete-time LQR on the Euler-discretised
linearisation balances the pole with the cart at ``target``. The gains were tuned by random search on
the expected return of 16 seeded episodes (seeds 0-15); the benchmark reports held-out seeds.
:data:`TIME_MATCHED_GAINS` are the gains for the cart-pole stepped at 0.05 s (pen<->cart50).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from gama.envs.cartpole import CartpoleSwingupEnv

__all__ = ["CartpoleExpert", "SwingupGains", "TIME_MATCHED_GAINS"]


@dataclass(frozen=True)
class SwingupGains:
    """Tuned constants of :class:`CartpoleExpert` (units: SI; ``lqr_state_cost`` for ``(x, ẋ, θ, θ̇)``)."""

    energy_gain: float = 9.11
    energy_offset: float = 0.214  # aim slightly above upright rest so the pole arrives, not stalls
    max_acceleration: float = 14.16
    position_gain: float = 3.83
    velocity_gain: float = 4.78
    switch_cos: float = 0.601
    switch_speed: float = 1.312
    lqr_state_cost: tuple[float, float, float, float] = (0.804, 0.0697, 5.447, 0.119)
    lqr_force_cost: float = 5.73e-4


# At τ = 0.05 the swing reaches upright faster than 1.312 rad/s, so the LQR never took over in 7 of 24 episodes;
# with a switch speed of 2.0 all of seeds 0-15 and 1000-1049 end balanced (mean return 177.8 and 177.3).
TIME_MATCHED_GAINS = SwingupGains(switch_speed=2.0)


def _linearisation(env: CartpoleSwingupEnv, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the Euler step ``s' = s + τ f(s, F)`` at upright rest (central differences of f)."""

    def f(state: np.ndarray, force: float) -> np.ndarray:
        x_acc, theta_acc = env.accelerations(state, force)
        return np.array([state[1], x_acc, state[3], theta_acc])

    zero = np.zeros(4)
    jac_state = np.column_stack([(f(e * eps, 0.0) - f(-e * eps, 0.0)) / (2 * eps) for e in np.eye(4)])
    jac_force = ((f(zero, eps) - f(zero, -eps)) / (2 * eps))[:, None]
    return np.eye(4) + env.tau * jac_state, env.tau * jac_force


class CartpoleExpert:
    """Swing up and balance with the cart at ``target`` for :class:`gama.envs.cartpole.CartpoleSwingupEnv`."""

    def __init__(self, target: float = 0.0, gains: SwingupGains = SwingupGains(), tau: float = 0.02):
        self.env = CartpoleSwingupEnv(target=target, tau=tau)  # validates both; supplies the model constants
        self.target, self.gains = float(target), gains
        a, b = _linearisation(self.env)
        q, r = np.diag(gains.lqr_state_cost), np.array([[gains.lqr_force_cost]])
        riccati = scipy.linalg.solve_discrete_are(a, b, q, r)
        self.lqr_gain = np.linalg.solve(r + b.T @ riccati @ b, b.T @ riccati @ a)[0]

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the controller is a deterministic function of the observation."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        x, x_dot, cos, sin, theta_dot = (float(v) for v in observation)
        e, k = self.env, self.gains
        if cos > k.switch_cos and abs(theta_dot) < k.switch_speed:
            force = -self.lqr_gain @ np.array([x - self.target, x_dot, np.arctan2(sin, cos), theta_dot])
        else:
            m, length, g = e.pole_mass, e.half_length, e.gravity
            energy = 0.5 * (4 / 3) * m * length**2 * theta_dot**2 + m * g * length * (cos - 1)
            direction = 1.0 if theta_dot * cos >= 0 else -1.0
            pump = np.clip(
                k.energy_gain * (k.energy_offset - energy) * direction, -k.max_acceleration, k.max_acceleration
            )
            acc = pump - k.position_gain * (x - self.target) - k.velocity_gain * x_dot
            # Force giving cart acceleration `acc`: the x equation with θ̈ from the θ equation.
            theta_acc = (g * sin + cos * acc) / ((4 / 3) * length)
            force = (e.cart_mass + m) * acc - m * length * cos * theta_acc + m * length * sin * theta_dot**2
        return np.array([np.clip(force, -e.max_force, e.max_force)], dtype=np.float32)
