"""The audit's sweep against brute force, and what a range of the certificate costs.

1. The ratio: for a few MDP pairs of each pair of sizes, every case of every theorem goes once through the exact
   checkers (``check_theorem1``, ``check_theorem2_forward``, ``check_theorem2_converse``, each variant's verdict:
   the baseline, what a user would write) and once through the sweep's tables
   (:func:`alignability.sweep.expert_tallies`). The counts must agree; the table prints seconds per pair of each.
2. A range's cost: seconds per unit (one expert MDP against every self MDP of the range) for a sample of expert
   classes of each size, and the estimate for the whole range on ``--jobs`` processes.

    python -m benchmarks.audit_sweep [--pairs 2] [--experts 4] [--self 3x2] [--expert 3x2] [--jobs 2] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from itertools import product

import numpy as np

from alignability.case_tables import all_maps
from alignability.certificate import Range
from alignability.mdp import FiniteMDP
from alignability.small_mdps import mdps_of_size
from alignability.sweep import _covering_policies, _policies, blocks, expert_tallies
from alignability.theorems import STATEMENTS, check_theorem1, check_theorem2_converse, check_theorem2_forward, variants


def brute_force(mx: FiniteMDP, my: FiniteMDP) -> dict[str, dict[str, tuple[int, int]]]:
    """(met, held) per variant, every case through the exact checkers."""
    phis, psis = all_maps(mx.n_states, my.n_states).tolist(), all_maps(mx.n_actions, my.n_actions).tolist()
    sections = list(product(range(mx.n_actions), repeat=my.n_actions))
    checks = {
        "theorem1": (
            check_theorem1(mx, my, (p, q), g, pi) for p in phis for q in psis for g in sections for pi in _policies(my)
        ),
        "theorem2-forward": (
            check_theorem2_forward(mx, my, (p, q), pi) for p in phis for q in psis for pi in _covering_policies(my)
        ),
        "theorem2-converse": (
            check_theorem2_converse(mx, my, f, g, pi)
            for g in sections
            for pi in sorted(set(_policies(my)) | set(_covering_policies(my)))
            for f in phis
        ),
    }
    out = {t: {n: [0, 0] for n in variants(t)} for t in STATEMENTS}
    for theorem, cases in checks.items():
        for check in cases:
            for name in variants(theorem):
                verdict = check.verdict(name)
                out[theorem][name][0] += verdict != "vacuous"
                out[theorem][name][1] += verdict == "certificate"
    return {t: {n: tuple(v) for n, v in by.items()} for t, by in out.items()}


def _size(text: str) -> tuple[int, int]:
    states, actions = text.split("x")
    return int(states), int(actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=2, help="pairs per pair of sizes for the ratio (default 2)")
    parser.add_argument("--experts", type=int, default=4, help="expert classes per size for the cost (default 4)")
    parser.add_argument("--self", dest="self_size", type=_size, default=(3, 2), help="self range (default 3x2)")
    parser.add_argument("--expert", dest="expert_size", type=_size, default=(3, 2), help="expert range (3x2)")
    parser.add_argument("--jobs", type=int, default=2, help="processes the estimate assumes (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    by_size = {size: mdps_of_size(*size) for size in [(2, 2), (3, 2)]}

    print("| self | expert | pairs | brute force (s/pair) | tables (s/pair) | brute force / tables | counts equal |")
    print("|---|---|---:|---:|---:|---:|---|")
    for x_size, y_size in product(by_size, by_size):
        xs = [by_size[x_size][i] for i in rng.choice(len(by_size[x_size]), args.pairs, replace=False)]
        ys = [by_size[y_size][i] for i in rng.choice(len(by_size[y_size]), args.pairs, replace=False)]
        slow = fast = 0.0
        equal = True
        for mx, my in zip(xs, ys):
            start = time.perf_counter()
            reference = brute_force(mx, my)
            slow += time.perf_counter() - start
            start = time.perf_counter()
            tallies = expert_tallies(my, blocks([mx]), keep=0)
            fast += time.perf_counter() - start
            equal &= all(
                (tallies[t][n].met, tallies[t][n].held) == reference[t][n] for t in STATEMENTS for n in variants(t)
            )
        n = len(xs)
        print(f"| {x_size} | {y_size} | {n} | {slow / n:.3f} | {fast / n:.4f} | {slow / fast:.0f} | {equal} |")

    sweep_range = Range(args.self_size, args.expert_size)
    selves, experts = sweep_range.mdps()
    self_blocks = blocks(selves)
    print(f"\n{sweep_range.name}: {len(selves)} self classes, {len(experts)} expert classes")
    print("| expert size | classes | sampled | s/unit | estimate (s of one core) |")
    print("|---|---:|---:|---:|---:|")
    total = 0.0
    for size in sorted({(m.n_states, m.n_actions) for m in experts}):
        group = [m for m in experts if (m.n_states, m.n_actions) == size]
        sample = [group[i] for i in rng.choice(len(group), min(args.experts, len(group)), replace=False)]
        start = time.perf_counter()
        for my in sample:
            expert_tallies(my, self_blocks)
        per_unit = (time.perf_counter() - start) / len(sample)
        total += per_unit * len(group)
        print(f"| {size} | {len(group)} | {len(sample)} | {per_unit:.2f} | {per_unit * len(group):.0f} |")
    print(f"whole range: about {total:.0f} s of one core, {total / args.jobs / 3600:.2f} h on {args.jobs} processes")


if __name__ == "__main__":
    main()
