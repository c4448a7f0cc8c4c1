"""``gama align`` (learn an alignment by GAMA) and ``gama evaluate`` (Table 1's metric and zero-shot GAMA-PA)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

__all__ = ["register", "evaluate"]


def register(subparsers: argparse._SubParsersAction) -> None:
    from gama.align import GamaConfig

    p = subparsers.add_parser(
        "align",
        help="learn a state map f and action map g between a pair's domains by GAMA (Algorithm 1)",
        description="Learn an MDP alignment (f, g, f^-1) from the pair's alignment task set by GAMA. The run "
        "directory receives checkpoint.pt (resumable: rerun the same command after an interruption), "
        "log.csv (and with --tensorboard the same numbers for TensorBoard), and when done the alignment "
        "(alignment.json, alignment.pt) for `gama evaluate`. "
        "Every GamaConfig field can be overridden. The defaults are the paper's where they worked and measured "
        "departures where they did not; each pair adds its own measured settings (gama.align.PAIR_DEFAULTS: the "
        "discriminators compare windows of the demonstrations themselves, the reachers' take a gradient penalty). "
        "See docs/gama.md.",
    )
    p.add_argument("pair", help="a registered pair, e.g. pen-pen (see `gama envs`)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed and data: same result)")
    p.add_argument("--out", required=True, type=Path, help="run directory (created; resumed if it holds a checkpoint)")
    p.add_argument("--data", type=Path, default=None, help="demonstration root (default: the data module's default)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (resume later)")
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
            config.add_argument(flag, type=_sizes, default=None, metavar="N,N", help=f"default {_fmt(field.default)}")
        else:
            config.add_argument(flag, type=type(field.default), default=None, help=f"default {field.default}")
    p.set_defaults(func=_align_command)

    p = subparsers.add_parser(
        "evaluate",
        help="score a learned alignment: Table 1's state-map error and zero-shot GAMA-PA returns",
        description="Evaluate the alignment in DIR: (1) Table 1's metric, the mean l2 distance between f and the "
        "pair's ground-truth state map on self-domain states from fresh expert rollouts (not used in training); "
        "(2) zero-shot GAMA-PA on each target task: fit pi_y,T by behavioural cloning on the expert's target "
        "demonstrations and run g . pi_y,T . f in the self domain (mean undiscounted return over the rollouts), "
        "next to the self expert's return. Writes DIR/evaluation.json.",
    )
    p.add_argument("dir", type=Path, help="a finished `gama align` run directory (or a saved Alignment)")
    p.add_argument("--data", type=Path, default=None, help="demonstration root (default: the data module's default)")
    p.add_argument("--rollouts", type=int, default=5, help="GAMA-PA rollouts per target task (paper: 5)")
    p.add_argument("--state-episodes", type=int, default=5, help="expert episodes per alignment task for the metric")
    p.add_argument("--bc-steps", type=int, default=3000, help="behavioural-cloning steps for each pi_y,T")
    p.add_argument("--seed", type=int, default=0, help="seed of the behavioural cloning")
    p.set_defaults(func=_evaluate_command)


def _sizes(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer sizes like 200,200, got {text!r}") from None


def _fmt(sizes: tuple[int, ...]) -> str:
    return ",".join(map(str, sizes))


def _align_command(args: argparse.Namespace) -> int:
    from gama.align import GamaConfig, align
    from gama.demos import load_task_set

    overrides = {
        f.name: getattr(args, f.name) for f in dataclasses.fields(GamaConfig) if getattr(args, f.name) is not None
    }
    config = GamaConfig.for_pair(args.pair, **overrides)
    task_set = load_task_set(args.pair, root=args.data)
    alignment = align(task_set, seed=args.seed, config=config, out=args.out, progress=not args.no_progress,
                      max_steps=args.max_steps, tensorboard=args.tensorboard)  # fmt: skip
    info = alignment.info
    state = "finished" if info["complete"] else f"stopped at step {info['step']} (rerun to resume)"
    kept = ""
    if "restart_gama_losses" in info:
        kept = f" (restart {info['restart']} of {config.restarts}; losses {info['restart_gama_losses']})"
        if len(info["averaged_restarts"]) > 1:
            kept = (f" (mean of restarts {info['averaged_restarts']} of {config.restarts}; losses "
                    f"{info['restart_gama_losses']}; lowest loss: restart {info['restart']})")
    print(f"{args.pair} seed {args.seed}: {state}; best GAMA loss {info['gama_loss']} at step {info['best_step']}"
          + kept)
    return 0


def evaluate(
    directory: str | Path,
    data_root: str | Path | None = None,
    rollouts: int = 5,
    state_episodes: int = 5,
    bc_steps: int = 3000,
    seed: int = 0,
) -> dict[str, Any]:
    """The numbers ``gama evaluate`` prints, as a dict (also written to ``directory/evaluation.json``)."""
    from gama.adapt import adapt_policy, behavioral_cloning, mean_return
    from gama.align import Alignment
    from gama.domains import get_domain, get_pair
    from gama.metrics import EVAL_SEED, expert_states, state_map_error

    alignment = Alignment.load(directory)
    pair = get_pair(alignment.pair)
    x, y = get_domain(pair.self_domain), get_domain(pair.expert_domain)
    result: dict[str, Any] = {"pair": pair.name, "alignment": alignment.info}
    if pair.ground_truth is not None:
        # The tasks the alignment was trained on (pen<->cart aligns on one of the pendulum's five).
        states = expert_states(pair, alignment.info["tasks"], episodes=state_episodes)
        result["state_map_error"] = state_map_error(alignment.map_states, pair, states)
        if pair.ground_truth.symmetries:
            result["state_map_error_up_to_symmetry"] = state_map_error(
                alignment.map_states, pair, states, up_to_symmetry=True
            )
    if x.target_tasks:
        from gama.demos import load_task_set, transitions

        task_set = load_task_set(pair.name, root=data_root)
        seeds = [EVAL_SEED + 7919 + k for k in range(rollouts)]
        result["target"] = {}
        for task in task_set.target:
            obs, act, _ = transitions(task_set.target[task][1])
            expert_policy = behavioral_cloning(obs, act, seed=seed, steps=bc_steps)
            env = x.make(task)
            result["target"][task] = {
                "gama_pa": mean_return(env, adapt_policy(alignment, expert_policy), seeds),
                "gama_true_expert": mean_return(env, adapt_policy(alignment, y.expert(task)), seeds),
                "self_expert": mean_return(env, x.expert(task), seeds),
            }
            env.close()
    Path(directory, "evaluation.json").write_text(json.dumps(result, indent=2))
    return result


def _evaluate_command(args: argparse.Namespace) -> int:
    result = evaluate(args.dir, args.data, args.rollouts, args.state_episodes, args.bc_steps, args.seed)
    print(
        f"pair {result['pair']}  (alignment seed {result['alignment']['seed']}, best step {result['alignment']['best_step']})"
    )
    if "state_map_error" in result:
        print(f"Table 1 state-map error (mean l2 to the ground truth): {result['state_map_error']:.4f}")
    if "state_map_error_up_to_symmetry" in result:
        print(f"  up to the domains' mirror: {result['state_map_error_up_to_symmetry']:.4f}")
    if result.get("target"):
        print(f"{'target task':<24}{'GAMA-PA':>12}{'g.pi*_y.f':>12}{'self expert':>14}")
        for task, r in result["target"].items():
            print(f"{task:<24}{r['gama_pa']:>12.2f}{r['gama_true_expert']:>12.2f}{r['self_expert']:>14.2f}")
    return 0
