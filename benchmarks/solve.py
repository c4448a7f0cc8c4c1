"""Time the exact solver (`optimal_values`, then `optimal_actions`) against float baselines.

Random MDPs with uniform next states and 4 actions; rewards integers 0..9 ("random") or 0/1
("binary": exact ties and differences below float resolution are common). Baselines, in the same
run on the same MDP: the float policy iteration the exact solver starts from (sparse LU solves),
and numpy value iteration to a 1e-9 sup-norm change. The ratio is exact time / float PI time.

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


def value_iteration(m: FiniteMDP, tol: float = 1e-9) -> np.ndarray:
    r, g, nxt = np.array(m.rewards, dtype=float), float(m.gamma), m.next_state
    v = np.zeros(m.n_states)
    while True:
        new = (r + g * v[nxt]).max(axis=1)
        if np.abs(new - v).max() < tol:
            return new
        v = new


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000], help="numbers of states")
    parser.add_argument("--actions", type=int, default=4, help="actions per state (default 4)")
    parser.add_argument("--families", nargs="+", choices=sorted(FAMILIES), default=["random", "binary"])
    parser.add_argument("--seed", type=int, default=0, help="seed of the MDP generator")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    rows = []
    for family, n in tqdm([(f, n) for f in args.families for n in args.sizes], desc="benchmark", leave=False):
        m = random_mdp(n, args.actions, FAMILIES[family], rng)
        _, t_pi = timed(lambda m=m: _float_policy(m, _float_rewards(m)))
        vi, t_vi = timed(lambda m=m: value_iteration(m))
        v, t_exact = timed(lambda m=m: optimal_values(m))
        opt, t_actions = timed(lambda m=m: optimal_actions(m))
        err = float(np.abs(vi - np.array([float(x) for x in v])).max())
        ties = int(opt.sum() - n)
        bits = max(x.denominator.bit_length() for x in v)
        rows.append((family, n, t_exact, t_actions, t_pi, t_vi, t_exact / t_pi, ties, bits, err))

    header = (
        "family",
        "states",
        "exact V* s",
        "+O*(s,a) s",
        "float PI s",
        "float VI s",
        "exact/PI",
        "ties",
        "max den bits",
        "|VI-V*|",
    )
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for family, n, t_exact, t_actions, t_pi, t_vi, ratio, ties, bits, err in rows:
        print(
            f"| {family} | {n} | {t_exact:.2f} | {t_actions:.3f} | {t_pi:.2f} | {t_vi:.2f} | {ratio:.1f} | {ties} | {bits} | {err:.1e} |"
        )


if __name__ == "__main__":
    main()
