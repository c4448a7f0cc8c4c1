"""GAMA's training speed per seed: the default (``GamaConfig.for_pair``: half-length align stage for pen↔pen and the
reachers, the reachers' models stage batched) against the settings Table 1 had before (the one-task loop, 20,000 align
steps), per Table 1 pair, in one run on one machine.

Each pair's seed is trained as ``gama align`` trains it (its restarts, f^-1 included) with every stage cut to
``--steps-fraction`` of its steps; the settings alternate, ``--repeats`` times, and the fastest of each is kept (the
machine is shared). Seconds per seed are the measured seconds over the fraction (linear in the steps: each stage keeps
its per-step cost); steps are Algorithm 1's one-task steps.

    python -m benchmarks.gama_speed --root DIR [--pairs pen-pen ...] [--steps-fraction 0.05] [--repeats 2]
        [--variant NAME FIELD=VALUE ... [--variant ...]]

``--variant`` times another setting beside the default (a name and ``GamaConfig`` fields over the pair's defaults,
e.g. ``--variant disc64 discriminator_hidden=64,64``): how much arithmetic a lever saves, before its accuracy is
measured on Table 1's protocol.

With ``--profile STEPS``, instead: per pair and stage, where ``STEPS`` steps of the default spend their time
(torch.profiler's operators by self CPU time), and the milliseconds of one GAMA loss and one truth error.

With ``--compile STEPS``, instead: per pair and stage, the milliseconds of a step of the default eagerly against the
same run with its networks under ``torch.compile`` (:func:`compile_networks`), each timed over ``STEPS`` steps after
as many untimed ones (which include the compilation: the extra seconds they took are printed).
"""

from __future__ import annotations

import argparse
import time

import torch

from gama.cli.args import gama_override
from gama.config import GamaConfig
from gama.dataset_manifest import DatasetError
from gama.datasets import load_task_set
from gama.run import align
from gama.stages import Run

PAIRS = ("pen-pen", "pen-cart", "reach2-reach2tp2")
# Table 1's settings before the half-length align stage (the baseline) and the default.
SETTINGS = {"before": {"align_steps": 20000, "batched_models": False}, "default": {}}


def seed_steps(config: GamaConfig) -> int:
    """One-task steps of a seed: the models stage once (restarts reuse it), the other stages per restart."""
    return config.model_steps + config.restarts * (config.pretrain_steps + config.align_steps + config.inverse_steps)


def scaled(config: GamaConfig, fraction: float) -> GamaConfig:
    """``config`` with every stage at ``fraction`` of its steps (at least one)."""
    return GamaConfig.from_dict(
        {
            **config.to_dict(),
            **{
                f"{s}_steps": max(1, round(n * fraction))
                for s, n in (
                    ("model", config.model_steps),
                    ("pretrain", config.pretrain_steps),
                    ("align", config.align_steps),
                    ("inverse", config.inverse_steps),
                )
            },
        }
    )


def time_seed(task_set, config: GamaConfig, seed: int) -> float:
    """Seconds to train one seed under ``config`` (no run directory: checkpoints are not timed)."""
    started = time.perf_counter()
    align(task_set, seed=seed, config=config, progress=False)
    return time.perf_counter() - started


