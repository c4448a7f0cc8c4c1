"""``gama maps``: the paper's Figure 3 picture of one pair's learned state maps (:mod:`gama.mapping_figure`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from gama.baselines import BASELINES
from gama.cli.args import at_least, root_argument
from gama.errors import UsageError

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "maps",
        help="the paper's Figure 3: a pair's learned state maps drawn as stick figures along a demonstration",
        description="Draw the state maps of PAIR as the paper's Figure 3 does: a strip of self-domain states along "
        "one self demonstration of an alignment task, under it the expert-domain state f(s) of each one for the GAMA "
        "alignment in --alignment and for each baseline in --baselines (fitted here on the pair's alignment task "
        "set), and the ground truth where the pair has one. Every state is a stick figure read from its observation "
        "(a mapped observation that is not geometrically consistent is drawn as given; one outside the domain's view "
        "is clipped and marked). The paper's figure shows cca and if beside GAMA. Writes a PNG. See docs/dail.md.",
    )
    p.add_argument("pair", help="a registered pair, e.g. pen-pen or snake4-snake3 (see `gama envs`)")
    p.add_argument(
        "--alignment",
        required=True,
        type=Path,
        metavar="DIR",
        help="a finished `gama align` run directory (or a saved Alignment) of PAIR",
    )
    p.add_argument(
        "--baselines",
        nargs="+",
        default=[],
        choices=list(BASELINES),
        metavar="NAME",
        help=f"baselines to fit and draw too, a row each (of {' '.join(BASELINES)}; default none)",
    )
    root_argument(p)
    p.add_argument(
        "--task",
        default=None,
        help="the alignment task whose self demonstration is drawn (default: the task set's first)",
    )
    p.add_argument("--episode", type=at_least(0), default=0, help="which self demonstration of that task (default 0)")
    p.add_argument(
        "--columns",
        type=at_least(1),
        default=6,
        help="states from the demonstration's first to its last step, evenly spaced along the path "
        "the states trace (equal changes of state between columns; default 6)",
    )
    p.add_argument(
        "--steps",
        type=at_least(0),
        nargs="+",
        default=None,
        metavar="T",
        help="draw these time steps instead of --columns evenly spaced ones (a snake's 500-999-step "
        "demonstration shows its wiggle at, e.g., --steps 200 204 208 212 216 220)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the baselines' fits (default 0)")
    p.add_argument("--out", type=Path, default=None, help="the PNG to write (default results/maps/PAIR.png)")
    p.add_argument("--no-progress", action="store_true", help="hide the message before each baseline's fit")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    import numpy as np

    from gama.alignment import Alignment
    from gama.baselines import fitter
    from gama.datasets import load_task_set
    from gama.domains import get_pair
    from gama.mapping_figure import episode_states, plot_maps
    from gama.table1 import ALIGNERS

    pair = get_pair(args.pair)
    alignment = Alignment.load(args.alignment)
    if alignment.pair != pair.name:
        raise UsageError(
            f"{args.alignment} holds an alignment of {alignment.pair!r}, not of {pair.name!r}; name "
            f"that pair or another alignment"
        )
    task_set = load_task_set(pair, root=args.root)
    steps, states = episode_states(task_set, args.task, args.episode, args.columns, args.steps)
    maps = {"GAMA": alignment}
    for name in args.baselines:
        started = time.monotonic()
        if not args.no_progress:
            print(f"gama maps: fitting {ALIGNERS[name]} on {pair.name} ...", end="", file=sys.stderr, flush=True)
        maps[ALIGNERS[name]] = fitter(name)(task_set, np.random.default_rng(args.seed))
        if not args.no_progress:
            print(f" {time.monotonic() - started:.0f} s", file=sys.stderr)
    task = args.task or task_set.tasks[0]
    out = args.out or Path("results/maps") / f"{pair.name}.png"
    plot_maps(
        pair,
        steps,
        states,
        maps,
        out,
        title=f"{pair.name}: self {pair.self_domain} -> expert {pair.expert_domain}, task {task}, "
        f"self demonstration {args.episode}",
    )
    print(f"wrote {out}")
    return 0
