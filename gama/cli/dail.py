"""``gama dail``: the paper's DAIL experiments (:mod:`gama.dail.curves`): both complexity curves, tabled and drawn."""

from __future__ import annotations

import argparse
import json
import math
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
from gama.dail.curves import full_config, quick_config, run
from gama.dail.methods import METHODS
from gama.dail.problems import PROBLEMS, get_problem
from gama.dail.report import plot_curves, summarise, write_tables
from gama.dail.rl import SACSettings
from gama.devices import resolve_device

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "dail",
        help="the paper's DAIL experiments: alignment and adaptation complexity on the six problems",
        description="For each problem (gama problems), align its pair by GAMA on the first N alignment tasks (one "
        "alignment per pair, N and seed, shared by the problems of a pair), then score GAMA-PA, GAMA-DA, Self-Demo, "
        "Pretrain and a random map on the target tasks, next to a uniform-random policy (0) and the self expert "
        "(1): the alignment-complexity curve (score against N, with the most target demonstrations) and the "
        "adaptation-complexity curve (score against K target demonstrations per task, with the largest N). The "
        "transfer baselines (cca-rl uma-rl if-rl ifo-rl gw-rl: SAC on a proxy reward from the baseline's state map and "
        "the expert demonstrations; truth-rl: the same through the pair's exact ground truth, their ceiling) and the "
        "adversarial ones (tpil: TPIL, domain-confused features; sail: SAIL distilled to state-occupancy matching; "
        "SAC on a discriminator's reward, no alignment task set) join the adaptation "
        "curve, and sac-true (the same SAC on the true reward) the references, "
        "when named in --methods: each is a SAC run of --rl-steps environment steps (docs/dail-baselines.md). Writes "
        "results.json (resumable: rerun the same command), dail.csv, dail.md, dail-alignment.png and "
        "dail-adaptation.png to --out. Missing task sets are generated under --root. See docs/dail.md.",
    )
    p.add_argument(
        "problems",
        nargs="*",
        metavar="PROBLEM",
        help=f"problems (default: all of {' '.join(PROBLEMS)}; D-R2R D-R2P with --quick)",
    )
    fitted = [m.name for m in METHODS.values() if not (m.sac or m.always)]
    sac = [m.name for m in METHODS.values() if m.sac]
    p.add_argument(
        "--methods",
        nargs="+",
        default=fitted,
        choices=fitted + sac,
        metavar="METHOD",
        help=f"methods (default: {' '.join(fitted)}; also: {' '.join(sac)}, SAC runs); the random "
        "policy and the self expert always run",
    )
    p.add_argument("--seeds", type=at_least(1), default=None, help="grid seeds 0..SEEDS-1 (default 5; 2 with --quick)")
    p.add_argument(
        "--only-seeds",
        dest="only_seeds",
        type=at_least(0),
        nargs="+",
        default=None,
        metavar="S",
        help="compute only these of the grid's seeds (0 to --seeds minus 1): one seed of every row "
        "first, or a long grid in pieces; the tables show every finished seed of --out",
    )
    p.add_argument(
        "--n",
        dest="alignment_ns",
        type=at_least(1),
        nargs="+",
        default=None,
        metavar="N",
        help="alignment-curve N values (default 1 2 4 8 12; 2 12 with --quick); the largest is the "
        "adaptation curve's N",
    )
    p.add_argument(
        "--k",
        dest="adaptation_ks",
        type=at_least(1),
        nargs="+",
        default=None,
        metavar="K",
        help="adaptation-curve K values (default 1 2 5 10 25 50; 1 5 with --quick); the largest is the "
        "alignment curve's K",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a short run (about 10 minutes on a 2-core CPU): D-R2R and D-R2P, 2 seeds, N 2 12, K 1 5, 10-episode "
        "task sets, short GAMA (gama.config.QUICK_GAMA) and cloning, 2 episodes per task",
    )
    p.add_argument(
        "--episodes",
        type=at_least(1),
        default=None,
        metavar="E",
        help="alignment episodes per task and side when a task set must be generated (default: about "
        "1e5 transitions per domain; 10 with --quick)",
    )
    p.add_argument(
        "--rl-steps",
        type=at_least(1),
        default=None,
        metavar="S",
        help=f"environment steps of every SAC method's run (default {SACSettings().steps})",
    )
    root_argument(p)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default results/dail, or results/dail-quick with --quick)",
    )
    grid_arguments(p)
    gama_arguments(p)
    device_argument(p)
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    p.add_argument("--json", action="store_true", help="print the table's rows as JSON (what dail.csv holds)")
    p.set_defaults(
        func=_main,
        interrupted="every finished job is kept in results.json under --out: rerun the same command to resume",
    )


def _main(args: argparse.Namespace) -> int:
    overrides: dict[str, Any] = {"methods": tuple(args.methods), "device": args.device}
    for name in ("seeds", "only_seeds", "alignment_ns", "adaptation_ks", "episodes"):
        if getattr(args, name) is not None:
            value = getattr(args, name)
            overrides[name] = tuple(value) if isinstance(value, list) else value
    if args.rl_steps is not None:
        overrides["rl"] = SACSettings(steps=args.rl_steps)
    if args.problems:
        overrides["problems"] = tuple(get_problem(name).name for name in args.problems)
    config = (quick_config if args.quick else full_config)(**overrides)
    resolve_device(args.device)  # an unusable --device fails here, before anything runs
    config = with_gama_overrides(config, args.gama, {get_problem(p).pair for p in config.problems})
    backend = grid_backend(args)
    out = args.out or Path("results/dail-quick" if args.quick else "results/dail")
    args.interrupted = f"every finished job is kept in {out / 'results.json'}: rerun the same command to resume"
    results = run(config, out, args.root, progress=show_progress(args), backend=backend)
    table = write_tables(results, config, out)
    figures = plot_curves(results, config, out)
    if args.json:
        rows = [
            {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
            for row in summarise(results, config)
        ]  # JSON has no NaN: a cell without a value is null
        print(json.dumps({"rows": rows}, indent=2, allow_nan=False))
        return 0
    print(table)
    print(f"wrote {out / 'dail.csv'}, {out / 'dail.md'}, " + ", ".join(map(str, figures)))
    return 0
