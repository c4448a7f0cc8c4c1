"""``gama align`` (learn an alignment by GAMA) and ``gama evaluate`` (Table 1's metric and zero-shot GAMA-PA)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from gama.argtypes import at_least, sizes
from gama.errors import UsageError

__all__ = ["register", "evaluate"]


def register(subparsers: argparse._SubParsersAction) -> None:
    from gama.align import GamaConfig
    from gama.config import QUICK_GAMA

    p = subparsers.add_parser(
        "align",
        help="learn a state map f and action map g between a pair's domains by GAMA (Algorithm 1)",
        description="Learn an MDP alignment (f, g, f^-1) from the pair's alignment task set by GAMA. The run "
        "directory receives checkpoint.pt (resumable: rerun the same command after an interruption), "
        "log.csv (and with --tensorboard the same numbers for TensorBoard), and when done the alignment "
        "(alignment.json, alignment.pt) for `gama evaluate`. A full run takes 5-15 minutes on a 2-core CPU; "
        "--quick takes about a minute. "
        "Every GamaConfig field can be overridden. The defaults are the paper's where they worked and measured "
        "departures where they did not; each pair adds its own measured settings (gama.config.PAIR_DEFAULTS: the "
        "discriminators compare windows of the demonstrations themselves, the reachers' take a gradient penalty). "
        "See docs/gama.md.",
    )
    p.add_argument("pair", help="a registered pair, e.g. pen-pen (see `gama envs`)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed and data: same result)")
    p.add_argument("--out", required=True, type=Path, help="run directory (created; resumed if it holds a checkpoint)")
    _root_argument(p)
    p.add_argument(
        "--quick",
        action="store_true",
        help="a short run to try things out (about a minute on pen-pen; far from Table 1's accuracy): "
        + ", ".join(f"{k.replace('_', '-')} {v}" for k, v in QUICK_GAMA.items())
        + "; flags given explicitly still win",
    )
    p.add_argument("--max-steps", type=at_least(0), default=None, help="stop after this many steps (resume later)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument(
        "--tensorboard",
        action="store_true",
        help="also write the log's losses as TensorBoard scalars to OUT/tensorboard (needs `pip install "
        "tensorboard`); view them with `tensorboard --logdir OUT`",
    )
    config = p.add_argument_group("GAMA hyperparameters (GamaConfig)")
    for field in dataclasses.fields(GamaConfig):
        flag = "--" + field.name.replace("_", "-")
        if isinstance(field.default, bool):
            config.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=None, help=f"default {field.default}"
            )
        elif isinstance(field.default, tuple):
            config.add_argument(flag, type=sizes, default=None, metavar="N,N", help=f"default {_fmt(field.default)}")
        else:
            config.add_argument(flag, type=type(field.default), default=None, help=f"default {field.default}")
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
    p.add_argument("dir", type=Path, help="a finished `gama align` run directory (or a saved Alignment)")
    _root_argument(p)
    p.add_argument("--rollouts", type=at_least(1), default=5, help="GAMA-PA rollouts per target task (paper: 5)")
    p.add_argument("--state-episodes", type=at_least(1), default=5,
                   help="expert episodes per alignment task for the metric")  # fmt: skip
    p.add_argument("--bc-steps", type=at_least(1), default=3000, help="behavioural-cloning steps for each pi_y,T")
    p.add_argument("--seed", type=int, default=0, help="seed of the behavioural cloning")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", action="store_true", help="print the result as JSON (what evaluation.json holds)")
    p.set_defaults(func=_evaluate_command, interrupted="nothing was written")


def _root_argument(parser: argparse.ArgumentParser) -> None:
    """``--root``, the datasets root, as every command names it (``--data`` is its old name, still accepted)."""
    parser.add_argument("--root", type=Path, default=None,
                        help="datasets root (default: $MINARI_DATASETS_PATH, else ./datasets)")  # fmt: skip
    parser.add_argument("--data", dest="root", type=Path, help=argparse.SUPPRESS)


def _fmt(sizes: tuple[int, ...]) -> str:
    return ",".join(map(str, sizes))


def _align_command(args: argparse.Namespace) -> int:
    from gama.align import GamaConfig, align
    from gama.config import QUICK_GAMA
    from gama.demos import load_task_set

    overrides = {
        f.name: getattr(args, f.name) for f in dataclasses.fields(GamaConfig) if getattr(args, f.name) is not None
    }
    try:
        config = GamaConfig.for_pair(args.pair, **{**(QUICK_GAMA if args.quick else {}), **overrides})
    except ValueError as err:
        raise UsageError(str(err)) from None
    task_set = load_task_set(args.pair, root=args.root)
    args.interrupted = (f"the run is kept in {args.out} up to its last checkpoint (every {config.checkpoint_every} "
                        "steps): rerun the same command to resume")  # fmt: skip
    alignment = align(task_set, seed=args.seed, config=config, out=args.out, progress=not args.no_progress,
                      max_steps=args.max_steps, tensorboard=args.tensorboard)  # fmt: skip
    info = alignment.info
    if not info["complete"]:
        print(f"{args.pair} seed {args.seed}: stopped at step {info['step']} of {sum(config.stage_steps.values())}; "
              f"rerun without --max-steps to resume from {args.out}")  # fmt: skip
        return 0
    kept = ""
    if "restart_gama_losses" in info:
        kept = f" (restart {info['restart']} of {config.restarts}; losses {info['restart_gama_losses']})"
        if len(info["averaged_restarts"]) > 1:
            kept = (f" (mean of restarts {info['averaged_restarts']} of {config.restarts}; losses "
                    f"{info['restart_gama_losses']}; lowest loss: restart {info['restart']})")
    print(f"{args.pair} seed {args.seed}: finished; best GAMA loss {info['gama_loss']:.4g} at step "
          f"{info['best_step']}{kept}; wrote {args.out}")  # fmt: skip
    return 0


def evaluate(
    directory: str | Path,
    data_root: str | Path | None = None,
    rollouts: int = 5,
    state_episodes: int = 5,
    bc_steps: int = 3000,
    seed: int = 0,
    progress: bool = False,
) -> dict[str, Any]:
    """The numbers ``gama evaluate`` prints, as a dict (also written to ``directory/evaluation.json``)."""
    from tqdm.auto import tqdm

    from gama.adapt import adapt_policy, behavioral_cloning, mean_return
    from gama.align import Alignment
    from gama.demos import load_task_set, transitions
    from gama.domains import get_domain, get_pair
    from gama.metrics import EVAL_SEED, expert_states, state_map_error
    from gama.rundir import atomic_write

    if rollouts < 1 or state_episodes < 1 or bc_steps < 1:
        raise UsageError(f"rollouts, state_episodes and bc_steps must be >= 1, got {rollouts}, {state_episodes}, "
                         f"{bc_steps}")  # fmt: skip
    alignment = Alignment.load(directory)
    pair = get_pair(alignment.pair)
    x, y = get_domain(pair.self_domain), get_domain(pair.expert_domain)
    task_set = load_task_set(pair.name, root=data_root) if x.target_tasks else None
    targets = list(task_set.target) if task_set is not None else []
    bar = tqdm(total=(pair.ground_truth is not None) + len(targets), desc=f"evaluate {pair.name}", disable=not progress)
    result: dict[str, Any] = {"pair": pair.name, "alignment": alignment.info}
    if pair.ground_truth is not None:
        # The tasks the alignment was trained on (pen<->cart aligns on one of the pendulum's five).
        states = expert_states(pair, alignment.info["tasks"], episodes=state_episodes)
        result["state_map_error"] = state_map_error(alignment.map_states, pair, states)
        if pair.ground_truth.symmetries:
            result["state_map_error_up_to_symmetry"] = state_map_error(
                alignment.map_states, pair, states, up_to_symmetry=True
            )
        bar.update()
    if targets:
        seeds = [EVAL_SEED + 7919 + k for k in range(rollouts)]
        result["target"] = {}
        for task in targets:
            obs, act, _ = transitions(task_set.target[task][1])
            expert_policy = behavioral_cloning(obs, act, seed=seed, steps=bc_steps)
            env = x.make(task)
            result["target"][task] = {
                "gama_pa": mean_return(env, adapt_policy(alignment, expert_policy), seeds),
                "gama_true_expert": mean_return(env, adapt_policy(alignment, y.expert(task)), seeds),
                "self_expert": mean_return(env, x.expert(task), seeds),
            }
            env.close()
            bar.update()
    bar.close()
    text = json.dumps(result, indent=2, allow_nan=False)
    atomic_write(Path(directory, "evaluation.json"), lambda tmp: tmp.write_text(text))
    return result


def _evaluate_command(args: argparse.Namespace) -> int:
    result = evaluate(args.dir, args.root, args.rollouts, args.state_episodes, args.bc_steps, args.seed,
                      progress=not args.no_progress)  # fmt: skip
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
