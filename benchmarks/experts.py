"""Expert quality for every registered (domain, task): return and success rate against references.

For each domain and task the expert and a uniform random policy play the same seeded episodes. Each is set
against the references this script knows for the domain:
- ``published``: a published return on the same environment (with its source);
- ``dp``: for the pendulums, the expert's value iteration on a grid four times finer, over the full
  200-step horizon, on the same seeds: how much return the expert's grid leaves on the table;
- ``mpc``: for the cart-pole swing-up, cross-entropy model-predictive control with the true model on the
  first 3 seeds (about a minute per episode): a strong controller independent of the expert;
- ``bound``: the most any episode can earn (best per-step reward times the episode length).
``score = (expert - random) / (reference - random)``: 1 means as good as the reference, above 1 better.

    python benchmarks/experts.py                       # every registered domain
    python benchmarks/experts.py --domains pen cart --episodes 50
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from gama.domains import domains, get_domain
from gama.experts.pendulum import PendulumExpert


@dataclass(frozen=True)
class Reference:
    """A reference return for a task: measured on (the first ``max_seeds`` of) the benchmark's seeds, or quoted."""

    name: str
    returns: Callable[[str, str, Sequence[int]], np.ndarray | float]  # (domain, task, seeds) -> returns
    source: str
    max_seeds: int | None = None  # slow references run on fewer episodes; the score then uses those only


def _quoted(value: float) -> Callable[[str, str, Sequence[int]], float]:
    return lambda domain, task, seeds: value


def run_episodes(domain: str, task: str, seeds: Sequence[int], policy_for) -> tuple[np.ndarray, np.ndarray]:
    """Returns and final ``info["is_success"]`` (nan where the env does not report it) of one episode per seed."""
    env = get_domain(domain).make(task)
    returns, successes = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        act = policy_for(env, seed)
        total, done, info = 0.0, False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
        successes.append(float(info["is_success"]) if "is_success" in info else np.nan)
    env.close()
    return np.array(returns), np.array(successes)


def expert_policy(domain: str, task: str):
    def make(env, seed):
        policy = get_domain(domain).expert(task)
        policy.reset(seed=seed)
        return policy.act

    return make


def random_policy(env, seed):
    env.action_space.seed(seed)
    return lambda obs: env.action_space.sample()


def pendulum_fine_grid_returns(domain: str, task: str, seeds: Sequence[int]) -> np.ndarray:
    """Returns of the pendulum value-iteration controller on a grid four times finer than the expert's
    (256 x 161, 21 torques in the backups, 161 in the lookahead, the full 200-step horizon)."""
    kwargs = get_domain(domain).tasks[task]
    fine = PendulumExpert(kwargs.get("target", 0.0), kwargs.get("g", 10.0), 256, 161, 21, 200, 161)
    # Act on the pendulum's own observation, whatever view (permuted or not) the domain shows.
    returns, _ = run_episodes(domain, task, seeds, lambda env, seed: lambda obs: fine.act(env.unwrapped._get_obs()))
    return returns


