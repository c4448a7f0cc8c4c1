"""Benchmark: why pen<->cart's ground truth is not what GAMA finds, for pen-cart against pen-cart50.

Two tables. The first reads each pair's alignment demonstrations: the share of the cart-pole expert's
transitions whose angular acceleration ``(theta_dot' - theta_dot) / step`` no pendulum torque produces at
the same angle (the pendulum's is ``3 g / (2 l) sin(theta) + 3 u / (m l^2)`` with ``|u| <= 2``, plus half a
rad/s^2 of slack; the pendulum's own transitions are the control), near upright (cos theta > ``--upright``)
and on the swing: under the identity on the pole those transitions have no pendulum counterpart, whatever
the time step. The second scores saved alignments (one directory per GAMA run, e.g. a ``gama table1``
output's ``gama/pen-cart-seed0``) on Table 1's expert rollouts, split into the same two regions, with the
slope of a line fitted from the pendulum's angular velocity to the mapped pole's (the ground truth: 1).

    python -m benchmarks.pen_cart_diagnosis --root DIR [--runs RUN_DIR ...]
"""

from __future__ import annotations

import argparse

import numpy as np

from gama.alignment import Alignment
from gama.datasets import load_task_set
from gama.demos import transitions
from gama.domains import get_domain, get_pair
from gama.envs.pendulum import PendulumEnv
from gama.metrics import expert_states, state_map_error

PAIRS = ("pen-cart", "pen-cart50")


def _side(pair: str, side: int) -> tuple[str, float]:
    """The domain of one side of ``pair`` (0: self, the pendulum; 1: expert, a cart-pole) and its time step."""
    domain = get_domain(get_pair(pair).expert_domain if side else get_pair(pair).self_domain)
    env = domain.make("swingup").unwrapped
    return domain.name, env.tau if side else env.dt


def infeasible_share(pair: str, root: str | None, upright: float, side: int = 1) -> tuple[float, float, float]:
    """Shares of one side's transitions (1: the cart-pole expert's; 0: the pendulum's own, a control) that no
    pendulum torque reproduces: (upright, swing, all)."""
    obs, _, next_obs = transitions(load_task_set(pair, root=root).alignment["swingup"][side])
    pole = [2, 3, 4] if side else [0, 1, 2]  # (cos theta, sin theta, theta_dot) in the observation
    obs, next_obs = obs[:, pole], next_obs[:, pole]
    pen = PendulumEnv()
    theta = np.arctan2(obs[:, 1], obs[:, 0])
    acceleration = (next_obs[:, 2] - obs[:, 2]) / _side(pair, side)[1]
    gravity = 3 * pen.g / (2 * pen.l) * np.sin(theta)
    reach = 3 * pen.max_torque / (pen.m * pen.l**2) + 0.5
    outside = np.abs(acceleration - gravity) > reach
    up = obs[:, 0] > upright
    return float(outside[up].mean()), float(outside[~up].mean()), float(outside.mean())


def score(run: str, upright: float) -> dict[str, float | str]:
    """Table 1's error of one saved alignment on its tasks' expert rollouts, overall and by region."""
    alignment = Alignment.load(run)
    pair = get_pair(alignment.pair)
    states = expert_states(pair, alignment.info["tasks"])
    dims = list(pair.ground_truth.state_dims)
    mapped = alignment.map_states(states)[:, dims]
    errors = np.linalg.norm(mapped - pair.ground_truth.state_map(states), axis=1)
    up = states[:, 0] > upright
    return {
        "pair": pair.name,
        "seed": alignment.info["seed"],
        "error": float(errors.mean()),
        "mirror": state_map_error(alignment.map_states, pair, states, up_to_symmetry=True),
        "upright": float(errors[up].mean()),
        "swing": float(errors[~up].mean()),
        "upright_share": float(up.mean()),
        "slope": float(np.polyfit(states[:, 2], mapped[:, 2], 1)[0]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", default=None, help="datasets root holding pen-cart and pen-cart50 (--full sets)")
    parser.add_argument("--runs", nargs="*", default=[], help="GAMA run directories of pen-cart or pen-cart50")
    parser.add_argument("--upright", type=float, default=0.95, help="cos(theta) above which a state is upright")
    args = parser.parse_args()

    print("| transitions | step | infeasible for the pendulum: upright | swing | all |")
    print("|---|---|---|---|---|")
    for pair, side in ((PAIRS[0], 0), *((p, 1) for p in PAIRS)):
        name, step = _side(pair, side)
        up, swing, total = infeasible_share(pair, args.root, args.upright, side)
        print(f"| {name} ({pair}) | {step:g} s | {up:.1%} | {swing:.1%} | {total:.1%} |")
    if args.runs:
        print("\n| pair | seed | error | up to the mirror | upright | swing | upright share | velocity slope |")
        print("|---|---|---|---|---|---|---|---|")
        for run in args.runs:
            r = score(run, args.upright)
            print(
                f"| {r['pair']} | {r['seed']} | {r['error']:.3f} | {r['mirror']:.3f} | {r['upright']:.3f} | "
                f"{r['swing']:.3f} | {r['upright_share']:.0%} | {r['slope']:.2f} |"
            )


if __name__ == "__main__":
    main()
