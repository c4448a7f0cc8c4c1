"""Continuous domains of the paper, as gymnasium environments under the ``dail/`` namespace.

Registration is data, as gymnasium's own: each id names its class by ``"module:Class"``, so importing this
package (``import gama`` does) registers every id without importing an environment class, an expert or torch.
``gymnasium.make("dail/Pendulum-v0")`` after ``import gama``, or ``gymnasium.make("gama:dail/Pendulum-v0")``
alone, then works. The domains built on these ids (tasks, experts, pairs) live in :mod:`gama.domains`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

__all__ = ["ENVIRONMENTS", "CLASSIC_HORIZON", "REACHER_HORIZON", "SNAKE_HORIZON", "DYNAMICS_NOISE"]

CLASSIC_HORIZON = 200  # pendulum and cart-pole (the released code's episode length)
REACHER_HORIZON = 60  # reach tasks; push and write set their own (gama.domains.mujoco.TASK_HORIZON)
SNAKE_HORIZON = 1000
DYNAMICS_NOISE = 0.5  # rad/s per step on the expert's joint velocities (reach2-noisy)

_REACHER = "gama.envs.reacher:ReacherEnv"
_THIRD_PERSON = "gama.envs.reacher:make_third_person_reacher"
_SNAKE = "gama.envs.snake:SnakeEnv"

# id -> (entry point, max_episode_steps, keyword arguments)
ENVIRONMENTS: dict[str, tuple[str, int, dict[str, Any]]] = {
    "dail/Pendulum-v0": ("gama.envs.pendulum:PendulumEnv", CLASSIC_HORIZON, {}),
    "dail/PermutedPendulum-v0": ("gama.envs.pendulum:make_permuted_pendulum", CLASSIC_HORIZON, {}),
    "dail/CartpoleSwingup-v0": ("gama.envs.cartpole:CartpoleSwingupEnv", CLASSIC_HORIZON, {}),
    "dail/CartpoleSwingup50-v0": ("gama.envs.cartpole:CartpoleSwingupEnv", CLASSIC_HORIZON, {"tau": 0.05}),
    "dail/Reacher2-v0": (_REACHER, REACHER_HORIZON, {"n_links": 2}),
    "dail/Reacher3-v0": (_REACHER, REACHER_HORIZON, {"n_links": 3}),
    "dail/Reacher2ThirdPerson1-v0": (_THIRD_PERSON, REACHER_HORIZON, {"view": "tp1", "n_links": 2}),
    "dail/Reacher2ThirdPerson2-v0": (_THIRD_PERSON, REACHER_HORIZON, {"view": "tp2", "n_links": 2}),
    "dail/Reacher2Noisy-v0": (_REACHER, REACHER_HORIZON, {"n_links": 2, "dynamics_noise": DYNAMICS_NOISE}),
    "dail/Snake3-v0": (_SNAKE, SNAKE_HORIZON, {"n_pods": 3}),
    "dail/Snake4-v0": (_SNAKE, SNAKE_HORIZON, {"n_pods": 4}),
}

for _id, (_entry_point, _steps, _kwargs) in ENVIRONMENTS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point=_entry_point, max_episode_steps=_steps, kwargs=dict(_kwargs))
