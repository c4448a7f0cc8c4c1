"""``gama problems``: the paper's six DAIL problems (:mod:`gama.dail.problems`), as a table or as JSON."""

from __future__ import annotations

import argparse
import json

from gama.dail.problems import CRITERIA, PROBLEMS, task_kind

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "problems",
        help="the paper's six DAIL problems: pair, alignment tasks, target tasks, success criteria",
        description="List the DAIL problems that `gama dail` runs (paper, section 6): each one's self and expert "
        "domains, the order in which its N alignment tasks (wall goals) are taken, its target tasks and how a "
        "target episode is scored. See docs/dail.md.",
    )
    p.add_argument("--json", action="store_true", help="print every problem's full definition as JSON")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps([p.to_dict() for p in PROBLEMS.values()], indent=2))
        return 0
    for p in PROBLEMS.values():
        targets = p.targets[0] if len(p.targets) == 1 else f"{len(p.targets)} corner goals"
        print(f"{p.name:6}  {p.self_domain} <- {p.expert_domain:12}  target: {targets:15}  {p.description}")
    print(f"\nalignment tasks: the first N of {', '.join(next(iter(PROBLEMS.values())).alignment_order)}")
    for kind in dict.fromkeys(task_kind(t) for p in PROBLEMS.values() for t in p.targets):
        print(f"score ({kind}): {CRITERIA[kind]}")
    return 0
