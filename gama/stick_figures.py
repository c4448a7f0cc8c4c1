"""Domain states as stick figures read from the observation alone: what the Figure 3 pictures draw (paper, Figure 3
and its appendix's extended one, "MDP Alignment Visualization"; :mod:`gama.mapping_figure` draws them).

Each domain names its drawer in its registration (``Domain.stick_figure``, a function of one observation
returning a :class:`StickFigure`), built here from the observation layout its environment documents:

- reachers (:mod:`gama.envs.reacher`): ``(c_1..c_k, thetadot_1..k, x_g, y_g)``; the arm is the polyline
  origin -> c_1 -> ... -> c_k and the goal a mark. A third-person view's coordinates are drawn as observed
  (what its expert sees), so reach2-tp2's arm is the self arm turned 180 degrees; its goal is passed through
  unturned (the views transform the arm's coordinates only), so a tp2 arm at its goal points away from the dot.
- pendulums (:mod:`gama.envs.pendulum`): ``(cos θ, sin θ, θ̇)``, or ``(θ̇, cos θ, sin θ)`` permuted; θ = 0
  upright, counter-clockwise positive: a pole of length 1 from the pivot to ``(-sin θ, cos θ)``.
- cart-poles (:mod:`gama.envs.cartpole`): ``(x, ẋ, cos θ, sin θ, θ̇)``; the cart at ``(x, 0)``, the pole of
  length ``2 * half_length`` to ``(x - 2 l sin θ, 2 l cos θ)``, the track as scenery.
- snakes (:mod:`gama.envs.snake`): ``qpos[2:] ++ qvel``, i.e. the head's angle, then the k - 1 joint angles
  from the head backwards; the chain of pods, the head's own origin at (0, 0) (its x / y position is not
  observed), from the head's front end through every joint to the tail.

Velocities are not drawn. A mapped observation need not be geometrically consistent (``cos² + sin² ≠ 1``,
links of the wrong length, joints out of range): it is drawn as given (a pole of length ``|(cos, sin)|``, a
link between whatever coordinates the map produced), since that is what the map says the state is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gama.envs import cartpole, snake
from gama.envs.reacher import ARENA_HALF

__all__ = ["StickFigure", "reacher_arm", "pendulum_pole", "cart_pole", "snake_chain", "PENDULUM_LENGTH"]

PENDULUM_LENGTH = 1.0  # gymnasium's Pendulum-v1 rod (its ``l``)
# Every snake's view, (xmin, xmax, ymin, ymax) in the head's frame: one scale for snake3 and snake4; a straight
# snake4 spans x in [-2.5, 1.5], and a swimmer's wiggle stays within |y| < 2.5.
SNAKE_VIEW = (-3.8, 3.8, -2.5, 2.5)


@dataclass(frozen=True)
class StickFigure:
    """One state as lines in the plane.

    ``body``: the agent's polylines, each (n, 2); ``marks``: points (m, 2) such as a reacher's goal;
    ``scenery``: fixed context (a track), each (n, 2); ``extent``: ``(xmin, xmax, ymin, ymax)``, the view every
    state of the domain fits in when it is geometrically consistent (the same for every cell of a row).
    """

    body: tuple[np.ndarray, ...]
    marks: np.ndarray
    extent: tuple[float, float, float, float]
    scenery: tuple[np.ndarray, ...] = field(default=())

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the body and the marks."""
        points = np.concatenate([*self.body, self.marks.reshape(-1, 2)])
        return (*map(float, (points[:, 0].min(), points[:, 0].max(), points[:, 1].min(), points[:, 1].max())),)


Drawer = Callable[[np.ndarray], StickFigure]


def _observation(obs: np.ndarray, width: int, what: str) -> np.ndarray:
    obs = np.asarray(obs, dtype=np.float64)
    if obs.shape != (width,):
        raise ValueError(f"a {what} stick figure needs one observation of {width} entries, got shape {obs.shape}")
    return obs


def reacher_arm(n_links: int) -> Drawer:
    """The k-link reacher's arm (origin -> c_1 -> ... -> c_k) and its goal mark."""

    def draw(obs: np.ndarray) -> StickFigure:
        obs = _observation(obs, 3 * n_links + 2, f"{n_links}-link reacher")
        arm = np.concatenate([np.zeros((1, 2)), obs[: 2 * n_links].reshape(n_links, 2)])
        a = ARENA_HALF
        axes = (np.array([[-a, 0.0], [a, 0.0]]), np.array([[0.0, -a], [0.0, a]]))  # through the shoulder
        return StickFigure((arm,), obs[3 * n_links :].reshape(1, 2), (-a, a, -a, a), axes)

    return draw


def pendulum_pole(cos_index: int, sin_index: int) -> Drawer:
    """A pendulum whose observation holds cos θ and sin θ at these entries (of 3)."""

    def draw(obs: np.ndarray) -> StickFigure:
        obs = _observation(obs, 3, "pendulum")
        tip = PENDULUM_LENGTH * np.array([-obs[sin_index], obs[cos_index]])
        r = 1.25 * PENDULUM_LENGTH
        return StickFigure((np.stack([np.zeros(2), tip]),), np.zeros((1, 2)), (-r, r, -r, r))

    return draw


def cart_pole(obs: np.ndarray) -> StickFigure:
    """The cart-pole swing-up: the cart (a box around ``(x, 0)``), the pole from it, the track."""
    x, _, cos, sin, _ = _observation(obs, 5, "cart-pole")
    pole = 2 * cartpole.CartpoleSwingupEnv.half_length
    track = cartpole.CartpoleSwingupEnv.track_limit
    w, h = 0.25, 0.12  # the drawn cart's half-width and half-height (m)
    box = np.array([[x - w, -h], [x + w, -h], [x + w, h], [x - w, h], [x - w, -h]])
    rod = np.array([[x, 0.0], [x - pole * sin, pole * cos]])
    # the track and a hanging or upright pole; a pole tipped beyond a track end leaves the view (and says so)
    return StickFigure(
        (rod, box),
        np.array([[x, 0.0]]),
        (-track - 0.2, track + 0.2, -pole - 0.15, pole + 0.15),
        (np.array([[-track, -h], [track, -h]]),),
    )


def snake_chain(n_pods: int) -> Drawer:
    """The n-pod snake: head front, every joint, tail, in the head's frame origin (see the module docstring)."""

    def draw(obs: np.ndarray) -> StickFigure:
        obs = _observation(obs, 2 * n_pods + 2, f"{n_pods}-pod snake")
        heading = np.cumsum(obs[:n_pods])  # the head's angle, then each pod's (joint angles add up)
        front = snake.HEAD_FRONT * np.array([np.cos(heading[0]), np.sin(heading[0])])
        first_joint = (snake.HEAD_FRONT - snake.POD_LENGTH) * front / snake.HEAD_FRONT
        backwards = -snake.POD_LENGTH * np.stack([np.cos(heading[1:]), np.sin(heading[1:])], axis=1)
        chain = np.concatenate([front[None], first_joint + np.cumsum(np.concatenate([[np.zeros(2)], backwards]), 0)])
        return StickFigure((chain,), chain[:1], SNAKE_VIEW)

    return draw
