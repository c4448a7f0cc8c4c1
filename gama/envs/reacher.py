"""k-link planar reachers (the paper's reach2 / reach3) with reach, push and write tasks.

Physics as in the released code's extension of gym's Reacher: timestep 0.01 with RK4, frame skip 2
(dt = 0.02), motors with gear 200 and control range +-0.5, joints with armature 1 and damping 1, a
target on two +-0.37 slides in a 0.8 x 0.8 arena. The observation is the paper's (appendix,
"Environments and DAIL tasks")::

    (c_1, ..., c_k, thetadot_1, ..., thetadot_k, x_g, y_g)

where ``c_i`` is the (x, y) position of the distal end of link i: the next joint for i < k and the
fingertip for i = k (joint 1 sits at the origin and carries no information). The fingertip-to-goal
vector of gym's Reacher is left out on purpose. Tasks:

* ``reach``: reward ``-||fingertip - goal|| - ||a||^2``; success (``info['is_success']``) when the fingertip ends
  within 0.05.
* ``push``: a block (a square on two slides, a face turned towards the destination) starts at
  ``box_start``; reward ``0.25 * (-d + 100 * [d < 0.05])`` with ``d`` the block's distance to the
  destination; the episode ends (success) when ``d < 0.05``. The block is not observed.
* ``write``: trace ``waypoints`` in order; +100 on reaching the current one (within 0.075), -1 on
  every other step; the current waypoint is shown in the goal slot; ends (success) after the last.

Third-person views (reach2-tp1, reach2-tp2) are :class:`LinearObservation` transforms of the joint
coordinates (:func:`third_person_matrix`); joint velocities and the goal are passed through.

The dynamics-mismatch variant adds isotropic Gaussian noise of standard deviation
``dynamics_noise`` to the arm's joint velocities after every step (the paper's D-R2R expert
domain); ``action_gain`` multiplies actions before the motors clip them (the released code's
variant used 10).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from gama.envs.mjcf import MjcfEnv
from gama.envs.wrappers import LinearObservation

__all__ = [
    "Arm",
    "ARMS",
    "WALL_RADII",
    "WRITE_WAYPOINTS",
    "wall_goals",
    "corner_goals",
    "reacher_xml",
    "ReacherEnv",
    "VIEWS",
    "third_person_matrix",
    "make_third_person_reacher",
]

TIMESTEP = 0.01
FRAME_SKIP = 2
GEAR = 200.0
CTRL_LIMIT = 0.5
TARGET_RANGE = 0.37
ARENA_HALF = 0.4
FINGERTIP_RADIUS = 0.01
REACH_TOLERANCE = 0.05
PUSH_TOLERANCE = 0.05
WRITE_TOLERANCE = 0.075
BOX_HALF = 0.025
WALL_RADII = (0.15, 0.20, 0.25)
WRITE_WAYPOINTS = ((0.1, 0.2), (0.2, 0.1), (0.1, 0.0), (0.15, 0.15), (0.15, 0.05), (0.1, -0.15), (0.2, -0.15))
TASKS = ("reach", "push", "write")


@dataclass(frozen=True)
class Arm:
    """Kinematics of a k-link arm: ``segments[i]`` is the distance from joint i to the end of link i
    (the last one reaches the fingertip); ``limits[i]`` the joint's +- range (None: unlimited)."""

    links: tuple[float, ...]
    fingertip: float
    limits: tuple[float | None, ...]

    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def segments(self) -> tuple[float, ...]:
        return (*self.links[:-1], self.fingertip)


ARMS = {
    2: Arm(links=(0.15, 0.15), fingertip=0.16, limits=(None, 3.0)),
    3: Arm(links=(0.1, 0.1, 0.1), fingertip=0.11, limits=(None, 0.9, 3.0)),
}


def wall_goals(radii: Sequence[float] = WALL_RADII) -> dict[str, tuple[float, float]]:
    """The alignment goals: ``(+-r, 0)`` and ``(0, +-r)`` for each radius, named ``wall-<r>-<e|n|w|s>``."""
    out = {}
    for r in radii:
        for name, (x, y) in {"e": (r, 0.0), "n": (0.0, r), "w": (-r, 0.0), "s": (0.0, -r)}.items():
            out[f"wall-{r:.2f}-{name}"] = (x, y)
    return out


