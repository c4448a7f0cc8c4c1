"""A small gymnasium environment around a MuJoCo model built from an MJCF string.

gymnasium's ``MujocoEnv`` only loads models from files; the reachers and snakes here generate their
MJCF (the number of links is a parameter), so this base class compiles the string directly and
renders ``rgb_array`` frames with ``mujoco.Renderer`` (headless with ``MUJOCO_GL=egl`` or ``osmesa``).
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

__all__ = ["MjcfEnv"]


class MjcfEnv(gym.Env):
    """Base class: owns the model and data, steps the physics ``frame_skip`` times per action.

    Subclasses define ``step``, ``reset`` and the observation; they call :meth:`simulate` and
    :meth:`set_state`. The action space is the actuators' control range.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        xml: str,
        frame_skip: int,
        observation_space: spaces.Space,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str | int = -1,
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is not supported; use None or 'rgb_array'")
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.frame_skip = frame_skip
        self.dt = float(self.model.opt.timestep) * frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        low, high = self.model.actuator_ctrlrange.T.astype(np.float32)
        self.action_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.observation_space = observation_space
        self.render_mode = render_mode
        self._render_size = (height, width)
        self._camera = camera
        self._renderer: mujoco.Renderer | None = None

    def simulate(self, ctrl: np.ndarray) -> None:
        """Apply ``ctrl`` and advance the physics by one environment step (``frame_skip`` substeps)."""
        self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self.kinematics()

    def kinematics(self) -> None:
        """Recompute body positions from ``qpos`` (``mj_step`` leaves those of the last substep's start)."""
        mujoco.mj_kinematics(self.model, self.data)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Overwrite positions and velocities and recompute the derived quantities (positions of bodies)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            height, width = self._render_size
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
