"""A GAMA run's restarts (``GamaConfig.restarts``): what is kept of them, and where they live.

:func:`combine_restarts` gives the kept restart's alignment or, with ``average_restarts_within``, the mean of the
restarts whose maps agree with it, its ``f^-1`` refitted; :func:`adopt_plain_run` moves a one-restart run's files to
``restart-0/``, so that raising ``restarts`` resumes it. :func:`gama.run.align` runs the restarts themselves.
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from gama.alignment import Alignment, MeanMap
from gama.training import inverse_update

if TYPE_CHECKING:
    from gama.stages import Run

__all__ = ["adopt_plain_run", "combine_restarts"]

# what a run with one restart keeps in its directory; the checkpoint last, so that a move cut short is taken up again
_RUN_FILES = ("log.csv", "tensorboard", "alignment.pt", "alignment.json", "checkpoint.pt")


def adopt_plain_run(out: Path) -> None:
    """Move a one-restart run's files in ``out`` to ``out/restart-0``, where a run of several restarts keeps
    restart 0 (the same run: its fingerprint leaves out the restart fields), so raising ``restarts`` resumes it
    instead of starting over."""
    if not (out / "checkpoint.pt").is_file() or (out / "restart-0" / "checkpoint.pt").exists():
        return
    (out / "restart-0").mkdir(exist_ok=True)
    for name in _RUN_FILES:
        if (out / name).exists():
            os.replace(out / name, out / "restart-0" / name)


def combine_restarts(run: Run, candidates: list[Alignment], kept: int) -> Alignment:
    """The kept restart's alignment or, with ``average_restarts_within`` > 0, the mean of the restarts whose ``f``
    is within that distance of the kept one's (the mean l2 distance in the expert's standardised coordinates, on
    the evaluation states), with ``f^-1`` refitted to the mean ``f``.

    Restarts that both work differ by a part of their error, which the mean cancels in part; the distance
    guard keeps out a restart on another branch (the reacher's other elbow, the pendulum's mirror), which is
    far from the kept one (docs/experiments/gama-results.md, "Restarts and their mean"). Deterministic: a resumed
    run recombines the same."""
    within, base = run.config.average_restarts_within, candidates[kept]
    z = torch.cat([d[0][i] for d, i in zip(run.x_data, run.eval_idx)]).cpu()  # the alignments are on the CPU
    with torch.no_grad():
        mapped = [c.modules["f"](z) for c in candidates]
    apart = [float((m - mapped[kept]).norm(dim=1).mean()) for m in mapped]
    members = [r for r, d in enumerate(apart) if d <= within] if within else [kept]
    base.info.update(restarts_apart=apart, averaged_restarts=members)
    if len(members) == 1:
        return base
    spec = json.loads(json.dumps(base.spec))
    spec["members"] = len(members)
    modules = nn.ModuleDict(
        {
            **{k: base.modules[k] for k in ("x_obs", "y_obs", "x_act", "y_act")},
            "f": MeanMap([candidates[r].modules["f"] for r in members]),
            "g": MeanMap([candidates[r].modules["g"] for r in members]),
            "f_inv": copy.deepcopy(base.modules["f_inv"]).requires_grad_(True),
        }
    )
    config, states = run.config, run.x_pooled[0].cpu()
    optimizer = torch.optim.Adam(modules["f_inv"].parameters(), lr=config.map_lr, foreach=True)
    rng = np.random.default_rng([run.seed, 2])
    for _ in range(config.inverse_steps):
        zx = states[torch.as_tensor(rng.integers(len(states), size=config.batch_size))]
        inverse_update(modules["f"], modules["f_inv"], optimizer, zx)
    return Alignment(spec, modules)