def corner_goals(radii: Sequence[float] = WALL_RADII) -> dict[str, tuple[float, float]]:
    """The target goals, as far from the wall goals as the radius allows: ``(+-r/sqrt2, +-r/sqrt2)``."""
    out = {}
    for r in radii:
        c = r / math.sqrt(2.0)
        for name, (x, y) in {"ne": (c, c), "nw": (-c, c), "sw": (-c, -c), "se": (c, -c)}.items():
            out[f"corner-{r:.2f}-{name}"] = (x, y)
    return out


def _arm_xml(arm: Arm, fingertip_contype: int) -> str:
    xml = ""
    for i, (length, limit) in enumerate(zip(arm.links, arm.limits)):
        pos = "0 0 .01" if i == 0 else f"{arm.links[i - 1]} 0 0"
        joint_range = 'limited="false"' if limit is None else f'limited="true" range="{-limit} {limit}"'
        xml += (
            f'<body name="body{i}" pos="{pos}">'
            f'<joint name="joint{i}" type="hinge" axis="0 0 1" pos="0 0 0" {joint_range}/>'
            f'<geom name="link{i}" type="capsule" fromto="0 0 0 {length} 0 0" size=".01" rgba="0 .4 .6 1"/>'
        )
    xml += (
        f'<body name="fingertip" pos="{arm.fingertip} 0 0"><geom name="fingertip" type="sphere" '
        f'size="{FINGERTIP_RADIUS}" contype="{fingertip_contype}" conaffinity="{fingertip_contype}" '
        'rgba="0 .8 .6 1"/></body>'
    )
    return xml + "</body>" * arm.n_links


def reacher_xml(arm: Arm, box: tuple[tuple[float, float], float] | None = None) -> str:
    """MJCF for ``arm`` in the arena; ``box=((x, y), yaw)`` adds the push task's block on two slides."""
    a = ARENA_HALF
    walls = "".join(
        f'<geom name="side{n}" type="capsule" fromto="{x0} {y0} .01 {x1} {y1} .01" size=".02" rgba=".9 .4 .6 1"/>'
        for n, (x0, y0, x1, y1) in {
            "S": (-a, -a, a, -a),
            "E": (a, -a, a, a),
            "N": (-a, a, a, a),
            "W": (-a, -a, -a, a),
        }.items()
    )
    block = ""
    if box is not None:
        (bx, by), yaw = box
        block = (
            f'<body name="box" pos="{bx} {by} .01">'
            f'<joint name="box_x" type="slide" axis="1 0 0" damping="2" armature="0" limited="false"/>'
            f'<joint name="box_y" type="slide" axis="0 1 0" damping="2" armature="0" limited="false"/>'
            f'<geom name="box" type="box" size="{BOX_HALF} {BOX_HALF} .01" euler="0 0 {yaw}" mass="0.1" '
            'contype="1" conaffinity="1" friction="0 0 0" condim="1" rgba=".3 .3 .9 1"/></body>'
        )
    r = TARGET_RANGE
    motors = "".join(
        f'<motor joint="joint{i}" gear="{GEAR}" ctrllimited="true" ctrlrange="{-CTRL_LIMIT} {CTRL_LIMIT}"/>'
        for i in range(arm.n_links)
    )
    return f"""<mujoco model="reacher{arm.n_links}">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="{TIMESTEP}" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1"/>
    <geom contype="0" conaffinity="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
  </default>
  <worldbody>
    <camera name="top" pos="0 0 1.1" xyaxes="1 0 0 0 1 0"/>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" pos="0 0 0" size="{a + 0.1} {a + 0.1} 10" rgba=".9 .9 .9 1"/>
    {walls}
    <geom name="root" type="cylinder" fromto="0 0 0 0 0 0.02" size=".011" rgba=".9 .4 .6 1"/>
    {_arm_xml(arm, fingertip_contype=int(box is not None))}
    {block}
    <body name="target" pos="0 0 .01">
      <joint name="target_x" type="slide" axis="1 0 0" limited="true" range="{-r} {r}" armature="0" damping="0"/>
      <joint name="target_y" type="slide" axis="0 1 0" limited="true" range="{-r} {r}" armature="0" damping="0"/>
      <geom name="target" type="sphere" size=".009" rgba=".9 .2 .2 1"/>
    </body>
  </worldbody>
  <actuator>
    {motors}
  </actuator>
</mujoco>"""


def _point(value: Any, field: str) -> np.ndarray:
    point = np.asarray(value, dtype=np.float64)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{field} must be a finite (x, y) pair, got {value!r}")
    if np.any(np.abs(point) > TARGET_RANGE):
        raise ValueError(f"{field}={tuple(point)} lies outside the target's reach of +-{TARGET_RANGE}; move it inwards")
    return point


