"""k-pod snakes (snake3, snake4): NerveNet's extension of gym's Swimmer to more pods.

Capsule pods of length 1 (radius 0.1) in a viscous fluid (viscosity 0.1, density 4000): the head has
free x / y slides and an unactuated rotation, every following pod hangs on an actuated hinge (control
+-1, gear 150, range +-100 degrees). Timestep 0.01 with RK4, frame skip 4 (dt = 0.04).

Observation ``qpos[2:] ++ qvel``: the head's angle and the k - 1 joint angles, then the x / y
velocities of the head, its angular velocity and the joint velocities (2k + 2 entries).
Reward ``direction * x-velocity of the head - (0.0003 / k) * ||a||^2`` (k = 3 gives Swimmer's
1e-4), 1000 steps; ``direction = -1`` asks for swimming backwards.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from gama.envs.mjcf import MjcfEnv

__all__ = ["snake_xml", "SnakeEnv", "CTRL_COST"]

TIMESTEP = 0.01
FRAME_SKIP = 4
GEAR = 150.0
JOINT_RANGE_DEGREES = 100.0
CTRL_COST = 0.0003  # divided by the number of pods
RESET_NOISE = 0.1
POD_LENGTH = 1.0  # every capsule's length: the segment a stick figure draws (gama.stick_figures)
HEAD_FRONT = 1.5  # the head capsule runs from x = HEAD_FRONT to HEAD_FRONT - POD_LENGTH in the head's frame


def snake_xml(n_pods: int) -> str:
    """MJCF of a snake with ``n_pods`` capsules of length 1 (the head's front end at x = 1.5, as in Swimmer)."""
    length, tail = f"{POD_LENGTH:g}", f"{HEAD_FRONT - POD_LENGTH:g}"  # "1", "0.5": the numbers Swimmer writes
    pods = ""
    for i in range(1, n_pods):
        pos = f"{tail} 0 0" if i == 1 else f"-{length} 0 0"
        pods += (
            f'<body name="pod{i}" pos="{pos}">'
            f'<geom name="pod{i}" type="capsule" density="1000" fromto="0 0 0 -{length} 0 0" size="0.1"/>'
            f'<joint name="motor{i}" type="hinge" axis="0 0 1" limited="true" '
            f'range="{-JOINT_RANGE_DEGREES} {JOINT_RANGE_DEGREES}"/>'
        )
    pods += "</body>" * (n_pods - 1)
    motors = "".join(
        f'<motor joint="motor{i}" gear="{GEAR}" ctrllimited="true" ctrlrange="-1 1"/>' for i in range(1, n_pods)
    )
    return f"""<mujoco model="snake{n_pods}">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option density="4000" integrator="RK4" timestep="{TIMESTEP}" viscosity="0.1"/>
  <default>
    <geom conaffinity="0" condim="1" contype="0" rgba="0.8 0.6 0.4 1"/>
    <joint armature="0.1"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="100" height="100" rgb1="0 0 0" rgb2="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="30 30" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 1.3" dir="0 0 -1.3" diffuse="1 1 1"/>
    <geom name="floor" type="plane" condim="3" pos="0 0 -0.1" size="40 40 0.1" material="grid"/>
    <body name="head" pos="0 0 0">
      <camera name="track" mode="trackcom" pos="0 -{n_pods + 1} {n_pods + 1}" xyaxes="1 0 0 0 1 1"/>
      <geom name="head" type="capsule" density="1000" fromto="{HEAD_FRONT:g} 0 0 {tail} 0 0" size="0.1"/>
      <joint name="slide_x" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0" pos="0 0 0"/>
      <joint name="head_rotation" type="hinge" axis="0 0 1" pos="0 0 0"/>
      {pods}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
</mujoco>"""


class SnakeEnv(MjcfEnv):
    """A snake of ``n_pods`` pods (3 or more) swimming along x; see the module docstring.

    Args:
        n_pods: number of capsules (the paper's snake3 and snake4).
        direction: +1 rewards swimming towards +x, -1 towards -x.
    """

    def __init__(
        self,
        n_pods: int = 3,
        direction: int = 1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        if not (isinstance(n_pods, int) and n_pods >= 2):
            raise ValueError(f"n_pods must be an integer >= 2, got {n_pods!r}")
        if direction not in (1, -1):
            raise ValueError(f"direction must be +1 (forward) or -1 (backward), got {direction!r}")
        self.n_pods = n_pods
        self.direction = direction
        obs_space = spaces.Box(-np.inf, np.inf, shape=(2 * n_pods + 2,), dtype=np.float64)
        super().__init__(snake_xml(n_pods), FRAME_SKIP, obs_space, render_mode, width, height, camera="track")
        self._start_x = 0.0

    def _observation(self) -> np.ndarray:
        return np.concatenate([self.data.qpos[2:], self.data.qvel])

    def _info(self) -> dict[str, Any]:
        travelled = float(self.direction * (self.data.qpos[0] - self._start_x))
        return {"x_position": float(self.data.qpos[0]), "forward_distance": travelled, "is_success": travelled > 1.0}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        qpos = self.np_random.uniform(-RESET_NOISE, RESET_NOISE, size=self.model.nq)
        qvel = self.np_random.uniform(-RESET_NOISE, RESET_NOISE, size=self.model.nv)
        self.set_state(qpos, qvel)
        self._start_x = float(qpos[0])
        return self._observation(), self._info()

    def step(self, action):
        action = self.validated_action(action)
        x_before = float(self.data.qpos[0])
        self.simulate(action)
        velocity = (float(self.data.qpos[0]) - x_before) / self.dt
        reward = self.direction * velocity - CTRL_COST / self.n_pods * float(np.sum(action**2))
        return self._observation(), reward, False, False, self._info()
