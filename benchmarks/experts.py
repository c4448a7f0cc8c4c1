"""Expert quality for every registered (domain, task): return and success rate against references.

For each domain and task the expert and a uniform random policy play the same seeded episodes. Each is set
against the references this script knows for the domain:
- ``published``: a published return on the same environment (with its source);
- ``dp``: for the pendulums, the expert's value iteration on a grid four times finer, over the full
  200-step horizon, on the same seeds: how much return the expert's grid leaves on the table;
- ``bound``: the most any episode can earn (best per-step reward times the episode length).
``score = (expert - random) / (reference - random)``: 1 means as good as the reference, above 1 better.

    python benchmarks/experts.py                       # every registered domain
    python benchmarks/experts.py --domains pen cart --episodes 50
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from gama.domains import domains, get_domain
from gama.experts.pendulum import PendulumExpert


@dataclass(frozen=True)
class Reference:
    """A reference return for a task: either measured on the benchmark's seeds (``per_seed``) or quoted."""

    name: str
    returns: Callable[[str, str, Sequence[int]], np.ndarray | float]  # (domain, task, seeds) -> returns
    source: str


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
    "cart": {"*": [Reference("bound", _quoted(200.0), "reward <= 1 per step, 200 steps")]},
}


def references_for(domain: str, task: str) -> list[Reference]:
    known = REFERENCES.get(domain, {})
    return known.get(task, []) + known.get("*", [])


def benchmark(names: Sequence[str], episodes: int, first_seed: int, with_dp: bool) -> list[dict]:
    seeds = list(range(first_seed, first_seed + episodes))
    jobs = [(name, task) for name in names for task in get_domain(name).tasks]
    rows = []
    for name, task in tqdm(jobs, desc="experts", unit="task"):
        start = time.perf_counter()
        expert, success = run_episodes(name, task, seeds, expert_policy(name, task))
        seconds = time.perf_counter() - start
        random, _ = run_episodes(name, task, seeds, random_policy)
        refs = [r for r in references_for(name, task) if with_dp or r.name != "dp"]
        for ref in refs or [None]:
            value = None if ref is None else np.mean(ref.returns(name, task, seeds))
            score = (
                None
                if value is None or value == random.mean()
                else (expert.mean() - random.mean()) / (value - random.mean())
            )
            rows.append(
                dict(
                    domain=name,
                    task=task,
                    expert=expert.mean(),
                    expert_std=expert.std(),
                    success=np.nanmean(success) if not np.isnan(success).all() else None,
                    random=random.mean(),
                    reference=None if ref is None else ref.name,
                    reference_return=value,
                    score=score,
                    ms_per_step=1000 * seconds / (episodes * get_domain(name).make(task).spec.max_episode_steps),
                )
            )
    return rows


def format_table(rows: list[dict]) -> str:
    head = f"{'domain':<10} {'task':<13} {'expert':>17} {'success':>7} {'random':>9} {'reference':>9} {'ref ret':>9} {'score':>6}"
    lines = [head, "-" * len(head)]
    for r in rows:
        success = "n/a" if r["success"] is None else f"{r['success']:.0%}"
        ref = "-" if r["reference"] is None else r["reference"]
        value = "-" if r["reference_return"] is None else f"{r['reference_return']:9.1f}"
        score = "-" if r["score"] is None else f"{r['score']:6.3f}"
        lines.append(
            f"{r['domain']:<10} {r['task']:<13} {r['expert']:9.1f} ± {r['expert_std']:5.1f} {success:>7} "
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
    parser.add_argument("--no-dp", action="store_true", help="skip the dynamic-programming references (slowest part)")
    args = parser.parse_args(argv)
    registered = domains()
    names = args.domains or sorted(registered)
    unknown = [n for n in names if n not in registered]
    if unknown:
        parser.error(f"unknown domain(s) {', '.join(unknown)}; known: {', '.join(sorted(registered))}")
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    rows = benchmark(names, args.episodes, args.seed, with_dp=not args.no_dp)
    print(format_table(rows))
    print("\nscore = (expert - random) / (reference - random); references:")
    sources = {(ref.name, ref.source) for name in names for refs in REFERENCES.get(name, {}).values() for ref in refs}
    for name, source in sorted(sources):
        print(f"  {name}: {source}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
