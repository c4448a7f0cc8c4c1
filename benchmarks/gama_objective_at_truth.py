"""Benchmark: does GAMA's objective prefer the ground truth to the map it learned?

For a finished GAMA run directory (``gama align`` or a ``gama table1`` output's ``gama/<pair>-seed<s>``;
for runs with restarts, one ``restart-r`` directory), rebuilds the run from its checkpoint (the same task
set, split and config) and evaluates, per alignment task on the run's fixed evaluation batch, the two terms
of the GAMA loss for the selected ``(f, g)`` and for the ground truth ``(f*, g*)``: the composite's BC error
``|g(pi_y(f(s))) - a|^2`` and the generator's BCE against the run's final discriminator. A ground truth with
the higher BC error and the same generator loss means that nothing in the objective pulls the map toward
it: the discriminators cannot tell the two apart, and behavioural cloning prefers the learned map. With
``--table1`` the BC error is also taken on the split's held-out self demonstrations, which tells a map that
fitted the training actions' noise (its advantage gone there) from the fitted policies' bias (kept).

``--from-truth`` asks the same question of the whole alignment stage: with the run's fitted ``pi_y,Ti`` and
``P_x``, the maps are first fitted to the ground truth (regression, in the normalised coordinates GAMA
trains in), the fresh discriminators get ``--warmup`` steps against them (the maps' updates undone), and
then the run's whole alignment stage runs from there. It prints Table 1's error on the self expert's
rollouts as it goes and for the selected map. A run that leaves the ground truth for where it would have
ended from a random start shows that the objective's optimum, not the optimiser, sets the error.

    python -m benchmarks.gama_objective_at_truth RUN_DIR [--root DIR] [--table1] [--from-truth [--warmup N]]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gama.alignment import Alignment
from gama.config import GamaConfig
from gama.datasets import load_task_set
from gama.demos import held_out_split, transitions
from gama.domains import get_pair
from gama.metrics import expert_states, state_map_error
from gama.stages import Run


class _Normalised(nn.Module):
    """A raw-coordinate map ``fn`` seen in the normalised coordinates GAMA trains in."""

    def __init__(self, fn, source, target):
        super().__init__()
        self.fn, self.source, self.target = fn, source, target

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        raw = self.source.denormalize(z).numpy().astype(np.float64)
        return self.target.normalize(torch.as_tensor(self.fn(raw), dtype=torch.float32))


def ground_truth_maps(run: Run) -> nn.ModuleDict:
    """The pair's ground truth ``(f*, g*)`` as modules in the run's normalised coordinates."""
    truth, m = run.truth, run.maps
    dims = list(truth.state_dims)

    def f_star(x: np.ndarray) -> np.ndarray:
        y = x.copy()  # goal entries pass through; the agent entries are the ground truth's
        y[:, dims] = truth.state_map(x)
        return y

    return nn.ModuleDict(
        {"f": _Normalised(f_star, m["x_obs"], m["y_obs"]), "g": _Normalised(truth.action_map, m["y_act"], m["x_act"])}
    )


def compare_losses(run: Run, learned: nn.ModuleDict, held_out: dict[str, tuple] | None = None) -> None:
    """Print the BC and generator terms per task at the learned map and at the ground truth; with
    ``held_out`` (task -> the self demonstrations' ``(s, a, s')`` that no fit saw), the BC error there too:
    a learned map whose BC advantage is gone on held-out demonstrations has fitted the training actions' noise
    through ``f``, one that keeps it reflects the fitted policies' bias."""
    ground_truth = ground_truth_maps(run)
    columns = ["BC, learned", "BC, ground truth", "generator, learned", "generator, ground truth"]
    if held_out is not None:
        columns += ["held-out BC, learned", "held-out BC, ground truth"]
    print("| task | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    rows = []
    with torch.no_grad():
        for i, (task, data) in enumerate(zip(run.tasks, run.x_data)):
            ux = data[1][run.eval_idx[i]]
            row = []
            for maps in (learned, ground_truth):
                fake, ux_hat = run.fake(i, run.eval_idx[i], maps)
                row.append((F.mse_loss(ux_hat, ux).item(), run.generator_loss(i, fake).item()))
            rows.append([row[0][0], row[1][0], row[0][1], row[1][1]])
            if held_out is not None:
                zx = run.maps["x_obs"].normalize(torch.as_tensor(held_out[task][0]))
                ux = run.maps["x_act"].normalize(torch.as_tensor(held_out[task][1]))
                for m in (learned, ground_truth):
                    rows[-1].append(F.mse_loss(m["g"](run.policies[i](m["f"](zx))), ux).item())
            print(f"| {task} | " + " | ".join(f"{v:.4f}" for v in rows[-1]) + " |")
    mean = np.mean(rows, axis=0)
    print("| mean | " + " | ".join(f"{v:.4f}" for v in mean) + " |")
    for name, a, b in (("", 0, 1), ("held-out ", 4, 5))[: 1 + (held_out is not None)]:
        higher = sum(r[b] > r[a] for r in rows)
        print(f"the ground truth's {name}BC error is the higher in {higher} of {len(rows)} tasks")


def align_from_truth(run: Run, finished: Run, warmup: int, X: np.ndarray, fit_steps: int = 6000) -> Alignment:
    """Run ``run``'s alignment stage from the ground truth, with ``finished``'s fitted models (see above);
    ``X``: the states Table 1's error is printed on."""
    config, pair = run.config, run.pair.name
    run.policies.load_state_dict(finished.policies.state_dict())
    run.dynamics.load_state_dict(finished.dynamics.state_dict())
    f, g, target = run.maps["f"], run.maps["g"], ground_truth_maps(run)
    states, actions = run.x_pooled[0], torch.cat([d[1] for d in run.y_data])
    with torch.no_grad():
        f_target, g_target = target["f"](states), target["g"](actions)
    opt = torch.optim.Adam([*f.parameters(), *g.parameters()], lr=1e-3)
    rng = np.random.default_rng(0)
    for t in range(fit_steps):
        for group in opt.param_groups:
            group["lr"] = 1e-3 * 0.5 * (1 + math.cos(math.pi * t / fit_steps))
        i, j = (torch.as_tensor(rng.integers(n, size=512)) for n in (len(states), len(actions)))
        loss = F.mse_loss(f(states[i]), f_target[i]) + F.mse_loss(g(actions[j]), g_target[j])
        opt.zero_grad()
        loss.backward()
        opt.step()
    at_truth = {k: v.detach().clone() for k, v in run.maps.state_dict().items()}

    def error() -> float:
        return state_map_error(Alignment(run.spec, run.averaged).map_states, pair, X)

    run.step = align_start = config.model_steps + config.pretrain_steps
    for _ in range(warmup):  # discriminator warm-up: full alignment steps, the maps' side then undone
        run.train_step()
    run.step = align_start
    run.maps.load_state_dict(at_truth)
    run.averaged.load_state_dict(at_truth)
    run.optimizers["maps"] = torch.optim.Adam([*f.parameters(), *g.parameters()], lr=config.map_lr, foreach=True)
    print(
        f"fitted to the ground truth: regression loss {loss.item():.1e}, error {error():.4f}; "
        f"{warmup} discriminator warm-up steps; GAMA loss {run.gama_loss():.4f}"
    )
    print("| alignment step | GAMA loss | error on the expert's rollouts |")
    print("|---|---|---|")
    while run.step < run.total_steps - config.inverse_steps:
        _, done, _ = run.train_step()
        if done % config.eval_every == 0:
            loss = run.consider_best(done)
            if done % (config.align_steps // 10) == 0:
                print(f"| {done} | {loss:.4f} | {error():.4f} |", flush=True)
    return run.alignment(complete=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a finished GAMA run directory (with checkpoint.pt)")
    parser.add_argument("--root", default=None, help="datasets root of the run's task set")
    parser.add_argument("--table1", action="store_true", help="the run was fitted on gama table1's split")
    parser.add_argument("--from-truth", action="store_true", help="rerun the alignment stage from the ground truth")
    parser.add_argument("--warmup", type=int, default=500, help="discriminator warm-up steps for --from-truth")
    args = parser.parse_args()
    torch.set_num_threads(1)

    spec = json.loads((args.run / "alignment.json").read_text())
    pair, seed = get_pair(spec["pair"]), spec["info"]["seed"]
    if pair.ground_truth is None or pair.ground_truth.action_map is None:
        raise SystemExit(f"{pair.name} has no ground-truth state and action maps to compare with")
    task_set = load_task_set(pair.name, root=args.root)
    held_out = None
    if args.table1:
        full = task_set
        task_set, _ = held_out_split(full, np.random.default_rng([seed, 0]))
        held_out = {}  # the split keeps the training episodes themselves: the others are held out
        for task, (kept, _) in task_set.alignment.items():
            held_out[task] = transitions([e for e in full.alignment[task][0] if all(e is not k for k in kept)])
    config, info = GamaConfig.from_dict(spec["config"]), spec["info"]
    finished = Run(task_set, seed, config, restart=info.get("restart", 0))
    finished.restore(args.run / "checkpoint.pt")
    if finished.best["f"] is None:
        raise SystemExit(f"{args.run} has no selected map yet (step {finished.step}); finish the run first")
    X = expert_states(pair.name, finished.tasks)
    learned_error = state_map_error(Alignment.load(args.run).map_states, pair.name, X)
    print(
        f"{pair.name} seed {seed}, restart {info.get('restart', 0)}, selected step {info['best_step']}, "
        f"error on the expert's rollouts {learned_error:.4f}"
    )
    if not args.from_truth:
        maps = finished.averaged
        maps["f"].load_state_dict(finished.best["f"])
        maps["g"].load_state_dict(finished.best["g"])
        compare_losses(finished, maps, held_out)
        return
    result = align_from_truth(Run(task_set, seed, config), finished, args.warmup, X)
    print(
        f"\nselected step {result.info['best_step']} (GAMA loss {result.info['gama_loss']:.4f}, the run's own "
        f"{info['gama_loss']:.4f}): error {state_map_error(result.map_states, pair.name, X):.4f}"
    )


if __name__ == "__main__":
    main()
