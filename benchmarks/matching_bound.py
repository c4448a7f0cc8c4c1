"""Benchmark: how near the ground truth a map can be that carries one domain's demonstrations onto the other's.

For each pair, ``gama.metrics.matching_distance`` at the ground truth on its alignment demonstrations: the
Wasserstein-1 distance between the ground truth's image of the self demonstration states and the expert
demonstration states (on the ground truth's dims), a lower bound on Table 1's error over those states for
any map whose image of them is distributed as the expert's (what GAMA's discriminators and GW's coupling
ask for), beside the same estimate between two halves of the expert's own episodes (its sampling floor)
and their ratio. With ``--results`` (Table 1 ``results.json`` files) it adds GAMA's error on the held-out
demonstrations, the states the bound speaks of, and the paper's number for the pair. With ``--runs``
(saved alignments) a second table sets each learned map's distance beside the ground truth's on the same
samples: whether the learned map matches the two sets at all, and whether better than the ground truth.

    python -m benchmarks.matching_bound --root DIR [--pairs ...] [--results OUT/results.json ...] [--runs RUN ...]
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import numpy as np

from gama.alignment import Alignment
from gama.datasets import load_task_set
from gama.metrics import matching_distance
from gama.table1 import PAPER, PAPER_ROW

PAIRS = ("pen-pen", "pen-cart", "pen-cart50", "reach2-reach2tp2")


def held_out_errors(paths: list[str]) -> dict[str, list[float]]:
    """GAMA's per-seed errors on the held-out demonstrations, by pair, from Table 1 ``results.json`` files."""
    found: dict[str, list[float]] = {}
    for path in paths:
        for key, fit in json.loads(Path(path).read_text()).get("fits", {}).items():
            pair, method, _ = key.split(" ")  # table1.fit_key
            if method == "gama":
                found.setdefault(pair, []).append(fit["error_held_out"])
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", default=None, help="datasets root holding the pairs' task sets")
    parser.add_argument("--pairs", nargs="+", default=list(PAIRS), help="pairs with a ground truth")
    parser.add_argument("--samples", type=int, default=2000, help="states a side in each transport problem")
    parser.add_argument("--seed", type=int, default=0, help="seed of the state samples")
    parser.add_argument("--results", nargs="*", default=[], help="Table 1 results.json files (GAMA's column)")
    parser.add_argument("--runs", nargs="*", default=[], help="saved alignments to compare with the ground truth")
    args = parser.parse_args()

    task_set = functools.cache(lambda pair: load_task_set(pair, root=args.root))  # each pair's set loaded once

    def distance(pair: str, map_states=None):
        return matching_distance(pair, task_set(pair), map_states, args.samples, np.random.default_rng(args.seed))

    gama = held_out_errors(args.results)
    print(
        "| pair | bound: W1(truth's image, expert) | floor: W1(expert, expert) | bound / floor | "
        "GAMA, held-out demonstrations | paper (expert rollouts) |"
    )
    print("|---|---|---|---|---|---|")
    truths = {}
    for pair in args.pairs:
        truths[pair] = result = distance(pair)
        errors = np.array(gama.get(pair, []))
        measured = f"{errors.mean():.3f} ± {errors.std(ddof=1):.3f} ({len(errors)} seeds)" if len(errors) > 1 else ""
        paper = PAPER.get(PAPER_ROW.get(pair, ""), {}).get("gama", "")
        ratio = result.distance / result.floor if result.floor else float("inf")  # a floor of 0: identical halves
        print(f"| {pair} | {result.distance:.3f} | {result.floor:.3f} | {ratio:.2f} | {measured} | {paper} |")
    if args.runs:
        print("\n| run | W1(learned image, expert) | W1(truth's image, expert) | tasks where the learned is nearer |")
        print("|---|---|---|---|")
        for run in args.runs:
            alignment = Alignment.load(run)
            pair = alignment.pair
            truth = truths[pair] if pair in truths else distance(pair)
            learned = distance(pair, alignment.map_states)
            nearer = sum(learned.by_task[t][0] < truth.by_task[t][0] for t in truth.by_task)
            print(f"| {run} | {learned.distance:.3f} | {truth.distance:.3f} | {nearer} of {len(truth.by_task)} |")


if __name__ == "__main__":
    main()