def _cart_batch_returns(env, start: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Returns of many open-loop force sequences ``(batch, steps)`` from ``start``, with the env's own equations."""
    u = env.unwrapped
    state = np.repeat(start[:, None], len(forces), axis=1)
    total, alive = np.zeros(len(forces)), np.ones(len(forces), dtype=bool)
    for force in np.clip(forces, -u.max_force, u.max_force).T:
        x_acc, theta_acc = u.accelerations(state, force)
        state = state + u.tau * np.stack([state[1], x_acc, state[3], theta_acc])
        # Euler as the env: positions move with the old velocities (the stacked update above does exactly that).
        crashed = np.abs(state[0]) > u.track_limit
        reward = (np.cos(state[2]) + 1) / 2 * np.cos((state[0] - u.target) / u.track_limit * np.pi / 2)
        total += alive * np.where(crashed, u.crash_reward, reward)
        alive &= ~crashed
    return total


def cart_mpc_returns(domain: str, task: str, seeds: Sequence[int], horizon: int = 60, population: int = 300):
    """Returns of model-predictive control by the cross-entropy method: at every step, 6 rounds of 300 force
    sequences over the next 60 steps (1.2 s) simulated with the env's equations, warm-started from the last
    plan; the first force of the best-scoring plan is applied. Independent of the expert, and slow."""
    returns = []
    for seed in seeds:
        env = get_domain(domain).make(task)
        env.reset(seed=seed)
        rng, plan, total, done = np.random.default_rng(seed), np.zeros(horizon), 0.0, False
        while not done:
            start, std = env.unwrapped.state.copy(), np.full(horizon, 10.0)
            for _ in range(6):
                samples = np.clip(
                    np.vstack([plan, plan + std * rng.standard_normal((population - 1, horizon))]), -20, 20
                )
                elite = samples[np.argsort(_cart_batch_returns(env, start, samples))[-population // 10 :]]
                plan, std = elite.mean(axis=0), 0.5 * std + 0.5 * elite.std(axis=0) + 0.1
            _, reward, terminated, truncated, _ = env.step(np.array([plan[0]], np.float32))
            total, done, plan = total + float(reward), terminated or truncated, np.append(plan[1:], 0.0)
        returns.append(total)
    return np.array(returns)


_SB3_SAC = Reference(
    "published",
    _quoted(-176.33),
    "Stable-Baselines3 RL Zoo SAC on Pendulum-v1, -176.33 +/- 101.55 (huggingface.co/sb3/sac-Pendulum-v1)",
)
_PENDULUM_DP = Reference("dp", pendulum_fine_grid_returns, "value iteration on a 4x finer grid (256x161), 200 steps")
REFERENCES: dict[str, dict[str, list[Reference]]] = {
    # domain -> task ("*" for every task) -> references
    "pen": {"swingup": [_SB3_SAC], "*": [_PENDULUM_DP, Reference("bound", _quoted(0.0), "reward <= 0")]},
    "pen-perm": {"swingup": [_SB3_SAC], "*": [_PENDULUM_DP, Reference("bound", _quoted(0.0), "reward <= 0")]},
    "cart": {
        "swingup": [Reference("mpc", cart_mpc_returns, "cross-entropy MPC, 60-step horizon, 6x300 plans per step", 3)],
        "*": [Reference("bound", _quoted(200.0), "reward <= 1 per step, 200 steps")],
    },
}

SLOW = ("dp", "mpc")


def references_for(domain: str, task: str) -> list[Reference]:
    known = REFERENCES.get(domain, {})
    return known.get(task, []) + known.get("*", [])


def benchmark(names: Sequence[str], episodes: int, first_seed: int, slow: bool) -> list[dict]:
    """One row per (domain, task, reference): expert and random returns on the seeds the reference used."""
    seeds = list(range(first_seed, first_seed + episodes))
    jobs = [(name, task) for name in names for task in get_domain(name).tasks]
    rows = []
    for name, task in tqdm(jobs, desc="experts", unit="task"):
        expert, success = run_episodes(name, task, seeds, expert_policy(name, task))
        random, _ = run_episodes(name, task, seeds, random_policy)
        refs = [ref for ref in references_for(name, task) if slow or ref.name not in SLOW]
        for ref in refs or [None]:
            n = len(seeds) if ref is None or ref.max_seeds is None else min(ref.max_seeds, len(seeds))
            value = None if ref is None else float(np.mean(ref.returns(name, task, seeds[:n])))
            e, r = float(expert[:n].mean()), float(random[:n].mean())
            rows.append(
                dict(
                    domain=name,
                    task=task,
                    n=n,
                    expert=e,
                    expert_std=float(expert[:n].std()),
                    success=None if np.isnan(success).all() else float(np.nanmean(success[:n])),
                    random=r,
                    reference=None if ref is None else ref.name,
                    reference_return=value,
                    score=None if value is None or value == r else (e - r) / (value - r),
                )
            )
    return rows


def format_table(rows: list[dict]) -> str:
    head = (
        f"{'domain':<10} {'task':<13} {'n':>3} {'expert':>17} {'success':>7} {'random':>9} "
        f"{'reference':>9} {'ref ret':>9} {'score':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        success = "n/a" if r["success"] is None else f"{r['success']:.0%}"
        ref = "-" if r["reference"] is None else r["reference"]
        value = "-" if r["reference_return"] is None else f"{r['reference_return']:9.1f}"
        score = "-" if r["score"] is None else f"{r['score']:6.3f}"
        lines.append(
            f"{r['domain']:<10} {r['task']:<13} {r['n']:>3} {r['expert']:9.1f} ± {r['expert_std']:5.1f} {success:>7} "
            f"{r['random']:9.1f} {ref:>9} {value:>9} {score:>6}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Measure every registered expert (return, success rate) against a random policy and the "
        "references known for its domain, on the same seeded episodes; prints a table with normalised scores.",
    )
    parser.add_argument("--domains", nargs="+", metavar="NAME", help="domains to measure (default: all registered)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per task (default 20)")
    parser.add_argument(
        "--seed", type=int, default=1000, help="first episode seed (default 1000, held out from tuning)"
    )
    parser.add_argument(
        "--fast", "--no-dp", dest="fast", action="store_true", help="skip the slow references (fine-grid DP, MPC)"
    )
    args = parser.parse_args(argv)
    registered = domains()
    names = args.domains or sorted(registered)
    unknown = [n for n in names if n not in registered]
    if unknown:
        parser.error(f"unknown domain(s) {', '.join(unknown)}; known: {', '.join(sorted(registered))}")
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    slow = not args.fast
    rows = benchmark(names, args.episodes, args.seed, slow=slow)
    print(format_table(rows))
    print("\nscore = (expert - random) / (reference - random); references:")
    sources = {
        (ref.name, ref.source)
        for name in names
        for refs in REFERENCES.get(name, {}).values()
        for ref in refs
        if slow or ref.name not in SLOW
    }
    for name, source in sorted(sources):
        print(f"  {name}: {source}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
