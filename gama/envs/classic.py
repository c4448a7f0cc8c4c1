"""Registers the classic-control domains ("pen", "pen-perm", "cart") and pairs ("pen-pen", "pen-cart").

Tasks (the reward changes, the dynamics never do, so one state map serves every task of a pair):
- pendulum: swing up and hold the pole at a target angle. ``swingup`` is ``Pendulum-v1``'s task (upright);
  the alignment set adds targets ±0.1 and ±0.2 rad, the target (zero-shot) tasks are ±0.3 rad, outside the
  range the alignment tasks span, as the paper's corner goals lie outside its wall goals.
- cartpole: swing up and balance with the cart at a target position. ``swingup`` centres the cart; the
  alignment set adds ±0.5, the target tasks are ±1.0.
A pair's tasks are the task names both its domains define (pen-pen: all seven; pen-cart: ``swingup``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from gama.domains import Domain, GroundTruth, Pair, Policy, register_domain, register_pair
from gama.envs import pendulum
from gama.envs.wrappers import LinearMap, permutation_matrix
from gama.experts.pendulum import PendulumExpert, permuted_pendulum_expert

__all__ = ["PENDULUM_ALIGNMENT_TASKS", "PENDULUM_TARGET_TASKS"]


def _register_env(env_id: str, entry_point: str, max_episode_steps: int) -> None:
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)


def _angle_tasks(angles: tuple[float, ...]) -> dict[str, dict[str, float]]:
    return {("swingup" if a == 0 else f"swingup{a:+g}"): {"target": a} for a in angles}


PENDULUM_ALIGNMENT_TASKS = _angle_tasks((0.0, 0.1, -0.1, 0.2, -0.2))
PENDULUM_TARGET_TASKS = _angle_tasks((0.3, -0.3))

_register_env("dail/Pendulum-v0", "gama.envs.pendulum:PendulumEnv", 200)
_register_env("dail/PermutedPendulum-v0", "gama.envs.pendulum:make_permuted_pendulum", 200)


def _pendulum_expert(task: str) -> Policy:
    return PendulumExpert(**_pendulum_task(task))


def _permuted_pendulum_expert(task: str) -> Policy:
    return permuted_pendulum_expert(**_pendulum_task(task))


def _pendulum_task(task: str) -> dict[str, float]:
    tasks = {**PENDULUM_ALIGNMENT_TASKS, **PENDULUM_TARGET_TASKS}
    if task not in tasks:
        raise KeyError(f"the pendulum has no task {task!r}; choose one of: {', '.join(tasks)}")
    return tasks[task]


_PERMUTED_LABELS = tuple(pendulum.OBSERVATION_LABELS[i] for i in pendulum.PERMUTATION)

register_domain(
    Domain(
        name="pen",
        env_id="dail/Pendulum-v0",
        agent_dims=(0, 1, 2),
        goal_dims=(),
        alignment_tasks=PENDULUM_ALIGNMENT_TASKS,
        target_tasks=PENDULUM_TARGET_TASKS,
        expert=_pendulum_expert,
        description="gymnasium's Pendulum-v1 system; task: swing up and hold at a target angle",
        observation_labels=pendulum.OBSERVATION_LABELS,
        action_labels=pendulum.ACTION_LABELS,
    )
)
register_domain(
    Domain(
        name="pen-perm",
        env_id="dail/PermutedPendulum-v0",
        agent_dims=(0, 1, 2),
        goal_dims=(),
        alignment_tasks=PENDULUM_ALIGNMENT_TASKS,
        target_tasks=PENDULUM_TARGET_TASKS,
        expert=_permuted_pendulum_expert,
        description="the pendulum observed through P = [[0,0,1],[1,0,0],[0,1,0]]: (theta_dot, cos, sin)",
        observation_labels=_PERMUTED_LABELS,
        action_labels=pendulum.ACTION_LABELS,
    )
)

_P = permutation_matrix(pendulum.PERMUTATION)
register_pair(
    Pair(
        name="pen-pen",
        self_domain="pen",
        expert_domain="pen-perm",
        ground_truth=GroundTruth(
            state_map=LinearMap(_P),
            state_dims=(0, 1, 2),
            action_map=LinearMap(np.eye(1)),
            state_matrix=_P,
            note="f*(s) = P s with P = [[0,0,1],[1,0,0],[0,1,0]], g* = identity. The mirror map "
            "s -> P diag(1,-1,-1) s with g = -identity is an equally exact reduction of the swing-up task "
            "(the pendulum is symmetric under theta -> -theta), not of the tilted-target tasks.",
        ),
        description="pendulum <- permuted pendulum (a permutation of the observation)",
    )
)
