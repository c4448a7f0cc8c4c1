"""``gama data``: make, inspect and list demonstration task sets (see :mod:`gama.demos`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from gama import dataset_manifest, datasets, demos
from gama.cli.args import at_least, root_argument, show_progress
from gama.domains import get_pair, pairs
from gama.errors import UsageError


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
    make.add_argument(
        "--tasks", type=at_least(1), default=None, metavar="N", help="use the first N alignment tasks (all)"
    )
    count = make.add_mutually_exclusive_group()
    count.add_argument(
        "--episodes",
        type=at_least(1),
        default=None,
        metavar="K",
        help=f"episodes per task and domain (default {datasets.DEFAULT_EPISODES}, a quick set)",
    )
    count.add_argument(
        "--transitions",
        type=at_least(1),
        default=None,
        metavar="T",
        help=f"choose K so each domain's alignment set has about T transitions ({datasets.FULL_TRANSITIONS} for "
        "a full run, as in the paper's code)",
    )
    count.add_argument("--full", action="store_true", help=f"same as --transitions {datasets.FULL_TRANSITIONS}")
    make.add_argument(
        "--target-episodes", type=at_least(0), default=None, metavar="K", help="per target task and domain (default: K)"
    )
    make.add_argument(
        "--plain",
        action="store_true",
        help="alignment demonstrations with only the released code's variation: N(0, 0.05) action noise from the "
        "tasks' own starts, full length, full effort, a decision every step (gama.demos.TARGET_VARIATION)",
    )
    make.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    root_argument(make)
    make.add_argument("--force", action="store_true", help="replace an existing task set of this pair")
    make.add_argument("--no-progress", action="store_true", help="no progress bar")
    make.add_argument("--json", action="store_true", help="print the summary as JSON")
    make.set_defaults(func=_make, interrupted="nothing was written")

    info = sub.add_parser("info", help="summarise a task set", description="Check and summarise a task set.")
    info.add_argument(
        "task_set", metavar="DATASET_DIR_OR_PAIR", help="a pair name, a task-set directory or one dataset's directory"
    )
    root_argument(info)
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=_info)

    listing = sub.add_parser("list", help="list the task sets on disk", description="List task sets and pairs.")
    root_argument(listing)
    listing.add_argument("--pairs", action="store_true", help="also list the registered pairs that can be made")
    listing.add_argument("--json", action="store_true", help="print the listing as JSON")
    listing.set_defaults(func=_list)


_COLUMNS = (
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


def _summary(task_set: demos.TaskSet, only: str | None = None) -> dict[str, Any]:
    """What ``gama data make`` and ``gama data info`` print: the set's provenance, a row per dataset, totals."""
    meta = task_set.metadata
    rows = [
        r
        for r in datasets.summary(task_set)
        if only is None or dataset_manifest.dataset_id(task_set.pair, r["task"], r["side"]) == only
    ]
    totals = {
        side: sum(len(e) for sides in task_set.alignment.values() for e in sides[i])
        for i, side in enumerate(demos.SIDES)
    }
    return {
        "pair": task_set.pair,
        "self_domain": meta["self_domain"],
        "expert_domain": meta["expert_domain"],
        "seed": meta["seed"],
        "format_version": meta["format_version"],
        "created": meta.get("created"),
        "datasets": rows,
        "alignment_transitions": None if only else totals,
    }


def _print_summary(data: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(data, indent=2))
        return
    print(
        f"pair {data['pair']}: {data['self_domain']} (self) <- {data['expert_domain']} (expert); seed "
        f"{data['seed']}, generator v{data['format_version']}, made {data['created'] or '?'}"
    )
    table = [_COLUMNS] + [
        tuple(f"{r[h]:.2f}" if isinstance(r[h], float) else str(r[h]) for h in _COLUMNS) for r in data["datasets"]
    ]
    widths = [max(len(row[i]) for row in table) for i in range(len(_COLUMNS))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)))
    for side, total in (data["alignment_transitions"] or {}).items():
        print(f"alignment transitions ({side}): {total}")


