"""Operational-space experts for the k-link reachers: reach, push and write, from the observation alone.

Every expert is a resolved-rate controller on the fingertip: a saturated P law gives the fingertip
velocity ``v = clip(kp (p* - p), v_max)``, damped least squares turns it into joint velocities
``qdot* = J^T (J J^T + lambda^2 I)^-1 v`` (plus, for redundant arms, a null-space pull of the joints
towards their middle), and a velocity servo ``a = kv (qdot* - qdot)`` drives the motors. The joint
angles come from the observed joint coordinates, so the experts see exactly what a learner sees; a
third-person expert first undoes its view's (known, linear) observation map.

* reach: ``p*`` is the goal slot.
* push: the block is not observed, but it starts at a known place and moves only when pushed: go
  around to behind it (opposite the destination), then push along the line to the destination.
* write: head for the waypoint in the goal slot at full speed, without slowing down at vertices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gama.envs.reacher import ARMS, BOX_HALF, CTRL_LIMIT, FINGERTIP_RADIUS, Arm

__all__ = ["Gains", "joint_angles", "jacobian", "ReachExpert", "PushExpert", "WriteExpert", "reacher_expert"]


@dataclass(frozen=True)
class Gains:
    """Controller gains: fingertip P gain (1/s), speed cap (m/s), velocity-servo gain, DLS damping (m)."""

    kp: float = 6.0
    v_max: float = 1.0
    kv: float = 0.15
    damping: float = 0.03
    null_gain: float = 2.0


def joint_angles(coordinates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relative joint angles and absolute link angles of a planar chain from its link end points (k, 2)."""
    points = np.vstack([np.zeros(2), coordinates])
    steps = np.diff(points, axis=0)
    absolute = np.arctan2(steps[:, 1], steps[:, 0])
    relative = np.diff(np.concatenate([[0.0], absolute]))
    return (relative + math.pi) % (2 * math.pi) - math.pi, absolute


def jacobian(arm: Arm, absolute: np.ndarray) -> np.ndarray:
    """d fingertip / d joint angles (2 x k) at absolute link angles ``absolute``."""
    segments = np.asarray(arm.segments)
    columns = np.stack([-segments * np.sin(absolute), segments * np.cos(absolute)])  # d p / d phi_i
    return np.cumsum(columns[:, ::-1], axis=1)[:, ::-1]  # joint j moves every link i >= j


class _FingertipController:
    """Shared machinery: read the observation, servo the fingertip towards a point."""

    def __init__(self, n_links: int = 2, observation_matrix: np.ndarray | None = None, gains: Gains = Gains()):
        self.arm = ARMS[n_links]
        self.gains = gains
        self.observation_matrix = None if observation_matrix is None else np.asarray(observation_matrix, dtype=float)

    def reset(self, seed: int | None = None) -> None:
        """The controllers are deterministic; subclasses reset their phase."""

    def _read(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        k = self.arm.n_links
        obs = np.asarray(observation, dtype=np.float64)
        agent = obs[: 3 * k]
        if self.observation_matrix is not None:
            agent = np.linalg.solve(self.observation_matrix, agent)
        coordinates = agent[: 2 * k].reshape(k, 2)
        return coordinates, agent[2 * k :], obs[3 * k : 3 * k + 2], coordinates[-1]

    def _servo(self, coordinates: np.ndarray, qdot: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        g = self.gains
        relative, absolute = joint_angles(coordinates)
        jac = jacobian(self.arm, absolute)
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + g.damping**2 * np.eye(2))
        qdot_target = pinv @ velocity
        if self.arm.n_links > 2:  # redundant: pull limited joints towards the middle of their range
            centre = np.array([0.0 if limit is None else -relative[i] for i, limit in enumerate(self.arm.limits)])
            qdot_target += (np.eye(self.arm.n_links) - pinv @ jac) @ (g.null_gain * centre)
        return np.clip(g.kv * (qdot_target - qdot), -CTRL_LIMIT, CTRL_LIMIT).astype(np.float32)

    def _towards(self, tip: np.ndarray, point: np.ndarray, v_max: float | None = None) -> np.ndarray:
        velocity = self.gains.kp * (point - tip)
        cap = self.gains.v_max if v_max is None else v_max
        speed = np.linalg.norm(velocity)
        return velocity if speed <= cap else velocity * (cap / speed)


class ReachExpert(_FingertipController):
    """Drive the fingertip to the goal shown in the observation."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        coordinates, qdot, goal, tip = self._read(observation)
        return self._servo(coordinates, qdot, self._towards(tip, goal))


class WriteExpert(_FingertipController):
    """Head for the waypoint shown in the goal slot at full speed (it advances within 0.075)."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        coordinates, qdot, waypoint, tip = self._read(observation)
        direction = waypoint - tip
        velocity = self.gains.v_max * direction / max(np.linalg.norm(direction), 1e-9)
        return self._servo(coordinates, qdot, velocity)


class PushExpert(_FingertipController):
    """Go behind the (unobserved) block, then push it along the straight line to the destination."""

    def __init__(
        self,
        n_links: int = 2,
        observation_matrix: np.ndarray | None = None,
        gains: Gains = Gains(),
        box_start: tuple[float, float] = (0.0, 0.2),
        destination: tuple[float, float] = (-0.2, 0.0),
        push_speed: float = 0.25,
    ):
        super().__init__(n_links, observation_matrix, gains)
        start, end = np.asarray(box_start, dtype=float), np.asarray(destination, dtype=float)
        self.direction = (end - start) / np.linalg.norm(end - start)
        contact = BOX_HALF + FINGERTIP_RADIUS
        self.staging = start - (contact + 0.03) * self.direction
        self.finish = end - (contact - 0.01) * self.direction
        self.push_speed = push_speed
        self.pushing = False

    def reset(self, seed: int | None = None) -> None:
        self.pushing = False

    def act(self, observation: np.ndarray) -> np.ndarray:
        coordinates, qdot, _, tip = self._read(observation)
        if not self.pushing and np.linalg.norm(tip - self.staging) < 0.01:
            self.pushing = True
        if self.pushing:
            # a carrot on the push line just ahead of the fingertip keeps it on the line
            along = float(np.dot(tip - self.staging, self.direction))
            carrot = self.staging + min(along + 0.03, np.linalg.norm(self.finish - self.staging)) * self.direction
            velocity = self._towards(tip, carrot, self.push_speed)
        else:
            velocity = self._towards(tip, self.staging)
        return self._servo(coordinates, qdot, velocity)


def reacher_expert(task_kwargs: dict, n_links: int = 2, observation_matrix: np.ndarray | None = None):
    """The expert for one task of a reacher domain (``task_kwargs`` as in the domain's task table)."""
    task = task_kwargs.get("task", "reach")
    if task == "push":
        return PushExpert(
            n_links,
            observation_matrix,
            box_start=tuple(task_kwargs.get("box_start", (0.0, 0.2))),
            destination=tuple(task_kwargs.get("destination", (-0.2, 0.0))),
        )
    if task == "write":
        return WriteExpert(n_links, observation_matrix)
    return ReachExpert(n_links, observation_matrix)
