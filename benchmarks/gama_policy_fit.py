"""Benchmark: how close GAMA's fitted expert policies ``pi_y,Ti`` come to the expert, and what that does to the map.

GAMA's BC term scores the composite ``g(pi_y(f(s)))`` against the self demonstrations; where the fitted ``pi_y,Ti`` are
off, a map that is off too can score better than the ground truth (docs/experiments/gama-stability.md, "What is left on
the reacher"). Each row fits the ``models`` stage of a run on Table 1's split (a fifth of each task's self episodes held
out, ``default_rng([seed, 0])``) with one recipe, and prints the fitted policies' mean squared error against the
expert's own decisions (clipped to the action box; normalised action units, the mean over tasks, on the expert
demonstration states), as a ratio to the first row's. On ``--plain`` data (``gama data make PAIR --full --plain``) those
decisions are the demonstrations' mean actions; on the varied sets the demonstrator's effort gain makes them 0.5-1 times
larger, so the error there includes that scale. With ``--gama`` each row's run goes on through its pretrain and
alignment stages (one restart; the result equals ``align`` with the row's config and ``restarts=1``) and Table 1's error
of the selected map on the self expert's rollouts is printed. Rows:

- ``constant``: 20,000 steps at a constant rate (the reachers' default before ``model_lr_decay``);
- ``cosine``: the same steps on a cosine from the rate down to 0 (``model_lr_decay``);
- ``cosine-40k``: 40,000 steps on the cosine (the reachers' ``PAIR_DEFAULTS``);
- ``distilled``: ``cosine-40k``, then each policy fitted further to the expert's own decisions (3,000 steps a
  task). A diagnostic, not a method: it uses the expert, which GAMA never sees.

    python -m benchmarks.gama_policy_fit [--pair reach2-reach2tp2] [--seed 0] [--root DIR] [--rows ...] [--gama]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
import torch.nn.functional as F

from gama.config import GamaConfig
from gama.datasets import load_task_set
from gama.demos import held_out_split
from gama.domains import get_domain, get_pair
from gama.metrics import expert_states, state_map_error
from gama.stages import Run
from gama.training import cosine_rate

ROWS = {
    "constant": {"model_steps": 20000, "model_lr_decay": False},
    "cosine": {"model_steps": 20000, "model_lr_decay": True},
    "cosine-40k": {"model_steps": 40000, "model_lr_decay": True},
    "distilled": {"model_steps": 40000, "model_lr_decay": True},
}
DISTILL_STEPS = 3000


def expert_targets(run: Run, task_set) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per task: the expert demonstration states and the expert's own decisions there, both normalised."""
    domain = get_domain(get_pair(task_set.pair).expert_domain)
    targets = []
    for task in run.tasks:
        states = np.concatenate([e.observations[:-1] for e in task_set.alignment[task][1]])
        env = domain.make(task)
        space, expert = env.action_space, domain.expert(task)
        env.close()
        decisions = np.clip(
            np.stack([np.asarray(expert.act(s), dtype=np.float64) for s in states]), space.low, space.high
        )
        targets.append(
            (
                run.maps["y_obs"].normalize(torch.as_tensor(states, dtype=torch.float32)),
                run.maps["y_act"].normalize(torch.as_tensor(decisions, dtype=torch.float32)),
            )
        )
    return targets


def policy_error(run: Run, targets: list[tuple[torch.Tensor, torch.Tensor]]) -> float:
    with torch.no_grad():
        return float(np.mean([F.mse_loss(p(z), u).item() for p, (z, u) in zip(run.policies, targets)]))


def distill(run: Run, targets: list[tuple[torch.Tensor, torch.Tensor]], seed: int) -> None:
    """Fit each policy further to the expert's decisions (a cosine from 1e-3 to 0, batches of 512)."""
    generator = torch.Generator().manual_seed(seed)
    for policy, (z, u) in zip(run.policies, targets):
        policy.requires_grad_(True)
        opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
        for t in range(DISTILL_STEPS):
            cosine_rate(opt, 1e-3, t, DISTILL_STEPS)
            idx = torch.randint(len(z), (512,), generator=generator)
            loss = F.mse_loss(policy(z[idx]), u[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pair", default="reach2-reach2tp2")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--root", default=None, help="datasets root (made with `gama data make PAIR --full`)")
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--gama", action="store_true", help="also align with each row's policies (one restart)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    train, _ = held_out_split(load_task_set(args.pair, root=args.root), np.random.default_rng([args.seed, 0]))
    states = expert_states(args.pair, list(train.alignment)) if args.gama else None
    print(f"| {args.pair}, seed {args.seed} | policy error | ratio to {args.rows[0]} | map error | seconds |")
    print("|---|---|---|---|---|")
    first = None
    for name in args.rows:
        config = GamaConfig.for_pair(args.pair, inverse_steps=0, restarts=1, **ROWS[name])
        started = time.perf_counter()
        run = Run(train, args.seed, config)
        while run.step < config.model_steps:
            run.train_step()
        targets = expert_targets(run, train)
        if name == "distilled":
            distill(run, targets, args.seed)
        error = policy_error(run, targets)
        first = first or error
        map_error = ""
        if args.gama:
            while run.step < run.total_steps:
                stage, done, _ = run.train_step()
                if stage == "align" and (done % config.eval_every == 0 or done == config.align_steps):
                    run.consider_best(done)
            map_error = f"{state_map_error(run.alignment(complete=True).map_states, args.pair, states):.3f}"
        print(
            f"| {name} | {error:.5f} | {error / first:.2f} | {map_error} | {time.perf_counter() - started:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
