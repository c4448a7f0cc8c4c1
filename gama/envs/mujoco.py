"""Registers the MuJoCo domains (reachers, snakes) and their pairs with gymnasium and :mod:`gama.domains`.

Domains: reach2, reach3, reach2-tp1, reach2-tp2, reach2-noisy, snake3, snake4. Pairs (self first, then
expert): reach2-reach2tp1, reach2-reach2tp2 and reach2-dyn with exact linear ground truths on the agent
dims (the goal is passed through), reach2-reach3 and snake4-snake3 with none (weakly alignable).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from gama.domains import Domain, GroundTruth, Pair, register_domain, register_pair
from gama.envs.reacher import ARMS, corner_goals, third_person_matrix, wall_goals
from gama.experts.reacher import reacher_expert

__all__ = ["REACHER_HORIZON", "TASK_HORIZON", "DYNAMICS_NOISE", "reacher_tasks"]

REACHER_HORIZON = 60
TASK_HORIZON = 500  # push and write
DYNAMICS_NOISE = 0.5  # rad/s per step on the expert's joint velocities (reach2-noisy)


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
    entry_point: str,
    kwargs: Mapping[str, Any],
    description: str,
    observation_matrix: np.ndarray | None = None,
) -> None:
    k = kwargs["n_links"]
    gym.register(env_id, entry_point=entry_point, max_episode_steps=REACHER_HORIZON, kwargs=dict(kwargs))
    alignment, target = reacher_tasks()
    tasks = {**alignment, **target}

    def expert(task: str):
        if task not in tasks:
            raise KeyError(f"domain {name!r} has no task {task!r}; choose one of: {', '.join(tasks)}")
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


REACHER_ENTRY = "gama.envs.reacher:ReacherEnv"
THIRD_PERSON_ENTRY = "gama.envs.reacher:make_third_person_reacher"

_register_reacher(
    "reach2",
    "dail/Reacher2-v0",
    REACHER_ENTRY,
    {"n_links": 2},
    "2-link reacher (joint coordinates, no fingertip-goal vector)",
)
_register_reacher(
    "reach3",
    "dail/Reacher3-v0",
    REACHER_ENTRY,
    {"n_links": 3},
    "3-link reacher (joint coordinates, no fingertip-goal vector)",
)
_register_reacher(
    "reach2-tp1",
    "dail/Reacher2ThirdPerson1-v0",
    THIRD_PERSON_ENTRY,
    {"view": "tp1", "n_links": 2},
    "reach2 seen from a viewing plane tilted 30 degrees: (x, y) -> (x, y cos 30)",
    third_person_matrix("tp1", 2),
)
_register_reacher(
    "reach2-tp2",
    "dail/Reacher2ThirdPerson2-v0",
    THIRD_PERSON_ENTRY,
    {"view": "tp2", "n_links": 2},
    "reach2 seen with a 180 degree axial offset: (x, y) -> (-x, -y)",
    third_person_matrix("tp2", 2),
)
_register_reacher(
    "reach2-noisy",
    "dail/Reacher2Noisy-v0",
    REACHER_ENTRY,
    {"n_links": 2, "dynamics_noise": DYNAMICS_NOISE},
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
