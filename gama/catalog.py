"""The catalogue ``gama envs`` prints: the registered domains (observation and action layout, tasks) and pairs
(ground truth).

The catalogue is built from the registry (:mod:`gama.domains`) and from each environment's spaces, so it
cannot drift from what the code does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gama.domains import Domain, Pair, domains, pairs
from gama.errors import UnknownName

__all__ = ["describe_domain", "describe_pair", "shared_tasks", "catalog"]


def _number(value: float) -> float | str:
    return float(value) if np.isfinite(value) else ("inf" if value > 0 else "-inf")


def describe_domain(domain: Domain) -> dict[str, Any]:
    """A JSON-ready description of ``domain``: spaces, which observation entries are agent or goal, tasks."""
    env = domain.make(next(iter(domain.tasks)))
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()

    def entries(labels: tuple[str, ...], space, roles: dict[int, str] | None = None) -> list[dict[str, Any]]:
        n = space.shape[0]
        labels = labels if len(labels) == n else tuple(f"{i}" for i in range(n))
        rows = []
        for i in range(n):
            row = {"index": i, "label": labels[i], "low": _number(space.low[i]), "high": _number(space.high[i])}
            if roles is not None:
                row["role"] = roles.get(i, "other")
            rows.append(row)
        return rows

    roles = {**{i: "agent" for i in domain.agent_dims}, **{i: "goal" for i in domain.goal_dims}}
    return {
        "name": domain.name,
        "env_id": domain.env_id,
        "description": domain.description,
        "max_episode_steps": env.spec.max_episode_steps if env.spec else None,
        "observation": entries(domain.observation_labels, obs_space, roles),
        "action": entries(domain.action_labels, act_space),
        "agent_dims": list(domain.agent_dims),
        "goal_dims": list(domain.goal_dims),
        "alignment_tasks": {name: dict(kwargs) for name, kwargs in domain.alignment_tasks.items()},
        "target_tasks": {name: dict(kwargs) for name, kwargs in domain.target_tasks.items()},
    }


def shared_tasks(pair: Pair) -> tuple[list[str], list[str]]:
    """The alignment and target task names that both domains of ``pair`` define (a pair's task set)."""
    x, y = pair.domains
    return (
        [t for t in x.alignment_tasks if t in y.alignment_tasks],
        [t for t in x.target_tasks if t in y.target_tasks],
    )


def describe_pair(pair: Pair) -> dict[str, Any]:
    """A JSON-ready description of ``pair`` and its ground-truth correspondence, where one is known."""
    alignment, target = shared_tasks(pair)
    truth = pair.ground_truth
    return {
        "name": pair.name,
        "aliases": list(pair.aliases),
        "self": pair.self_domain,
        "expert": pair.expert_domain,
        "description": pair.description,
        "alignment_tasks": alignment,
        "target_tasks": target,
        "ground_truth": None
        if truth is None
        else {
            "state_dims": list(truth.state_dims),
            "state_matrix": None if truth.state_matrix is None else np.asarray(truth.state_matrix).tolist(),
            "action_map": truth.action_map is not None,
            "note": truth.note,
        },
    }


def catalog(names: list[str] | None = None) -> dict[str, list[dict[str, Any]]]:
    """Descriptions of the domains called ``names`` (all when None) and of the pairs among them."""
    registered = domains()
    unknown = sorted(set(names or ()) - set(registered))
    if unknown:
        raise UnknownName(f"unknown domain(s) {', '.join(unknown)}; known domains: {', '.join(sorted(registered))}")
    chosen = names or sorted(registered)
    unique_pairs = {pair.name: pair for pair in pairs().values()}
    return {
        "domains": [describe_domain(registered[name]) for name in chosen],
        "pairs": [
            describe_pair(pair)
            for _, pair in sorted(unique_pairs.items())
            if pair.self_domain in chosen and pair.expert_domain in chosen
        ],
    }
