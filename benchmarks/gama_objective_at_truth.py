"""Benchmark: does GAMA's objective prefer the ground truth to the map it learned?

For a finished GAMA run directory (``gama align`` or a ``gama table1`` output's ``gama/<pair>-seed<s>``;
for runs with restarts, one ``restart-r`` directory), rebuilds the run from its checkpoint (the same task
set, split and config) and evaluates, per alignment task on the run's fixed evaluation batch, the two terms
of the GAMA loss for the selected ``(f, g)`` and for the ground truth ``(f*, g*)``: the composite's BC error
``|g(pi_y(f(s))) - a|^2`` and the generator's BCE against the run's final discriminator. A ground truth with
the higher BC error and the same generator loss means that nothing in the objective pulls the map toward
it: the discriminators cannot tell the two apart, and behavioural cloning prefers the learned map.

    python -m benchmarks.gama_objective_at_truth RUN_DIR [--root DIR] [--split-seed S]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gama.align import GamaConfig, _Run
from gama.demos import load_task_set
from gama.domains import get_pair
from gama.table1 import held_out_split


class _Normalised(nn.Module):
    """A raw-coordinate map ``fn`` seen in the normalised coordinates GAMA trains in."""

    def __init__(self, fn, source, target):
        super().__init__()
        self.fn, self.source, self.target = fn, source, target

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        raw = self.source.denormalize(z).numpy().astype(np.float64)
        return self.target.normalize(torch.as_tensor(self.fn(raw), dtype=torch.float32))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a finished GAMA run directory (with checkpoint.pt)")
    parser.add_argument("--root", default=None, help="datasets root of the run's task set")
    parser.add_argument("--table1", action="store_true", help="the run was fitted on gama table1's split")
    args = parser.parse_args()

    spec = json.loads((args.run / "alignment.json").read_text())
    pair, seed = get_pair(spec["pair"]), spec["info"]["seed"]
    truth = pair.ground_truth
    if truth is None or truth.action_map is None:
        raise SystemExit(f"{pair.name} has no ground-truth state and action maps to compare with")
    task_set = load_task_set(pair.name, root=args.root)
    if args.table1:
        task_set, _ = held_out_split(task_set, np.random.default_rng([seed, 0]))
    run = _Run(task_set, seed, GamaConfig.from_dict(spec["config"]), restart=spec["info"].get("restart", 0))
    run.restore(args.run / "checkpoint.pt")
    if run.best["f"] is None:
        raise SystemExit(f"{args.run} has no selected map yet (step {run.step}); finish the run first")
    learned = run.averaged
    learned["f"].load_state_dict(run.best["f"])
    learned["g"].load_state_dict(run.best["g"])
    dims = list(truth.state_dims)

    def f_star(x: np.ndarray) -> np.ndarray:
        y = x.copy()  # goal entries pass through; the agent entries are the ground truth's
        y[:, dims] = truth.state_map(x)
        return y

    m = learned
    ground_truth = nn.ModuleDict({"f": _Normalised(f_star, m["x_obs"], m["y_obs"]),
                                  "g": _Normalised(truth.action_map, m["y_act"], m["x_act"])})  # fmt: skip
    info = spec["info"]
    print(f"{pair.name} seed {seed}, restart {info.get('restart', 0)}, selected step {info['best_step']}")
    print("| task | BC, learned | BC, ground truth | generator, learned | generator, ground truth |")
    print("|---|---|---|---|---|")
    rows = []
    with torch.no_grad():
        for i, (task, data) in enumerate(zip(run.tasks, run.x_data)):
            zx, ux = data[0][run.eval_idx[i]], data[1][run.eval_idx[i]]
            row = []
            for maps in (learned, ground_truth):
                fake, ux_hat = run._fake(i, zx, None, maps)
                row.append((F.mse_loss(ux_hat, ux).item(), run._generator_loss(i, fake).item()))
            rows.append([row[0][0], row[1][0], row[0][1], row[1][1]])
            print(f"| {task} | " + " | ".join(f"{v:.4f}" for v in rows[-1]) + " |")
    mean = np.mean(rows, axis=0)
    print("| mean | " + " | ".join(f"{v:.4f}" for v in mean) + " |")
    higher = sum(r[1] > r[0] for r in rows)
    print(f"\nthe ground truth's BC error is the higher in {higher} of {len(rows)} tasks")


if __name__ == "__main__":
    main()
