"""Benchmark: does a proxy row's reward rank the task's solution above what its SAC learned?

For each finished proxy row (``cca-rl`` ... ``gw-rl``, ``truth-rl``) of a ``gama dail`` output, the row's trained
SAC policy and the self expert (the baseline) each run on that row's own proxy reward
(:func:`gama.dail.methods.proxy_envs`: the same map, demonstrations and seed as the run) from the grid's scored
reset seeds, and both proxy returns are printed with their ratio, SAC / expert. The rewards are at most 0, so a
ratio above 1 means the expert scores better on the proxy than SAC: the reward points at the task and the RL step
fell short of it at the run's budget. A ratio below 1 with the task failed means SAC beat the expert on the proxy
without solving the task: the proxy reward, through its map, pays for something else. The success column is the
run's own score (``results.json``), the expert's is 1 by definition of the normalisation. Where a task ends on
success (write, push), any negative reward pays for ending the episode, so the proxy reward per step is printed as
well (total reward over total steps, SAC / expert): the reward's own preference, whatever the episodes' lengths.

    python -m benchmarks.dail_proxy_returns --results DAIL_OUT [--root DIR] [--problems V-R2W ...] [--methods ...]
        [--seeds 0 1]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gama.dail.curves import rl_run_dir, score_key
from gama.dail.methods import METHODS, BCSettings, Inputs, eval_seeds, method_policy, proxy_envs
from gama.dail.problems import PROBLEMS, get_problem
from gama.dail.rl import SACSettings
from gama.dail.sac_checkpoints import CHECKPOINT
from gama.datasets import load_task_set
from gama.domains import get_domain
from gama.experiment import mean_std
from gama.rollouts import rollout

ROWS = tuple(m.name for m in METHODS.values() if m.sac and m.state_map)  # SAC on a proxy reward


def _finished(
    scores: dict, problems: list[str], methods: list[str], seeds: list[int] | None
) -> list[tuple[str, str, int, int, int]]:
    """(problem, method, N, K, seed) of every score in ``scores`` of the chosen proxy rows and seeds (None: all)."""
    jobs = []
    for key in scores:
        problem, method, n, k, seed = key.split(" ")
        if problem in problems and method in methods and (seeds is None or int(seed[5:]) in seeds):
            jobs.append((problem, method, int(n[2:]), int(k[2:]), int(seed[5:])))
    return sorted(jobs)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True, help="a `gama dail` output directory")
    parser.add_argument("--root", default=None, help="datasets root holding the problems' task sets")
    parser.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--methods", nargs="+", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="grid seeds (default: every finished one)")
    args = parser.parse_args(argv)
    if not (args.results / "results.json").is_file():
        parser.error(f"{args.results / 'results.json'} is missing: --results takes a `gama dail` output directory")
    results = json.loads((args.results / "results.json").read_text())
    scores, settings = results["scores"], results["settings"]
    rl = SACSettings(**{**settings["rl"], "hidden": tuple(settings["rl"]["hidden"])})
    jobs = _finished(scores, args.problems, args.methods, args.seeds)
    if not jobs:
        parser.error(
            f"{args.results / 'results.json'} holds no finished score of {args.methods} on {args.problems}"
            + ("" if args.seeds is None else f" for seeds {args.seeds}")
        )
    print(
        f"SAC {rl.steps} steps; proxy return per episode, over the target tasks x {settings['rollouts']} "
        "scored episodes (mean ± sample std over those episodes):\n"
    )
    print(
        "| problem | method | N | K | seed | SAC's task score | SAC's proxy return | expert's proxy return | "
        "SAC / expert | per step: SAC / expert |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    runs = {job: rl_run_dir(args.results, *job) for job in jobs}
    missing = [str(run) for run in runs.values() if not (run / CHECKPOINT).is_file()]
    if missing:  # method_policy would train it again
        parser.error(
            f"{missing[0]} holds no SAC checkpoint although results.json scores it: --results takes the "
            "`gama dail` output directory as the grid left it"
        )
    task_sets = {pair: load_task_set(pair, args.root) for pair in {get_problem(job[0]).pair for job in jobs}}
    for (name, method, n, k, seed), run in runs.items():
        problem = get_problem(name)
        task_set, x = task_sets[problem.pair], get_domain(problem.self_domain)
        inputs = Inputs(problem, task_set, n, k, seed, hyper=settings["baselines"])
        envs = proxy_envs(inputs, METHODS[method].state_map)
        sac = method_policy(
            method, problem, task_set, None, n, k, seed, BCSettings(), rl=rl, run_dir=run, progress=False
        )
        returns, steps = {"sac": [], "expert": []}, {"sac": 0, "expert": 0}
        for task, env in envs.items():
            for who, policy in (("sac", sac(task)), ("expert", x.expert(task))):
                for episode in (rollout(env, policy, s) for s in eval_seeds(seed, settings["rollouts"])):
                    returns[who].append(episode["return"])
                    steps[who] += len(episode["actions"])
        (sac_mean, sac_std), (expert_mean, expert_std) = mean_std(returns["sac"]), mean_std(returns["expert"])
        per_step = {who: sum(returns[who]) / steps[who] for who in steps}
        got = scores[score_key(name, method, n, k, seed)]["score"]
        print(
            f"| {name} | {method} | {n} | {k} | {seed} | {got:.3f} | {sac_mean:.1f} ± {sac_std:.1f} | "
            f"{expert_mean:.1f} ± {expert_std:.1f} | {sac_mean / expert_mean:.2f} | "
            f"{per_step['sac'] / per_step['expert']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
