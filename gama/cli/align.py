"""``gama align`` (learn an alignment by GAMA, :func:`gama.run.align`) and ``gama evaluate`` (Table 1's metric
and zero-shot GAMA-PA, :func:`gama.evaluate.evaluate`). Both import torch only when they run, so that the other
commands start without it."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from gama.cli.args import at_least, device_argument, root_argument, show_progress, sizes
from gama.config import PAIR_DEFAULTS, QUICK_GAMA, GamaConfig
from gama.datasets import load_task_set
from gama.domains import get_pair
from gama.errors import UsageError

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "align",
        help="learn a state map f and action map g between a pair's domains by GAMA (Algorithm 1)",
        description="Learn an MDP alignment (f, g, f^-1) from the pair's alignment task set by GAMA. The run "
        "directory receives checkpoint.pt (resumable: rerun the same command after an interruption), "
        "log.csv (and with --tensorboard the same numbers for TensorBoard), and when done the alignment "
        "(alignment.json, alignment.pt) for `gama evaluate`. A full run takes about 9 minutes on pen-pen on a "
        "2-core CPU; --quick about 1.5 minutes. Every GamaConfig field can be overridden. The defaults are the "
        "paper's where they worked and measured "
        "departures where they did not; each pair adds its own measured settings (gama.config.PAIR_DEFAULTS: the "
        "discriminators compare windows of the demonstrations themselves, the reachers' take a gradient penalty). "
        "See docs/gama.md.",
    )
    p.add_argument("pair", help="a registered pair, e.g. pen-pen (see `gama envs`)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed and data: same result; default: 0)")
    p.add_argument("--out", required=True, type=Path, help="run directory (created; resumed if it holds a checkpoint)")
    root_argument(p)
    p.add_argument(
        "--quick",
        action="store_true",
        help="a short run to try things out (about 1.5 minutes on pen-pen; far from Table 1's accuracy): "
        + ", ".join(f"{k.replace('_', '-')} {v}" for k, v in QUICK_GAMA.items())
        + "; flags given explicitly still win",
    )
    p.add_argument(
        "--max-steps",
        type=at_least(0),
        default=None,
        help="stop after this many steps, counted over all stages, and keep the checkpoint to resume "
        "from (default: run to the end)",
    )
    device_argument(p)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument(
        "--tensorboard",
        action="store_true",
        help="also write the log's losses as TensorBoard scalars to OUT/tensorboard (needs `pip install "
        "tensorboard`); view them with `tensorboard --logdir OUT`",
    )
    config = p.add_argument_group(
        "GAMA hyperparameters (GamaConfig)",
        "Each flag sets one GamaConfig field, over --quick's value, the pair's own (gama.config.PAIR_DEFAULTS, "
        "listed after the default) and GamaConfig's default, in that order.",
    )
    for field in dataclasses.fields(GamaConfig):
        flag = "--" + field.name.replace("_", "-")
        text = _field_help(field)
        if isinstance(field.default, bool):
            config.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        elif isinstance(field.default, tuple):
            config.add_argument(flag, type=sizes, default=None, metavar="N,N", help=text)
        else:
            config.add_argument(flag, type=type(field.default), default=None, help=text)
    p.set_defaults(func=_align_command)

    p = subparsers.add_parser(
        "evaluate",
        help="score a learned alignment: Table 1's state-map error and zero-shot GAMA-PA returns",
        description="Evaluate the alignment in DIR: (1) Table 1's metric, the mean l2 distance between f and the "
        "pair's ground-truth state map on self-domain states from fresh expert rollouts (not used in training), "
        "where the pair has a ground truth; "
        "(2) zero-shot GAMA-PA on each target task: fit pi_y,T by behavioural cloning on the expert's target "
        "demonstrations and run g . pi_y,T . f in the self domain (mean undiscounted return over the rollouts), "
        "next to the self expert's return. Writes DIR/evaluation.json.",
    )
    p.add_argument(
        "dir",
        type=Path,
        help="a finished `gama align` run directory, or a saved Alignment's directory or one of its files "
        "(alignment.json, alignment.pt)",
    )
    root_argument(p)
    p.add_argument("--rollouts", type=at_least(1), default=5, help="GAMA-PA rollouts per target task (paper: 5)")
    p.add_argument(
        "--state-episodes", type=at_least(1), default=5, help="expert episodes per alignment task for the metric"
    )
    p.add_argument("--bc-steps", type=at_least(1), default=3000, help="behavioural-cloning steps for each pi_y,T")
    p.add_argument("--seed", type=int, default=0, help="seed of the behavioural cloning")
    device_argument(p)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", action="store_true", help="print the result as JSON (what evaluation.json holds)")
    p.set_defaults(func=_evaluate_command, interrupted="nothing was written")


def _fmt(sizes: tuple[int, ...]) -> str:
    return ",".join(map(str, sizes))


def _show(value: object) -> str:
    """A field's value as its flag takes it: ``200,200``, ``on``/``off``, ``0.0003``."""
    if isinstance(value, bool):
        return "on" if value else "off"
    return _fmt(value) if isinstance(value, tuple) else str(value)


