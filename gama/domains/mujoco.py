"""Registers the MuJoCo domains (reachers, snakes) and their pairs with :mod:`gama.domains` (their gymnasium ids
are registered by :mod:`gama.envs`).

Domains: reach2, reach3, reach2-tp1, reach2-tp2, reach2-noisy, snake3, snake4. Pairs (self first, then
expert): reach2-reach2tp1, reach2-reach2tp2 and reach2-dyn with exact linear ground truths on the agent
dims (the goal is passed through), reach2-reach3 and snake4-snake3 with none (weakly alignable).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gama.domains import Domain, GroundTruth, Pair, register_domain, register_pair
from gama.envs import DYNAMICS_NOISE, ENVIRONMENTS
from gama.envs.reacher import ARMS, corner_goals, third_person_matrix, wall_goals
from gama.errors import UnknownName
from gama.experts.reacher import reacher_expert
from gama.experts.snake import snake_expert
from gama.stick_figures import reacher_arm, snake_chain

__all__ = ["TASK_HORIZON", "reacher_tasks"]

TASK_HORIZON = 500  # push and write


def reacher_tasks() -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """(alignment, target) task tables of every reacher domain: wall goals with diverse starts; corner
    goals, push and write."""
    alignment = {name: {"goal": goal, "random_first_joint": True} for name, goal in wall_goals().items()}
    target: dict[str, dict[str, Any]] = {name: {"goal": goal} for name, goal in corner_goals().items()}
    target["push"] = {"task": "push", "max_episode_steps": TASK_HORIZON}
    target["write"] = {"task": "write", "max_episode_steps": TASK_HORIZON}
    return alignment, target


def _reacher_labels(k: int) -> tuple[str, ...]:
    coordinates = [f"c{i}_{axis}" for i in range(1, k + 1) for axis in "xy"]
    return (*coordinates, *(f"thetadot{i}" for i in range(1, k + 1)), "goal_x", "goal_y")


def _register_reacher(
    name: str,
    env_id: str,
    description: str,
    observation_matrix: np.ndarray | None = None,
) -> None:
    k = ENVIRONMENTS[env_id][2]["n_links"]
    alignment, target = reacher_tasks()
    tasks = {**alignment, **target}

    def expert(task: str):
        if task not in tasks:
            raise UnknownName(f"domain {name!r} has no task {task!r}; choose one of: {', '.join(tasks)}")
        return reacher_expert(tasks[task], k, observation_matrix)

    register_domain(
        Domain(
            name=name,
            env_id=env_id,
            agent_dims=tuple(range(3 * k)),
            goal_dims=(3 * k, 3 * k + 1),
            alignment_tasks=alignment,
            target_tasks=target,
            expert=expert,
            description=description,
            observation_labels=_reacher_labels(k),
            action_labels=tuple(f"torque{i}" for i in range(1, k + 1)),
            stick_figure=reacher_arm(k),
            task_dims=(2 * k - 2, 2 * k - 1, 3 * k, 3 * k + 1),  # c_k (the fingertip) and the goal
        )
    )


def _linear_ground_truth(matrix: np.ndarray, note: str) -> GroundTruth:
    """``f(s) = matrix @ s`` on the agent dims of both reach2 observations; actions map identically."""
    matrix = np.array(matrix, dtype=np.float64)
    matrix.setflags(write=False)
    n = matrix.shape[0]
    width = n + 2  # agent dims then the two goal dims

    def state_map(obs_x: np.ndarray) -> np.ndarray:
        obs_x = np.asarray(obs_x, dtype=np.float64)
        if obs_x.shape[-1] != width:
            raise ValueError(
                f"obs_x must have {width} entries per observation (reach2's layout), got shape {obs_x.shape}"
            )
        return obs_x[..., :n] @ matrix.T

    def action_map(act_y: np.ndarray) -> np.ndarray:
        return np.array(act_y, dtype=np.float64, copy=True)

    return GroundTruth(state_map, tuple(range(n)), action_map, matrix, note)


_register_reacher(
    "reach2",
    "dail/Reacher2-v0",
    "2-link reacher (joint coordinates, no fingertip-goal vector)",
)
_register_reacher(
    "reach3",
    "dail/Reacher3-v0",
    "3-link reacher (joint coordinates, no fingertip-goal vector)",
)
_register_reacher(
    "reach2-tp1",
    "dail/Reacher2ThirdPerson1-v0",
    "reach2 seen from a viewing plane tilted 30 degrees: (x, y) -> (x, y cos 30)",
    third_person_matrix("tp1", 2),
)
_register_reacher(
    "reach2-tp2",
    "dail/Reacher2ThirdPerson2-v0",
    "reach2 seen with a 180 degree axial offset: (x, y) -> (-x, -y)",
    third_person_matrix("tp2", 2),
)
_register_reacher(
    "reach2-noisy",
    "dail/Reacher2Noisy-v0",
    f"reach2 with isotropic Gaussian noise (std {DYNAMICS_NOISE} rad/s) on the joint velocities every step",
)

register_pair(
    Pair(
        "reach2-reach2tp1",
        "reach2",
        "reach2-tp1",
        _linear_ground_truth(
            third_person_matrix("tp1", 2), "joint coordinates projected onto a plane tilted 30 degrees"
        ),
        "viewpoint (V-R2R): reach2 <- reach2 seen in third person, 30 degree planar offset",
    )
)
register_pair(
    Pair(
        "reach2-reach2tp2",
        "reach2",
        "reach2-tp2",
        _linear_ground_truth(third_person_matrix("tp2", 2), "joint coordinates rotated by 180 degrees"),
        "viewpoint (V-R2W): reach2 <- reach2 seen in third person, 180 degree axial offset",
    )
)
register_pair(
    Pair(
        "reach2-dyn",
        "reach2",
        "reach2-noisy",
        _linear_ground_truth(np.eye(3 * ARMS[2].n_links), "identical observations; only the dynamics differ"),
        "dynamics (D-R2R, D-R2P): reach2 <- reach2 with noisy dynamics",
    )
)
register_pair(
    Pair(
        "reach2-reach3",
        "reach2",
        "reach3",
        None,
        "embodiment (E-R2R, E-R2P): reach2 <- reach3; weakly alignable, no ground truth",
    )
)


def _register_snake(n_pods: int) -> None:
    name, env_id = f"snake{n_pods}", f"dail/Snake{n_pods}-v0"
    alignment = {"forward": {"direction": 1}}
    target = {"backward": {"direction": -1}}
    tasks = {**alignment, **target}

    def expert(task: str):
        if task not in tasks:
            raise UnknownName(f"domain {name!r} has no task {task!r}; choose one of: {', '.join(tasks)}")
        return snake_expert(tasks[task], n_pods)

    n = 2 * n_pods + 2
    register_domain(
        Domain(
            name=name,
            env_id=env_id,
            agent_dims=tuple(range(n)),
            goal_dims=(),
            alignment_tasks=alignment,
            target_tasks=target,
            expert=expert,
            description=f"{n_pods}-pod snake (swimmer) in a viscous fluid, rewarded for x-velocity",
            observation_labels=(
                "head_angle",
                *(f"joint{i}" for i in range(1, n_pods)),
                "head_vx",
                "head_vy",
                "head_angular_velocity",
                *(f"joint{i}_velocity" for i in range(1, n_pods)),
            ),
            action_labels=tuple(f"torque{i}" for i in range(1, n_pods)),
            stick_figure=snake_chain(n_pods),
        )
    )


_register_snake(3)
_register_snake(4)
register_pair(
    Pair(
        "snake4-snake3",
        "snake4",
        "snake3",
        None,
        "embodiment: snake4 <- snake3; weakly alignable, no ground truth",
    )
)