class ReacherEnv(MjcfEnv):
    """A k-link reacher; see the module docstring for the observation, tasks and rewards.

    Args:
        n_links: 2 or 3 (the arms of :data:`ARMS`).
        task: ``"reach"``, ``"push"`` or ``"write"``.
        goal: the reach goal (x, y).
        random_first_joint: start joint 1 uniformly in [-pi, pi] (the alignment tasks' diverse starts);
            otherwise every joint starts within +-0.1 of 0.
        box_start, destination: the push task's block start and destination.
        push_goal_slot: what the push task shows in the goal slot: ``"destination"`` (the paper: the
            goal location is where the block must go) or ``"zero"`` (the released code).
        waypoints: the write task's vertices, in order.
        dynamics_noise: standard deviation of the Gaussian noise added to the arm's joint velocities
            after every step (0: none).
        action_gain: actions are multiplied by this before the motors clip them to +-0.5.
    """

    def __init__(
        self,
        n_links: int = 2,
        task: str = "reach",
        goal: Sequence[float] = (0.15, 0.0),
        random_first_joint: bool = False,
        box_start: Sequence[float] = (0.0, 0.2),
        destination: Sequence[float] = (-0.2, 0.0),
        push_goal_slot: str = "destination",
        waypoints: Sequence[Sequence[float]] = WRITE_WAYPOINTS,
        dynamics_noise: float = 0.0,
        action_gain: float = 1.0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        if n_links not in ARMS:
            raise ValueError(f"n_links must be one of {sorted(ARMS)}, got {n_links!r}")
        if task not in TASKS:
            raise ValueError(f"task must be one of {TASKS}, got {task!r}")
        if push_goal_slot not in ("destination", "zero"):
            raise ValueError(f"push_goal_slot must be 'destination' or 'zero', got {push_goal_slot!r}")
        if not (dynamics_noise >= 0.0 and math.isfinite(dynamics_noise)):
            raise ValueError(f"dynamics_noise must be a finite standard deviation >= 0, got {dynamics_noise!r}")
        if not (action_gain > 0.0 and math.isfinite(action_gain)):
            raise ValueError(f"action_gain must be a finite positive factor, got {action_gain!r}")
        self.arm = ARMS[n_links]
        self.task = task
        self.goal = _point(goal, "goal")
        self.random_first_joint = bool(random_first_joint)
        self.box_start = _point(box_start, "box_start")
        self.destination = _point(destination, "destination")
        self.push_goal_slot = push_goal_slot
        self.waypoints = np.array([_point(w, f"waypoints[{i}]") for i, w in enumerate(waypoints)]).reshape(-1, 2)
        if task == "write" and len(self.waypoints) == 0:
            raise ValueError("waypoints must hold at least one (x, y) vertex for the write task")
        self.dynamics_noise = float(dynamics_noise)
        self.action_gain = float(action_gain)
        box = None
        if task == "push":
            dx, dy = self.destination - self.box_start
            box = (tuple(self.box_start), math.atan2(dy, dx))
        k = n_links
        obs_space = spaces.Box(-np.inf, np.inf, shape=(3 * k + 2,), dtype=np.float64)
        super().__init__(reacher_xml(self.arm, box), FRAME_SKIP, obs_space, render_mode, width, height, camera="top")
        self._body_ids = [self.model.body(f"body{i}").id for i in range(1, k)] + [self.model.body("fingertip").id]
        self._box_qpos = slice(k, k + 2) if task == "push" else slice(0, 0)
        self._target_qpos = slice(self.model.nq - 2, self.model.nq)
        self._waypoint = 0

    # --- state -------------------------------------------------------------------------------------------
    @property
    def fingertip(self) -> np.ndarray:
        return self.data.xpos[self._body_ids[-1], :2].copy()

    @property
    def box(self) -> np.ndarray:
        """The push block's centre (the push task only)."""
        if self.task != "push":
            raise AttributeError("only the push task has a box")
        return self.box_start + self.data.qpos[self._box_qpos]

    @property
    def target(self) -> np.ndarray:
        """What the target marker shows: the reach goal, the push destination or the current waypoint."""
        if self.task == "push":
            return self.destination
        if self.task == "write":
            return self.waypoints[min(self._waypoint, len(self.waypoints) - 1)]
        return self.goal

    def _goal_slot(self) -> np.ndarray:
        if self.task == "push" and self.push_goal_slot == "zero":
            return np.zeros(2)
        return self.target

    def _observation(self) -> np.ndarray:
        k = self.arm.n_links
        coordinates = self.data.xpos[self._body_ids, :2].ravel()
        return np.concatenate([coordinates, self.data.qvel[:k], self._goal_slot()])

    def _show_target(self) -> None:
        self.data.qpos[self._target_qpos] = self.target
        self.data.qvel[self._target_qpos] = 0.0

    # --- gymnasium API -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        k = self.arm.n_links
        qpos = np.zeros(self.model.nq)
        qvel = np.zeros(self.model.nv)
        qpos[:k] = self.np_random.uniform(-0.1, 0.1, size=k)
        if self.random_first_joint:
            qpos[0] = self.np_random.uniform(-math.pi, math.pi)
        qvel[:k] = self.np_random.uniform(-0.005, 0.005, size=k)
        self._waypoint = 0
        qpos[self._target_qpos] = self.target
        self.set_state(qpos, qvel)
        return self._observation(), self._info()

    def step(self, action):
        action = self.validated_action(action)
        self.simulate(np.clip(self.action_gain * action, -CTRL_LIMIT, CTRL_LIMIT))
        if self.dynamics_noise > 0.0:
            k = self.arm.n_links
            self.data.qvel[:k] += self.np_random.normal(0.0, self.dynamics_noise, size=k)
        reward, terminated = self._reward(action)
        self._show_target()
        self.kinematics()
        return self._observation(), reward, terminated, False, self._info()

    def _reward(self, action: np.ndarray) -> tuple[float, bool]:
        if self.task == "push":
            d = float(np.linalg.norm(self.box - self.destination))
            return 0.25 * (-d + 100.0 * (d < PUSH_TOLERANCE)), d < PUSH_TOLERANCE
        if self.task == "write":
            if np.linalg.norm(self.fingertip - self.target) < WRITE_TOLERANCE:
                self._waypoint += 1
                return 100.0, self._waypoint == len(self.waypoints)
            return -1.0, False
        return float(-np.linalg.norm(self.fingertip - self.goal) - np.sum(action**2)), False

    def _info(self) -> dict[str, Any]:
        if self.task == "push":
            d = float(np.linalg.norm(self.box - self.destination))
            return {"distance": d, "box": self.box, "is_success": d < PUSH_TOLERANCE}
        if self.task == "write":
            reached = self._waypoint
            return {"waypoints_reached": reached, "is_success": reached == len(self.waypoints)}
        d = float(np.linalg.norm(self.fingertip - self.goal))
        return {"distance": d, "is_success": d < REACH_TOLERANCE}


VIEWS = ("tp1", "tp2")


def third_person_matrix(view: str, n_links: int = 2, tilt_degrees: float = 30.0) -> np.ndarray:
    """The exact linear map from a reacher's agent dims ``(c_1..c_k, thetadot_1..k)`` to a third person's.

    ``"tp1"``: the arm seen on a viewing plane tilted by ``tilt_degrees`` about the x axis (the paper's
    30 degree planar offset): each joint coordinate is projected orthographically,
    ``(x, y) -> (x, y cos(tilt))``; (1, 1) becomes (1, 0.866) at 30 degrees (the paper's example value
    0.7 corresponds to a tilt of arccos(0.7) = 45.57 degrees). ``"tp2"``: the 180 degree axial offset,
    ``(x, y) -> (-x, -y)``. Joint velocities are joint-level and unchanged in both views.
    """
    if view == "tp1":
        if not 0.0 <= tilt_degrees < 90.0:
            raise ValueError(f"tilt_degrees must lie in [0, 90) for the view to stay invertible, got {tilt_degrees!r}")
        coordinate = np.diag([1.0, math.cos(math.radians(tilt_degrees))])
    elif view == "tp2":
        coordinate = -np.eye(2)
    else:
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
    k = n_links
    matrix = np.zeros((3 * k, 3 * k))
    matrix[: 2 * k, : 2 * k] = np.kron(np.eye(k), coordinate)
    matrix[2 * k :, 2 * k :] = np.eye(k)
    return matrix + 0.0  # no negative zeros in printed matrices


def make_third_person_reacher(view: str = "tp1", tilt_degrees: float = 30.0, **kwargs: Any) -> LinearObservation:
    """A :class:`ReacherEnv` (``kwargs``) observed through :func:`third_person_matrix` on its agent dims;
    the goal slot is passed through."""
    env = ReacherEnv(**kwargs)
    k = env.arm.n_links
    full = np.eye(3 * k + 2)
    full[: 3 * k, : 3 * k] = third_person_matrix(view, k, tilt_degrees)
    return LinearObservation(env, full)
