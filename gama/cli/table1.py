"""``gama table1``: the paper's Table 1 (:mod:`gama.table1`), fitted, scored, tabled and drawn."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from gama.cli.args import (
    at_least,
    device_argument,
    gama_arguments,
    grid_arguments,
    grid_backend,
    root_argument,
    show_progress,
    with_gama_overrides,
)
from gama.devices import resolve_device
from gama.domains import get_pair
from gama.errors import UsageError
from gama.table1 import (
    ALIGNERS,
    PAIRS,
    full_config,
    plot_learned_against_truth,
    quick_config,
    run,
    summarise,
    write_tables,
)

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "table1",
        help="the paper's Table 1: GAMA and the baselines' state-map error on pen-pen, pen-cart, reach2-tp",
        description="Fit GAMA and every baseline (CCA, UMA, IF, IfO, Random, and a Gromov-Wasserstein coupling the "
        "paper did not have) on each pair's alignment task set, score each learned state map by Table 1's metric "
        "(mean l2 distance to the ground truth on its covered dims) on states no fit has seen: the self expert's "
        "own rollouts (the main row, as `gama evaluate`) and the held-out demonstrations (harder: the "
        "demonstrator's variations reach more of the state space), and print mean ± std over seeds beside the "
        "paper's numbers. Writes results.json (resumable: rerun the same command), "
        "table1.csv, table1.md and table1-maps.png (learned maps against the ground truth) to --out. Missing task "
        "sets are generated under --root. reach2-reach2tp2 (180 degrees) stands for the paper's reach2-tp row; "
        "pass --pairs ... reach2-reach2tp1 for the 30-degree variant. See docs/table1.md.",
    )
    p.add_argument(
        "--pairs", nargs="+", default=list(PAIRS), metavar="PAIR", help=f"pairs (default: {' '.join(PAIRS)})"
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=list(ALIGNERS),
        choices=list(ALIGNERS),
        metavar="METHOD",
        help=f"methods (default: all of {' '.join(ALIGNERS)})",
    )
    p.add_argument("--seeds", type=at_least(1), default=None, help="seeds per method (default 5; 2 with --quick)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="a short run (about 15 minutes on a 2-core CPU): 2 seeds, 10-episode task sets, short training (GAMA: "
        "1000 model, 500 pretrain, 3000 alignment steps, one restart, one-step discriminators)",
    )
    p.add_argument(
        "--episodes",
        type=at_least(2),
        default=None,
        metavar="K",
        help="episodes per task and side when a task set must be generated (default: about 1e5 "
        "transitions per domain; 10 with --quick)",
    )
    root_argument(p)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default results/table1, or results/table1-quick with --quick)",
    )
    grid_arguments(p)
    gama_arguments(p)
    device_argument(p)
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    p.add_argument("--json", action="store_true", help="print the table's rows as JSON (what table1.csv holds)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    overrides: dict[str, Any] = {"pairs": tuple(args.pairs), "methods": tuple(args.methods), "device": args.device}
    if args.seeds is not None:
        overrides["seeds"] = args.seeds
    if args.episodes is not None:
        overrides["episodes"] = args.episodes
    try:
        config = (quick_config if args.quick else full_config)(**overrides)
    except ValueError as err:
        raise UsageError(str(err)) from None
    for pair in config.pairs:
        get_pair(pair)  # an unknown name fails here, before anything runs
    resolve_device(args.device)  # an unusable --device fails here, before anything runs
    config = with_gama_overrides(config, args.gama, config.pairs)
    backend = grid_backend(args)
    out = args.out or Path("results/table1-quick" if args.quick else "results/table1")
    args.interrupted = f"every finished fit is kept in {out / 'results.json'}: rerun the same command to resume"
    results = run(config, out, args.root, progress=show_progress(args), backend=backend)
    table = write_tables(results, config, out)
    figure = plot_learned_against_truth(out, config.pairs, out / "table1-maps.png")
    if args.json:
        print(json.dumps({"rows": summarise(results, config), "data": results["data"]}, indent=2))
        return 0
    print(table)
    for pair, info in results["data"].items():
        print(
            f"{pair}: {info['tasks']} alignment tasks, {info['self_episodes']} self episodes "
            f"({info['self_transitions']} transitions), {info['expert_episodes']} expert episodes"
        )
    print(f"wrote {out / 'table1.csv'}, {out / 'table1.md'}" + (f", {figure}" if figure else ""))
    return 0