def _field_help(field: dataclasses.Field) -> str:
    """A GamaConfig field's flag help: the field's ``metadata["help"]`` (gama.config), then its default and the
    pairs whose PAIR_DEFAULTS set another value, e.g. ``... (default: 0.0; 10.0 for reach2-dyn, ...)``."""
    by_value: dict[str, list[str]] = {}
    for pair, adjusted in PAIR_DEFAULTS.items():
        if field.name in adjusted:
            by_value.setdefault(_show(adjusted[field.name]), []).append(pair)
    pairs = "".join(f"; {value} for {', '.join(names)}" for value, names in by_value.items())
    # argparse %-formats help strings: a literal % in the text must reach it doubled
    return f"{field.metadata['help']} (default: {_show(field.default)}{pairs})".replace("%", "%%")


def _align_command(args: argparse.Namespace) -> int:
    overrides = {
        f.name: getattr(args, f.name) for f in dataclasses.fields(GamaConfig) if getattr(args, f.name) is not None
    }
    pair = get_pair(args.pair)  # the name resolved once: what runs below takes the Pair
    try:
        config = GamaConfig.for_pair(pair, **{**(QUICK_GAMA if args.quick else {}), **overrides})
    except ValueError as err:
        raise UsageError(str(err)) from None
    task_set = load_task_set(pair, root=args.root)
    from gama.run import align  # torch, once the names and the data are known to be good

    args.interrupted = (
        f"the run is kept in {args.out} up to its last checkpoint (every {config.checkpoint_every} "
        "steps): rerun the same command to resume"
    )
    alignment = align(
        task_set,
        seed=args.seed,
        config=config,
        out=args.out,
        progress=show_progress(args),
        max_steps=args.max_steps,
        tensorboard=args.tensorboard,
        device=args.device,
    )
    info = alignment.info
    if not info["complete"]:
        print(
            f"{args.pair} seed {args.seed}: stopped at step {info['step']} of {sum(config.stage_steps.values())}; "
            f"rerun without --max-steps to resume from {args.out}"
        )
        return 0
    kept = ""
    if "restart_gama_losses" in info:
        kept = f" (restart {info['restart']} of {config.restarts}; losses {info['restart_gama_losses']})"
        if len(info["averaged_restarts"]) > 1:
            kept = (
                f" (mean of restarts {info['averaged_restarts']} of {config.restarts}; losses "
                f"{info['restart_gama_losses']}; lowest loss: restart {info['restart']})"
            )
    print(
        f"{args.pair} seed {args.seed}: finished; best GAMA loss {info['gama_loss']:.4g} at step "
        f"{info['best_step']}{kept}; wrote {args.out}"
    )
    return 0


def _evaluate_command(args: argparse.Namespace) -> int:
    from gama.evaluate import evaluate

    result = evaluate(
        args.dir,
        args.root,
        args.rollouts,
        args.state_episodes,
        args.bc_steps,
        args.seed,
        progress=show_progress(args),
        device=args.device,
    )
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    info = result["alignment"]
    print(f"pair {result['pair']}  (alignment seed {info['seed']}, best step {info['best_step']})")
    if "state_map_error" in result:
        print(f"state-map error (Table 1's metric: mean l2 to the ground truth): {result['state_map_error']:.4f}")
    if "state_map_error_up_to_symmetry" in result:
        print(f"  up to the domains' mirror: {result['state_map_error_up_to_symmetry']:.4f}")
    if result.get("target"):
        print(f"{'target task':<24}{'GAMA-PA':>12}{'g.pi*_y.f':>12}{'self expert':>14}")
        for task, r in result["target"].items():
            print(f"{task:<24}{r['gama_pa']:>12.2f}{r['gama_true_expert']:>12.2f}{r['self_expert']:>14.2f}")
    print(f"wrote {Path(args.dir, 'evaluation.json')}")
    return 0
