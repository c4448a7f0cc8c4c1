"""``gama envs``: the registered domains (observation and action layout, tasks) and pairs (ground truth).

The catalogue is built from the registry (:mod:`gama.domains`) and from each environment's spaces, so it
cannot drift from what the code does.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from gama.domains import Domain, Pair, domains, get_domain, pairs
from gama.errors import UnknownName

__all__ = ["describe_domain", "describe_pair", "shared_tasks", "catalog", "register"]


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
    x, y = get_domain(pair.self_domain), get_domain(pair.expert_domain)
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


def _format_text(data: dict[str, list[dict[str, Any]]]) -> str:
    lines = []
    for d in data["domains"]:
        lines.append(f"{d['name']}  ({d['env_id']}, {d['max_episode_steps']} steps)  {d['description']}")
        for row in d["observation"]:
            lines.append(f"  obs[{row['index']}]  {row['label']:<14} {row['role']:<6} [{row['low']}, {row['high']}]")
        for row in d["action"]:
            lines.append(f"  act[{row['index']}]  {row['label']:<14}        [{row['low']}, {row['high']}]")
        for kind in ("alignment_tasks", "target_tasks"):
            tasks = ", ".join(f"{name} {kwargs}" for name, kwargs in d[kind].items()) or "none"
            lines.append(f"  {kind.replace('_', ' ')}: {tasks}")
        lines.append("")
    for p in data["pairs"]:
        aliases = f" (aliases: {', '.join(p['aliases'])})" if p["aliases"] else ""
        lines.append(f"pair {p['name']}{aliases}: self {p['self']} <- expert {p['expert']}  {p['description']}")
        lines.append(
            f"  shared tasks: alignment {p['alignment_tasks'] or 'none'}, target {p['target_tasks'] or 'none'}"
        )
        truth = p["ground_truth"]
        if truth is None:
            lines.append("  ground truth: none known")
        else:
            lines.append(f"  ground truth on expert dims {truth['state_dims']}: {truth['note']}")
            if truth["state_matrix"] is not None:
                lines.append(f"  state matrix: {truth['state_matrix']}")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _run(args: argparse.Namespace) -> int:
    data = catalog(args.domains)
    print(json.dumps(data, indent=2) if args.json else _format_text(data), end="" if not args.json else "\n")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "envs",
        help="list the registered domains and pairs",
        description="List every registered domain (gymnasium id, observation entries with their role - agent "
        "or goal - and bounds, action entries, alignment and target tasks) and every pair between them "
        "(shared tasks and the ground-truth correspondence that Table 1 scores against).",
    )
    parser.add_argument("--domains", nargs="+", metavar="NAME", help="only these domains (and the pairs among them)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    parser.set_defaults(func=_run)
