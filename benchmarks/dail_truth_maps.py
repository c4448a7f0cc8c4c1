"""Benchmark: GAMA-PA and GAMA-DA through the exact ground truth against the same through GAMA's learned maps.

For each DAIL problem whose pair has a :class:`gama.alignment.TruthAlignment` (D-R2R, D-R2P, V-R2R, V-R2W), the two
methods are fitted and scored as ``gama dail`` does (the same target demonstrations, cloning, seeds and scored
episodes, read from its ``results.json``) with the ground truth in the place of the alignment: what a perfect
alignment would give. Beside them the run's own GAMA-PA, GAMA-DA and Self-Demo at the same K and its largest N, all
normalised by the run's references of the same seed (0 = uniform-random policy, 1 = self expert); the last columns
are learned / truth. A learned map that scores as its ground truth leaves nothing to the alignment; a gap that the
ground truth shares is the expert domain's demonstrations' (or the cloning's), not the map's.

    python -m benchmarks.dail_truth_maps --results DAIL_OUT [--root DIR] [--problems D-R2P ...] [--k 50]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gama.alignment import TruthAlignment, has_truth_alignment
from gama.dail.curves import score_key
from gama.dail.methods import BCSettings, eval_seeds, method_policy, score
from gama.dail.problems import PROBLEMS, get_problem, normalised
from gama.datasets import load_task_set
from gama.experiment import mean_std

WITH_TRUTH = tuple(name for name, problem in PROBLEMS.items() if has_truth_alignment(problem.pair))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True, help="a `gama dail` output directory")
    parser.add_argument("--root", default=None, help="datasets root holding the problems' task sets")
    parser.add_argument("--problems", nargs="+", default=list(WITH_TRUTH), choices=list(WITH_TRUTH))
    parser.add_argument("--n", type=int, default=12, help="the alignment tasks of the run's learned alignments")
    parser.add_argument("--k", type=int, default=50, help="target demonstrations per target task")
    args = parser.parse_args(argv)
    if not (args.results / "results.json").is_file():
        parser.error(f"{args.results / 'results.json'} is missing: --results takes a `gama dail` output directory")
    results = json.loads((args.results / "results.json").read_text())
    scores, settings = results["scores"], results["settings"]
    bc = BCSettings(steps=settings["bc"]["steps"], hidden=tuple(settings["bc"]["hidden"]))
    n = args.n  # the learned alignments' N
    print(f"N = {n}, K = {args.k}, normalised task scores, mean ± sample std over the seeds:\n")
    print(
        "| problem | seeds | GAMA-PA, learned | GAMA-PA, truth | GAMA-DA, learned | GAMA-DA, truth | Self-Demo | "
        "learned / truth: PA | DA |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.problems:
        problem = get_problem(name)
        task_set, truth = load_task_set(problem.pair, args.root), TruthAlignment(problem.pair)
        learned_keys = [
            key for key in scores if key.startswith(score_key(name, "gama-pa", n, args.k, 0).removesuffix("0"))
        ]
        seeds = sorted(int(key.rsplit("seed=", 1)[1]) for key in learned_keys)
        if not seeds:
            parser.error(
                f"{args.results / 'results.json'} holds no {name} GAMA-PA score at N = {n}, K = {args.k}: "
                "choose them with --n and --k"
            )
        cells: dict[str, list[float]] = {}
        for seed in seeds:
            refs = [scores[score_key(name, m, 0, 0, seed)]["score"] for m in ("random-policy", "self-expert")]
            for method in ("gama-pa", "gama-da"):
                policy_for = method_policy(method, problem, task_set, truth, n, args.k, seed, bc)
                got = score(problem, policy_for, eval_seeds(seed, settings["rollouts"]))["score"]
                cells.setdefault(f"{method} truth", []).append(normalised(got, *refs))
                learned = scores[score_key(name, method, n, args.k, seed)]["score"]
                cells.setdefault(f"{method} learned", []).append(normalised(learned, *refs))
            demo = scores[score_key(name, "self-demo", 0, args.k, seed)]["score"]
            cells.setdefault("self-demo", []).append(normalised(demo, *refs))
        stats = {key: mean_std(values) for key, values in cells.items()}
        shown = [
            f"{stats[c][0]:.2f} ± {stats[c][1]:.2f}"
            for c in ("gama-pa learned", "gama-pa truth", "gama-da learned", "gama-da truth", "self-demo")
        ]
        ratios = [
            stats[f"{m} learned"][0] / stats[f"{m} truth"][0] if stats[f"{m} truth"][0] else float("nan")
            for m in ("gama-pa", "gama-da")
        ]
        print(f"| {name} | {len(seeds)} | " + " | ".join(shown) + " | " + " | ".join(f"{r:.2f}" for r in ratios) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