def _make(args: argparse.Namespace) -> int:
    pair = get_pair(args.pair)  # the name resolved once: what runs below takes the Pair
    variation = demos.TARGET_VARIATION if args.plain else demos.ALIGNMENT_VARIATION
    try:
        if args.episodes is not None:
            episodes = args.episodes
        elif args.transitions is not None or args.full:
            target = args.transitions or datasets.FULL_TRANSITIONS
            episodes = datasets.episodes_for_transitions(pair, args.tasks, target, variation)
        else:
            episodes = datasets.DEFAULT_EPISODES
        task_set = datasets.make_task_set(
            pair,
            n_tasks=args.tasks,
            episodes=episodes,
            seed=args.seed,
            root=args.root,
            progress=show_progress(args),
            overwrite=args.force,
            target_episodes=args.target_episodes,
            variation=variation,
        )
    except ValueError as err:  # an argument the set cannot be made with (e.g. more tasks than the pair has)
        raise UsageError(str(err)) from None
    if not args.json:
        print(f"wrote {datasets.task_set_dir(task_set.pair, args.root)}")
    _print_summary(_summary(task_set), args.json)
    return 0


def _info(args: argparse.Namespace) -> int:
    target, dataset, only = args.task_set, None, None
    if (Path(target) / "data" / "metadata.json").is_file():  # one dataset: check its whole task set
        dataset = Path(target)
        target = str(dataset.parent)
    # the loader compares each file with the manifest's size and SHA-256 before parsing it: nothing of the dataset is
    # read before that, so the dataset is found by its directory's name, as the loader finds it
    task_set = datasets.load_task_set(target, root=args.root)
    if dataset is not None:
        only = next((ds_id for ds_id in task_set.metadata["datasets"] if ds_id.rsplit("/", 1)[1] == dataset.name), None)
        if only is None:
            raise UsageError(
                f"{dataset} is not a dataset of the task set in {dataset.parent} (its manifest lists none of that name)"
            )
    _print_summary(_summary(task_set, only), args.json)
    return 0


def _list(args: argparse.Namespace) -> int:
    listing: dict[str, Any] = {
        "root": str(datasets.datasets_root(args.root) / dataset_manifest.NAMESPACE),
        "task_sets": [],
    }
    for directory in datasets.local_task_sets(args.root):
        try:
            manifest = dataset_manifest.read_manifest(directory, directory.name)
        except dataset_manifest.DatasetError as err:
            listing["task_sets"].append({"pair": directory.name, "error": str(err)})
            continue
        n_self = sum(
            d["steps"] for d in manifest["datasets"].values() if d["split"] == "alignment" and d["side"] == "self"
        )
        listing["task_sets"].append(
            {
                "pair": manifest["pair"],
                "alignment_tasks": len(manifest["alignment_tasks"]),
                "target_tasks": len(manifest["target_tasks"]),
                "episodes": manifest["episodes"],
                "self_transitions": n_self,
                "seed": manifest["seed"],
            }
        )
    if args.pairs:
        registered = {p.name: p for p in pairs().values()}
        listing["pairs"] = [
            {"name": name, "self": p.self_domain, "expert": p.expert_domain, "description": p.description}
            for name, p in sorted(registered.items())
        ]
    if args.json:
        print(json.dumps(listing, indent=2))
        return 0
    print(f"task sets under {listing['root']}: {len(listing['task_sets'])}")
    for t in listing["task_sets"]:
        if "error" in t:
            print(f"  {t['pair']}: {t['error']}")
            continue
        print(
            f"  {t['pair']}: {_count(t['alignment_tasks'], 'alignment task')}, "
            f"{_count(t['target_tasks'], 'target task')}, {_count(t['episodes'], 'episode')} each, "
            f"{t['self_transitions']} self transitions, seed {t['seed']}"
        )
    if args.pairs:
        print(f"registered pairs: {len(listing['pairs'])}")
        for p in listing["pairs"]:
            print(f"  {p['name']}: {p['self']} (self) <- {p['expert']} (expert)  {p['description']}")
    return 0


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"
