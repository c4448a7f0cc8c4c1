"""Time the exact solver (`optimal_values`, then `optimal_actions`) against float baselines.

Random MDPs with uniform next states and 4 actions; rewards integers 0..9 ("random") or 0/1
("binary": exact ties and differences below float resolution are common). Baselines, in the same
run on the same MDP: the float policy iteration the exact solver starts from (sparse LU solves),
and numpy value iteration to a 1e-9 sup-norm change, both given float arrays; the exact time starts
from the FiniteMDP (reward conversion included). Each time is the fastest of --repeats runs. The ratio
is exact time / float PI time.

    python -m benchmarks.solve --sizes 1000 10000 100000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

from alignability import FiniteMDP, optimal_actions, optimal_values
from alignability.solve import _float_policy, _float_rewards

FAMILIES = {"random": 10, "binary": 2}


def random_mdp(n: int, n_actions: int, reward_values: int, rng: np.random.Generator) -> FiniteMDP:
    transitions = rng.integers(0, n, (n, n_actions))
    rewards = rng.integers(0, reward_values, (n, n_actions))
    return FiniteMDP(transitions, rewards.tolist(), [1] + [0] * (n - 1), "9/10")


def value_iteration(r: np.ndarray, g: float, nxt: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Float value iteration until the sup-norm change is below ``tol``."""
    v = np.zeros(len(r))
    while True:
        new = (r + g * v[nxt]).max(axis=1)
        if np.abs(new - v).max() < tol:
            return new
        v = new


def best_time(fn, repeats: int):
    """The minimum wall-clock time over ``repeats`` runs (the least disturbed by other load) and the last output."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return out, best


def fresh(m: FiniteMDP) -> FiniteMDP:
    """An equal MDP without the solver's cache, so that each repeat solves from scratch."""
    return FiniteMDP(m.transitions, m.rewards, m.initial, m.gamma)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000], help="numbers of states")
    parser.add_argument("--actions", type=int, default=4, help="actions per state (default 4)")
    parser.add_argument("--families", nargs="+", choices=sorted(FAMILIES), default=["random", "binary"])
    parser.add_argument("--seed", type=int, default=0, help="seed of the MDP generator")
    parser.add_argument("--repeats", type=int, default=3, help="report the fastest of this many runs (default 3)")
    args = parser.parse_args(argv)

    rows = []
    for family, n in tqdm([(f, n) for f in args.families for n in args.sizes], desc="benchmark", leave=False):
        rng = np.random.default_rng([args.seed, n, FAMILIES[family]])  # the same MDP whatever else runs
        m = random_mdp(n, args.actions, FAMILIES[family], rng)
        r = _float_rewards(m)  # the float baselines get float arrays: conversion is not timed for them
        _, t_pi = best_time(lambda m=m, r=r: _float_policy(m, r), args.repeats)
        vi, t_vi = best_time(lambda m=m, r=r: value_iteration(r, float(m.gamma), m.next_state), args.repeats)
        t_exact = t_actions = float("inf")
        for _ in range(args.repeats):
            copy = fresh(m)
            v, t = best_time(lambda copy=copy: optimal_values(copy), 1)
            opt, t_opt = best_time(lambda copy=copy: optimal_actions(copy), 1)
            t_exact, t_actions = min(t_exact, t), min(t_actions, t_opt)
        err = float(np.abs(vi - np.array([float(x) for x in v])).max())
        ties = int(opt.sum() - n)
        bits = max(x.denominator.bit_length() for x in v)
        rows.append((family, n, t_exact, t_actions, t_pi, t_vi, t_exact / t_pi, t_exact / t_vi, ties, bits, err))

    header = (
        "family",
        "states",
        "exact V* s",
        "+O*(s,a) s",
        "float PI s",
        "float VI s",
        "exact/PI",
        "exact/VI",
        "ties",
        "max den bits",
        "|VI-V*|",
    )
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for family, n, t_exact, t_actions, t_pi, t_vi, ratio_pi, ratio_vi, ties, bits, err in rows:
        print(
            f"| {family} | {n} | {t_exact:.2f} | {t_actions:.3f} | {t_pi:.3f} | {t_vi:.2f} "
            f"| {ratio_pi:.1f} | {ratio_vi:.2f} | {ties} | {bits} | {err:.1e} |"
        )


if __name__ == "__main__":
    main()
