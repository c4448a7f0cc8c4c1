"""SAC's learning curve and speed on a DAIL problem's target tasks with the true reward (D-R2R's 12 corner goals by
default): the sanity row of the transfer baselines (docs/dail-baselines.md) scored every ``--every`` environment
steps of one run, to choose the budget.

One SAC of :class:`gama.dail.rl.SACSettings` (its defaults, the budget set to ``--steps``, the hidden layers to
``--hidden`` if given; one thread) trains on
the self domain's multi-task env, as ``gama dail``'s sac-true does; every ``--every`` steps its deterministic
policy is scored as the grid scores it (:func:`gama.dail.methods.score`: ``--rollouts`` episodes per target task
from grid seed ``--seed``'s reset seeds). Each row: steps, the success rate and mean return, wall minutes so far,
and the training's steps per second over the last stretch (wall, and per CPU second) with the load average
(the first stretch includes the ``learning_starts`` uniform warm-up steps, which cost no gradient step).

    python -m benchmarks.dail_sac [--problem D-R2R] [--steps 50000] [--every 10000] [--seed 0] [--rollouts 5]
        [--hidden 256 256]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

from gama.dail.methods import eval_seeds, score
from gama.dail.problems import PROBLEMS, get_problem
from gama.dail.proxy import MultiTaskEnv
from gama.dail.rl import SACPolicy, SACSettings, new_sac
from gama.domains import get_domain


def main(argv: list[str] | None = None) -> None:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default="D-R2R", choices=list(PROBLEMS), help="a DAIL problem (default D-R2R)")
    parser.add_argument("--steps", type=int, default=50_000, help="environment steps in all (default 50000)")
    parser.add_argument("--every", type=int, default=10_000, help="score every this many steps (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=5, help="scored episodes per target task (default 5)")
    parser.add_argument("--hidden", type=int, nargs="+", default=None, help="hidden layer sizes (default SACSettings')")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    settings = replace(SACSettings(), steps=args.steps, **({"hidden": tuple(args.hidden)} if args.hidden else {}))
    problem = get_problem(args.problem)
    x = get_domain(problem.self_domain)
    model = new_sac(MultiTaskEnv({task: x.make(task) for task in problem.targets}), settings, args.seed)
    print(f"{settings}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start")
    print("| steps | success | return | wall min | steps/s wall | steps/s CPU | load |")
    print("|---|---|---|---|---|---|---|")
    start = time.perf_counter()
    while model.num_timesteps < args.steps:
        wall, cpu, before = time.perf_counter(), time.process_time(), model.num_timesteps
        model.learn(min(args.every, args.steps - before), reset_num_timesteps=False)
        done = model.num_timesteps - before
        rate_wall, rate_cpu = done / (time.perf_counter() - wall), done / (time.process_time() - cpu)
        result = score(problem, lambda task: SACPolicy(model), eval_seeds(args.seed, args.rollouts))
        print(
            f"| {model.num_timesteps} | {result['score']:.3f} | {result['return']:.2f} | "
            f"{(time.perf_counter() - start) / 60:.1f} | {rate_wall:.1f} | {rate_cpu:.1f} | "
            f"{os.getloadavg()[0]:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
