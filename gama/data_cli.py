"""``gama data``: make, inspect and list demonstration task sets (see :mod:`gama.demos`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gama import demos
from gama.domains import pairs


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "data",
        help="make, inspect and list demonstration task sets",
        description="Expert demonstrations for a domain pair, stored as Minari datasets under the datasets "
        "root (--root, else $MINARI_DATASETS_PATH, else ./datasets). See docs/datasets.md.",
    )
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    make = sub.add_parser(
        "make",
        help="generate the alignment task set and target-task demonstrations of a pair",
        description="Generate unpaired, unaligned expert demonstrations of the pair's alignment tasks in both "
        "domains (independent diverse starts, lengths drawn from [H/2, H], an effort gain in [0.5, 1] (higher floors "
        "for the cart-pole and the snakes) and a decision period in {1, 2} drawn per episode, N(0, 0.05) action "
        "noise; with --plain only the noise and the tasks' own starts, as in the paper's code) and plain noisy "
        "demonstrations of its target tasks. The set is written to <root>/dail/<PAIR>/ only once complete, so an "
        "interrupted run leaves nothing behind.",
    )
    make.add_argument("pair", metavar="PAIR", help="a registered pair (see `gama data list --pairs`)")
    make.add_argument("--tasks", type=int, default=None, metavar="N", help="use the first N alignment tasks (all)")
    count = make.add_mutually_exclusive_group()
    count.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="K",
        help=f"episodes per task and domain (default {demos.DEFAULT_EPISODES}, a quick set)",
    )
    count.add_argument(
        "--transitions",
        type=int,
        default=None,
        metavar="T",
        help=f"choose K so each domain's alignment set has about T transitions ({demos.FULL_TRANSITIONS} for "
        "a full run, as in the paper's code)",
    )
    count.add_argument("--full", action="store_true", help=f"same as --transitions {demos.FULL_TRANSITIONS}")
    make.add_argument(
        "--target-episodes", type=int, default=None, metavar="K", help="per target task and domain (default: K)"
    )
    make.add_argument(
        "--plain",
        action="store_true",
        help="alignment demonstrations with only the released code's variation: N(0, 0.05) action noise from the "
        "tasks' own starts, full length, full effort, a decision every step (gama.demos.TARGET_VARIATION)",
    )
    make.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    make.add_argument("--root", default=None, help="datasets root (default: $MINARI_DATASETS_PATH, else ./datasets)")
    make.add_argument("--force", action="store_true", help="replace an existing task set of this pair")
    make.add_argument("--no-progress", action="store_true", help="no progress bar")
    make.set_defaults(func=_make)

    info = sub.add_parser("info", help="summarise a task set", description="Check and summarise a task set.")
    info.add_argument(
        "task_set", metavar="DATASET_DIR_OR_PAIR", help="a pair name, a task-set directory or one dataset's directory"
    )
    info.add_argument("--root", default=None, help="datasets root directory (for a pair name)")
    info.set_defaults(func=_info)

    listing = sub.add_parser("list", help="list the task sets on disk", description="List task sets and pairs.")
    listing.add_argument("--root", default=None, help="datasets root (default: $MINARI_DATASETS_PATH, else ./datasets)")
    listing.add_argument("--pairs", action="store_true", help="also list the registered pairs that can be made")
    listing.set_defaults(func=_list)


def _print_summary(task_set: demos.TaskSet, only: str | None = None) -> None:
    meta = task_set.metadata
    print(
        f"pair {task_set.pair}: {meta['self_domain']} (self) <- {meta['expert_domain']} (expert); seed "
        f"{meta['seed']}, generator v{meta['format_version']}, made {meta.get('created', '?')}"
    )
    rows = [
        r
        for r in demos.summary(task_set)
        if only is None or demos.dataset_id(task_set.pair, r["task"], r["side"]) == only
    ]
    header = (
        "split",
        "task",
        "side",
        "episodes",
        "transitions",
        "length",
        "effort",
        "holds",
        "ended_early",
        "mean_return",
    )
    table = [header] + [tuple(f"{r[h]:.2f}" if isinstance(r[h], float) else str(r[h]) for h in header) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)))
    if only is not None:
        return
    for side_index, side in enumerate(demos.SIDES):
        total = sum(len(e) for sides in task_set.alignment.values() for e in sides[side_index])
        print(f"alignment transitions ({side}): {total}")


def _make(args: argparse.Namespace) -> int:
    variation = demos.TARGET_VARIATION if args.plain else demos.ALIGNMENT_VARIATION
    try:
        if args.episodes is not None:
            episodes = args.episodes
        elif args.transitions is not None or args.full:
            target = args.transitions or demos.FULL_TRANSITIONS
            episodes = demos.episodes_for_transitions(args.pair, args.tasks, target, variation)
        else:
            episodes = demos.DEFAULT_EPISODES
        task_set = demos.make_task_set(
            args.pair,
            n_tasks=args.tasks,
            episodes=episodes,
            seed=args.seed,
            root=args.root,
            progress=not args.no_progress,
            overwrite=args.force,
            target_episodes=args.target_episodes,
            variation=variation,
        )
    except (KeyError, ValueError, FileExistsError, demos.DatasetError) as err:
        print(f"gama data make: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gama data make: interrupted; nothing was written", file=sys.stderr)
        return 130
    print(f"wrote {demos.task_set_dir(task_set.pair, args.root)}")
    _print_summary(task_set)
    return 0


def _info(args: argparse.Namespace) -> int:
    target, only = args.task_set, None
    if (Path(target) / "data" / "metadata.json").is_file():  # one dataset: check its whole task set
        only = json.loads((Path(target) / "data" / "metadata.json").read_text()).get("dataset_id")
        target = str(Path(target).parent)
    try:
        task_set = demos.load_task_set(target, root=args.root)
    except demos.DatasetError as err:
        print(f"gama data info: {err}", file=sys.stderr)
        return 1
    _print_summary(task_set, only)
    return 0


def _list(args: argparse.Namespace) -> int:
    found = demos.local_task_sets(args.root)
    print(f"task sets under {demos.datasets_root(args.root) / demos.NAMESPACE}: {len(found)}")
    for directory in found:
        try:
            manifest = demos.read_manifest(directory, directory.name)
        except demos.DatasetError as err:
            print(f"  {directory.name}: {err}")
            continue
        n_self = sum(
            d["steps"] for d in manifest["datasets"].values() if d["split"] == "alignment" and d["side"] == "self"
        )
        print(
            f"  {manifest['pair']}: {len(manifest['alignment_tasks'])} alignment tasks, "
            f"{len(manifest['target_tasks'])} target tasks, {manifest['episodes']} episodes each, "
            f"{n_self} self transitions, seed {manifest['seed']}"
        )
    if args.pairs:
        registered = {p.name: p for p in pairs().values()}
        print(f"registered pairs: {len(registered)}")
        for name, p in sorted(registered.items()):
            print(f"  {name}: {p.self_domain} (self) <- {p.expert_domain} (expert)  {p.description}")
    return 0
