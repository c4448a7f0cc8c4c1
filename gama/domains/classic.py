"""Registers the classic-control domains ("pen", "pen-perm", "cart", "cart50") and pairs ("pen-pen", "pen-cart",
"pen-cart50").

Tasks (the reward changes, the dynamics never do, so one state map serves every task of a pair):
- pendulum: swing up and hold the pole at a target angle. ``swingup`` is ``Pendulum-v1``'s task (upright);
  the alignment set adds targets ±0.1 and ±0.2 rad, the target (zero-shot) tasks are ±0.3 rad, outside the
  range the alignment tasks span, as the paper's corner goals lie outside its wall goals.
- cartpole: swing up and balance with the cart at a target position. ``swingup`` centres the cart (the
  paper's task); the alignment set adds ±0.5 m, the target tasks are ±1.0 m.
A pair's tasks are the task names both its domains define (pen-pen: all seven; pen-cart: ``swingup``).

``cart50`` is the cart-pole stepped every 0.05 s, the pendulum's step, instead of the released 0.02 s: it
removes pen<->cart's time-step mismatch (from matched states one step moves both angles alike), not its
other one (swing transitions no pendulum torque produces; docs/gama.md). Not in the paper.
"""

from __future__ import annotations

import numpy as np

from gama.domains import Domain, GroundTruth, Pair, register_domain, register_pair
from gama.envs import cartpole, pendulum
from gama.envs.wrappers import LinearMap, permutation_matrix
from gama.errors import UnknownName
from gama.experts.cartpole import TIME_MATCHED_GAINS, CartpoleExpert
from gama.experts.pendulum import PendulumExpert, permuted_pendulum_expert
from gama.rollouts import Policy
from gama.stick_figures import cart_pole, pendulum_pole

__all__ = ["PENDULUM_ALIGNMENT_TASKS", "PENDULUM_TARGET_TASKS", "CARTPOLE_ALIGNMENT_TASKS", "CARTPOLE_TARGET_TASKS"]


def _target_tasks(prefix: str, targets: tuple[float, ...]) -> dict[str, dict[str, float]]:
    return {("swingup" if t == 0 else f"{prefix}{t:+g}"): {"target": t} for t in targets}


PENDULUM_ALIGNMENT_TASKS = _target_tasks("swingup", (0.0, 0.1, -0.1, 0.2, -0.2))
PENDULUM_TARGET_TASKS = _target_tasks("swingup", (0.3, -0.3))
CARTPOLE_ALIGNMENT_TASKS = _target_tasks("swingup-x", (0.0, 0.5, -0.5))
CARTPOLE_TARGET_TASKS = _target_tasks("swingup-x", (1.0, -1.0))


def _task(tasks: dict[str, dict[str, float]], task: str) -> dict[str, float]:
    if task not in tasks:
        raise UnknownName(f"no task {task!r}; choose one of: {', '.join(tasks)}")
    return tasks[task]


def _pendulum_expert(task: str) -> Policy:
    return PendulumExpert(**_task({**PENDULUM_ALIGNMENT_TASKS, **PENDULUM_TARGET_TASKS}, task))


def _permuted_pendulum_expert(task: str) -> Policy:
    return permuted_pendulum_expert(**_task({**PENDULUM_ALIGNMENT_TASKS, **PENDULUM_TARGET_TASKS}, task))


def _cartpole_expert(task: str) -> Policy:
    return CartpoleExpert(**_task({**CARTPOLE_ALIGNMENT_TASKS, **CARTPOLE_TARGET_TASKS}, task))


def _cartpole50_expert(task: str) -> Policy:
    tasks = {**CARTPOLE_ALIGNMENT_TASKS, **CARTPOLE_TARGET_TASKS}
    return CartpoleExpert(**_task(tasks, task), gains=TIME_MATCHED_GAINS, tau=0.05)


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
        stick_figure=pendulum_pole(cos_index=0, sin_index=1),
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
        stick_figure=pendulum_pole(cos_index=pendulum.PERMUTATION.index(0), sin_index=pendulum.PERMUTATION.index(1)),
    )
)

for name, env_id, expert, description in (
    (
        "cart",
        "dail/CartpoleSwingup-v0",
        _cartpole_expert,
        "continuous-force cart-pole swing-up; task: balance with the cart at a target position",
    ),
    (
        "cart50",
        "dail/CartpoleSwingup50-v0",
        _cartpole50_expert,
        "the cart-pole swing-up stepped every 0.05 s (the pendulum's step; not in the paper)",
    ),
):
    register_domain(
        Domain(
            name=name,
            env_id=env_id,
            agent_dims=(0, 1, 2, 3, 4),
            goal_dims=(),
            alignment_tasks=CARTPOLE_ALIGNMENT_TASKS,
            target_tasks=CARTPOLE_TARGET_TASKS,
            expert=expert,
            description=description,
            observation_labels=cartpole.OBSERVATION_LABELS,
            action_labels=cartpole.ACTION_LABELS,
            stick_figure=cart_pole,
        )
    )

_P = permutation_matrix(pendulum.PERMUTATION)
_MIRROR = np.diag([1.0, -1.0, -1.0])  # theta -> -theta on (cos theta, sin theta, theta_dot)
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
            symmetries=(LinearMap(_P @ _MIRROR),),
            note="f*(s) = P s with P = [[0,0,1],[1,0,0],[0,1,0]], g* = identity. The mirror map "
            "s -> P diag(1,-1,-1) s with g = -identity is an equally exact reduction of the swing-up task "
            "(the pendulum is symmetric under theta -> -theta), not of the tilted-target tasks.",
        ),
        description="pendulum <- permuted pendulum (a permutation of the observation)",
    )
)
_POLE_TRUTH = GroundTruth(
    state_map=LinearMap(np.eye(3)),
    state_dims=(2, 3, 4),
    action_map=None,
    state_matrix=np.eye(3),
    symmetries=(LinearMap(_MIRROR),),
    note="the pendulum's (cos theta, sin theta, theta_dot) are the pole's (both: theta = 0 upright, "
    "counter-clockwise positive); the cart's x and x_dot are redundant once the task is solved and "
    "are not scored. No exact action map exists (torque on a pivot vs force on a cart). The mirror "
    "map (cos, sin, theta_dot) -> (cos, -sin, -theta_dot) is an equally good correspondence.",
)
for name, expert, description in (
    ("pen-cart", "cart", "pendulum <- cart-pole swing-up (embodiment mismatch)"),
    ("pen-cart50", "cart50", "pendulum <- cart-pole swing-up stepped every 0.05 s (pen-cart, time steps matched)"),
):
    register_pair(
        Pair(name=name, self_domain="pen", expert_domain=expert, ground_truth=_POLE_TRUTH, description=description)
    )
