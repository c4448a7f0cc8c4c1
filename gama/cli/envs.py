"""``gama envs``: the registered domains and pairs (:func:`gama.catalog.catalog`), as text or JSON."""

from __future__ import annotations

import argparse
import json
from typing import Any

from gama.catalog import catalog

__all__ = ["register"]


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