def profile(task_set, config: GamaConfig, steps: int) -> None:
    """Print each stage's per-step milliseconds and its operators' shares of self CPU time (top 8), then the
    evaluations' milliseconds, for the loop's ``steps`` steps from the start of each stage."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    run, start = Run(task_set, 0, config), 0
    for stage, n in config.stage_steps.items():
        run.step = start
        run.train_step()  # the stage's first step freezes and unfreezes modules: not timed
        with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
            began = time.perf_counter()
            for _ in range(steps):
                run.train_step()
            ms = (time.perf_counter() - began) / steps * 1e3
        events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
        total = sum(e.self_cpu_time_total for e in events)
        shares = ", ".join(f"{e.key} {e.self_cpu_time_total / total:.0%}" for e in events[:8])
        print(f"| {task_set.pair} | {stage} | {ms:.1f} | {shares} |", flush=True)
        start += n
    for name in ("gama_loss", "truth_error"):
        began = time.perf_counter()
        getattr(run, name)()
        print(f"| {task_set.pair} | {name} | {(time.perf_counter() - began) * 1e3:.0f} | one evaluation |")


def compile_networks(run: Run) -> str:
    """Put each network of ``run`` (the maps, their averages, every policy, the dynamics, and the discriminators
    unless the R1 penalty needs their double backward, which compiled graphs do not support) under
    ``torch.compile``, in place; returns what was compiled. (``nn.Module.compile()`` compiles nothing on torch
    2.13's CPU build: the wrapper ``torch.compile`` returns does.)"""
    for maps in {id(run.maps): run.maps, id(run.averaged): run.averaged}.values():
        for name in ("f", "g", "f_inv"):
            maps[name] = torch.compile(maps[name])
    groups = [run.policies] + ([run.discriminators] if run.config.grad_penalty == 0 else [])
    for networks in groups:
        for i, network in enumerate(networks):
            networks[i] = torch.compile(network)
    run.dynamics = torch.compile(run.dynamics)
    return "maps, policies, dynamics" + (", discriminators" if len(groups) == 2 else "")


def compare_compile(task_set, config: GamaConfig, steps: int) -> None:
    """Print, per stage, a step's milliseconds eagerly and with :func:`compile_networks`, in one process."""
    runs = {"eager": Run(task_set, 0, config), "compiled": Run(task_set, 0, config)}
    print(f"{task_set.pair}: compiled {compile_networks(runs['compiled'])}", flush=True)
    start = 0
    for stage, n in config.stage_steps.items():
        ms, warm_up = {}, {}
        for name, run in runs.items():
            run.step = start
            began = time.perf_counter()
            for _ in range(steps):
                run.train_step()
            warm_up[name] = time.perf_counter() - began
            began = time.perf_counter()
            for _ in range(steps):
                run.train_step()
            ms[name] = (time.perf_counter() - began) / steps * 1e3
        print(
            f"| {task_set.pair} | {stage} | {ms['eager']:.1f} | {ms['compiled']:.1f} | "
            f"{ms['eager'] / ms['compiled']:.2f} | {warm_up['compiled'] - warm_up['eager']:.1f} |",
            flush=True,
        )
        start += n


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", default=None, help="datasets root holding the pairs' task sets")
    parser.add_argument("--pairs", nargs="+", default=list(PAIRS))
    parser.add_argument("--steps-fraction", type=float, default=0.05, help="fraction of each stage's steps (0.05)")
    parser.add_argument("--repeats", type=int, default=2, help="alternating runs of each loop; the fastest kept")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", type=int, default=None, metavar="STEPS", help="profile the loop's stages instead")
    parser.add_argument(
        "--compile",
        type=int,
        default=None,
        metavar="STEPS",
        help="time each stage eagerly and under torch.compile instead",
    )
    parser.add_argument(
        "--variant",
        nargs="+",
        action="append",
        default=[],
        metavar="NAME FIELD=VALUE",
        help="another setting to time: a name and GamaConfig fields (repeatable)",
    )
    args = parser.parse_args(argv)
    settings = dict(SETTINGS)
    for name, *fields in args.variant:
        try:
            settings[name] = dict(gama_override(field) for field in fields)
        except argparse.ArgumentTypeError as error:
            parser.error(f"--variant {name}: {error}")
    for name in ("profile", "compile"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name} takes a number of steps, at least 1; got {getattr(args, name)}")
    try:
        task_sets = {pair: load_task_set(pair, root=args.root) for pair in args.pairs}
    except DatasetError as error:
        parser.error(str(error))
    torch.set_num_threads(1)  # align sets it too: one thread, as Table 1's worker processes run
    if args.profile is not None:
        print("| pair | stage | ms a step | self CPU time by operator |\n|---|---|---|---|")
        for pair in args.pairs:
            profile(task_sets[pair], GamaConfig.for_pair(pair), args.profile)
        return
    if args.compile is not None:
        print(f"torch {torch.__version__}, 1 thread, {args.compile} steps a stage after {args.compile} warm-up steps")
        print(
            "| pair | stage | eager: ms a step | compiled: ms a step | eager / compiled | compilation s |\n"
            "|---|---|---|---|---|---|"
        )
        for pair in args.pairs:
            compare_compile(task_sets[pair], GamaConfig.for_pair(pair), args.compile)
        return
    print(f"steps fraction {args.steps_fraction}, fastest of {args.repeats}, torch {torch.__version__}, 1 thread")
    others = [name for name in settings if name != "before"]
    print(
        "| pair | tasks | before: steps a seed | before: s a seed | "
        + " | ".join(f"{n}: steps a seed | {n}: s a seed | before / {n}" for n in others)
        + " |"
    )
    print("|---" * (4 + 3 * len(others)) + "|")
    for pair in args.pairs:
        task_set = task_sets[pair]
        full = {name: GamaConfig.for_pair(pair, **options) for name, options in settings.items()}
        seconds = {name: [] for name in settings}
        for _ in range(args.repeats):
            for name, config in full.items():
                short = scaled(config, args.steps_fraction)
                seconds[name].append(time_seed(task_set, short, args.seed) * seed_steps(config) / seed_steps(short))
        best = {name: min(s) for name, s in seconds.items()}
        cells = [f"{seed_steps(full[n]):,} | {best[n]:.0f} | {best['before'] / best[n]:.2f}" for n in others]
        print(
            f"| {pair} | {len(task_set.alignment)} | {seed_steps(full['before']):,} | {best['before']:.0f} | "
            + " | ".join(cells)
            + " |",
            flush=True,
        )


if __name__ == "__main__":
    main()
