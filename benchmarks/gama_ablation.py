"""Benchmark: GAMA's training recipe, one change at a time, from the paper's settings to the defaults.

Each row fits GAMA on a pair's alignment task set (the same held-out split as ``gama table1``: a fifth of
each task's self episodes, drawn with ``default_rng([seed, 0])``) and prints Table 1's metric as ``gama
table1`` does: on the self expert's own rollouts (also up to the domains' mirror) and on the held-out
self demonstrations, with the step the lowest GAMA loss selected and the wall time. The first row is the
paper's appendix and the released code (lambda = 1e-3, discriminator rate 1e-5, map rate 1e-4, 8,000
alignment steps, no averaging, selection over the whole run); each later row adds one change up to
:class:`gama.config.GamaConfig`'s defaults, then single changes to the defaults (among them pen-pen's
three-step discriminators), the last rows the reachers' settings and changes to them (each row is one
run: restarts are not part of the benchmark). The fitted models' rate is constant (``model_lr_decay`` off, as
it was before that option existed) except in the rows that say otherwise.

    python -m benchmarks.gama_ablation --pair pen-pen --seed 0 [--rows paper lambda ...] [--root DIR]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gama.config import GamaConfig
from gama.datasets import load_task_set
from gama.demos import held_out_split
from gama.metrics import expert_states, state_map_error
from gama.run import align

PAPER = {
    "adversarial_weight": 1e-3,
    "discriminator_lr": 1e-5,
    "map_lr": 1e-4,
    "align_steps": 8000,
    "map_average": 0.0,
    "lr_decay": False,
    "select_after": 0.0,
    "grad_penalty": 0.0,
    "model_lr_decay": False,
}
_FAST = {"adversarial_weight": 1.0, "discriminator_lr": 3e-4, "map_lr": 3e-4, "align_steps": 20000}
_AVERAGED = {**_FAST, "map_average": 0.999, "select_after": 0.5}
_DEFAULTS = {**_AVERAGED, "lr_decay": True}
_R1 = {"grad_penalty": 10.0, "discriminator_lr": 1e-3}
_REACHER = {**_DEFAULTS, **_R1, "model_steps": 20000}
_REACHER_WINDOWS = {**_REACHER, "demo_discriminator": True, "transition_features": True}  # the reachers' defaults
ROWS: dict[str, tuple[str, dict]] = {
    "paper": ("the paper's appendix and the released code", {}),
    "lambda0.1": ("lambda 0.1, discriminator rate 1e-4", {"adversarial_weight": 0.1, "discriminator_lr": 1e-4}),
    "lambda1": ("lambda 1, discriminator rate 1e-4", {"adversarial_weight": 1.0, "discriminator_lr": 1e-4}),
    "r1": ("+ R1 penalty 1", {"adversarial_weight": 1.0, "discriminator_lr": 1e-4, "grad_penalty": 1.0}),
    "long": (
        "lambda 1, discriminator rate 1e-4, 20k steps",
        {"adversarial_weight": 1.0, "discriminator_lr": 1e-4, "align_steps": 20000},
    ),
    "fast": ("lambda 1, both rates 3e-4, 20k steps", _FAST),
    "averaged": ("+ averaged maps (0.999), selection in the second half", _AVERAGED),
    "defaults": ("+ cosine rate decay (= GamaConfig defaults before model_lr_decay)", _DEFAULTS),
    "defaults-models-decay": (
        "+ cosine decay of the fitted models' rate (= GamaConfig defaults)",
        {**_DEFAULTS, "model_lr_decay": True},
    ),
    "defaults-40k": ("defaults with 40k alignment steps", {**_DEFAULTS, "align_steps": 40000}),
    "lambda3": ("defaults with lambda 3", {**_DEFAULTS, "adversarial_weight": 3.0}),
    "lambda10": ("defaults with lambda 10", {**_DEFAULTS, "adversarial_weight": 10.0}),
    "models20k": ("defaults with 20k model steps", {**_DEFAULTS, "model_steps": 20000}),
    "steps3": (
        "defaults with three-step discriminators (pen-pen's PAIR_DEFAULTS)",
        {**_DEFAULTS, "discriminator_steps": 3},
    ),
    "steps4": ("defaults with four-step discriminators", {**_DEFAULTS, "discriminator_steps": 4}),
    "steps5": ("defaults with five-step discriminators", {**_DEFAULTS, "discriminator_steps": 5}),
    "demo3": (
        "defaults with three-step demonstration-window discriminators",
        {**_DEFAULTS, "discriminator_steps": 3, "demo_discriminator": True},
    ),
    "demo3-tf": (
        "+ transition features (pen-pen's PAIR_DEFAULTS before model_lr_decay, but for its restarts)",
        {**_DEFAULTS, "discriminator_steps": 3, "demo_discriminator": True, "transition_features": True},
    ),
    "r1-small": (
        "defaults + R1 penalty 1, discriminator rate 1e-3",
        {**_DEFAULTS, "grad_penalty": 1.0, "discriminator_lr": 1e-3},
    ),
    "reacher": ("defaults + R1 penalty 10, discriminator rate 1e-3", {**_DEFAULTS, **_R1}),
    "reacher-models20k": ("+ 20k model steps", _REACHER),
    "reacher-steps3": ("+ three-step discriminators", {**_REACHER, "discriminator_steps": 3}),
    "reacher-lambda3": ("+ lambda 3", {**_REACHER, "adversarial_weight": 3.0}),
    "reacher-demo": ("+ demonstration-window discriminators", {**_REACHER, "demo_discriminator": True}),
    "reacher-demo-tf": (
        "+ demonstration windows with transition features (the reachers' PAIR_DEFAULTS before "
        "model_lr_decay, one restart)",
        _REACHER_WINDOWS,
    ),
    "reacher-demo2-tf": (
        "+ two-step demonstration windows with transition features",
        {**_REACHER_WINDOWS, "discriminator_steps": 2},
    ),
    "reacher-demo3-tf": (
        "+ three-step demonstration windows with transition features",
        {**_REACHER_WINDOWS, "discriminator_steps": 3},
    ),
    "reacher-demo-tf-lambda3": (
        "+ demonstration windows with transition features, lambda 3",
        {**_REACHER_WINDOWS, "adversarial_weight": 3.0},
    ),
    "reacher-demo-tf-r1": (
        "+ demonstration windows with transition features, R1 penalty 1",
        {**_REACHER_WINDOWS, "grad_penalty": 1.0},
    ),
    "reacher-demo-tf-lambda0.5": (
        "+ demonstration windows with transition features, lambda 0.5",
        {**_REACHER_WINDOWS, "adversarial_weight": 0.5},
    ),
    "reacher-demo-tf-models40k": (
        "+ demonstration windows with transition features, 40k model steps",
        {**_REACHER_WINDOWS, "model_steps": 40000},
    ),
    "reacher-demo-tf-decay40k": (
        "+ demonstration windows with transition features, 40k model steps on a cosine "
        "rate (the reachers' PAIR_DEFAULTS, one restart)",
        {**_REACHER_WINDOWS, "model_steps": 40000, "model_lr_decay": True},
    ),
    "reacher-models40k": ("with 40k model steps", {**_REACHER, "model_steps": 40000}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pair", default="pen-pen")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--root", default=None, help="datasets root (made with `gama data make PAIR --full`)")
    args = parser.parse_args()
    task_set = load_task_set(args.pair, root=args.root)
    train, held_out = held_out_split(task_set, np.random.default_rng([args.seed, 0]))
    states = expert_states(args.pair, list(train.alignment))
    print(
        f"| {args.pair}, seed {args.seed} | expert rollouts | up to the mirror | held-out demonstrations | "
        "selected step | seconds |"
    )
    print("|---|---|---|---|---|---|")
    for name in args.rows:
        title, changes = ROWS[name]
        config = GamaConfig(**{**PAPER, **changes, "inverse_steps": 0})
        started = time.perf_counter()
        alignment = align(train, seed=args.seed, config=config)
        seconds = time.perf_counter() - started
        errors = [
            state_map_error(alignment.map_states, args.pair, obs, up_to_symmetry=sym)
            for obs, sym in ((states, False), (states, True), (held_out, False))
        ]
        print(
            f"| {name}: {title} | " + " | ".join(f"{e:.3f}" for e in errors) + f" | {alignment.info['best_step']} | "
            f"{seconds:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
