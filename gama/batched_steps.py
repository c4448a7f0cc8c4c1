"""Algorithm 1's models, pretrain and align steps and the GAMA loss for every alignment task at once
(``GamaConfig.batched_tasks``).

Where :class:`gama.align.Run` updates task ``k mod N`` at step ``k``, these update all N tasks in one step: the
per-task networks (``pi_y,Ti``, ``D_i``) are :class:`~gama.batched.StackedMLP` s, each task's loss is the
one-task step's loss on its own minibatch (their sum is what the stacked networks minimise, so each task's
gradient is its own), and the maps minimise the tasks' mean. A step counts as N one-task steps, so each task gets
as many updates as in Algorithm 1's loop; the maps get N times fewer, each on N tasks' minibatches.
Tensors are (task, batch, feature).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gama.batched import StackedMLP
from gama.training import cosine_rate, window

__all__ = ["TaskBatches", "batches", "stacked_modules", "models_step", "pretrain_step", "align_step", "gama_loss"]


def stacked_modules(per_task: dict[str, nn.ModuleList]) -> nn.ModuleDict:
    """The per-task ``policies`` (:class:`gama.adapt.BCPolicy`) and ``discriminators``, those named, stacked."""
    return nn.ModuleDict({name: StackedMLP([p.net for p in modules] if name == "policies" else list(modules))
                          for name, modules in per_task.items()})  # fmt: skip


def rows(module: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """A module of (batch, feature) tensors (a map, ``P_x``) on a (..., feature) tensor."""
    return module(x.flatten(0, -2)).unflatten(0, x.shape[:-1])


class TaskBatches:
    """Every task's data as one tensor per field (tasks concatenated) and uniform draws of N per-task minibatches
    of indices into it, one random call for all tasks."""

    def __init__(self, data: list[tuple[torch.Tensor, ...]], starts: list[torch.Tensor] | None = None):
        sizes = [len(d[0]) for d in data]
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.fields = [torch.cat([d[f] for d in data]) for f in range(len(data[0]))]
        starts = [torch.arange(n) for n in sizes] if starts is None else starts
        self.lengths = np.array([len(s) for s in starts])
        self.starts = torch.zeros(len(data), int(self.lengths.max()), dtype=torch.long)
        for i, (s, offset) in enumerate(zip(starts, offsets)):
            self.starts[i, : len(s)] = s + int(offset)
        self.offsets = torch.as_tensor(offsets, dtype=torch.long)
        self._rows = torch.arange(len(data))[:, None]

    def draw(self, rng: np.random.Generator, size: int) -> torch.Tensor:
        """(N, size) indices: task i's are uniform over its starts."""
        j = (rng.random((len(self.lengths), size)) * self.lengths[:, None]).astype(np.int64)
        return self.starts[self._rows, torch.as_tensor(j)]

    def local(self, indices: list[torch.Tensor]) -> torch.Tensor:
        """Per-task indices (task i's into its own data, equal counts) as (N, count) indices into the fields."""
        return torch.stack(indices) + self.offsets[:, None]


def batches(run) -> dict[str, TaskBatches]:
    """The minibatch draws of a :class:`gama.align.Run`: every transition of a task (``x``, ``y``), and the
    starts of its windows (``x_windows``, ``y_windows``)."""
    return {"x": TaskBatches(run.x_data), "y": TaskBatches(run.y_data),
            "x_windows": TaskBatches(run.x_data, run.x_starts), "y_windows": TaskBatches(run.y_data, run.y_starts)}  # fmt: skip


def _task_mse(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Each task's mean squared error, shape (N,)."""
    return (a - b).pow(2).mean(dim=(1, 2))


def _task_bce(logits: torch.Tensor, target: float) -> torch.Tensor:
    """Each task's mean binary cross-entropy of ``logits`` against ``target``, shape (N,)."""
    return F.binary_cross_entropy_with_logits(logits, torch.full_like(logits, target), reduction="none").mean(dim=(1, 2))


def models_step(run, k: int) -> dict[str, float]:
    """:meth:`gama.align.Run._models_step` for every task: each ``pi_y,Ti`` on its own minibatch, and ``P_x``
    (when used) on N pooled minibatches."""
    c, b = run.config, run.batches["y"]
    opt = run.optimizers["models"]
    if c.model_lr_decay:
        cosine_rate(opt, c.model_lr, k, c.model_steps)
    idx = b.draw(run.rng, c.batch_size)
    policy = _task_mse(run.stacked["policies"](b.fields[0][idx]), b.fields[1][idx])
    losses = {"policy": policy.sum()}
    if not c.demo_discriminator:
        pooled = run.x_pooled
        j = torch.as_tensor(run.rng.integers(len(pooled[0]), size=c.batch_size * len(run.tasks)))
        losses["dynamics"] = F.mse_loss(run.dynamics(pooled[0][j], pooled[1][j]), pooled[2][j])
    opt.zero_grad()
    sum(losses.values()).backward()
    opt.step()
    return {"policy": policy.mean().item(), **{n: v.item() for n, v in losses.items() if n != "policy"}}


def pretrain_step(run, k: int) -> dict[str, float]:
    """:meth:`gama.align.Run._pretrain_step` for every task: the maps minimise the tasks' mean BC loss."""
    b = run.batches["x"]
    idx = b.draw(run.rng, run.config.batch_size)
    maps = run.maps
    ux_hat = rows(maps["g"], run.stacked["policies"](rows(maps["f"], b.fields[0][idx])))
    bc = _task_mse(ux_hat, b.fields[1][idx]).mean()
    opt = run.optimizers["maps"]
    opt.zero_grad()
    bc.backward()
    opt.step()
    return {"bc": bc.item()}


def fake(run, start: torch.Tensor, noise_std: torch.Tensor | None, maps: nn.ModuleDict) -> tuple[torch.Tensor, torch.Tensor]:
    """:meth:`gama.align.Run.fake` for every task: ``start`` (N, batch) indexes the tasks' self transitions."""
    f, g, pi = maps["f"], maps["g"], run.stacked["policies"]
    s, _, s2 = run.batches["x"].fields
    k = run.config.discriminator_steps
    if run.config.demo_discriminator:
        states = list(rows(f, torch.stack(window(s, s2, start, k))).unbind(0))
        return run._tuple(states, None), rows(g, pi(states[0]))
    x = s[start]
    z = rows(f, x)
    states, actions, ux = [z], [], None
    for _ in range(k):
        uy = pi(z)
        u = rows(g, uy)
        ux = u if ux is None else ux
        if noise_std is not None:
            uy = (uy + torch.randn(uy.shape, generator=run.noise) * noise_std).clamp(-1, 1)
            u = rows(g, uy)
        x = run.dynamics(x.flatten(0, 1), u.flatten(0, 1)).unflatten(0, x.shape[:2])
        z = rows(f, x)
        states.append(z)
        actions.append(uy)
    return run._tuple(states, actions), ux


def align_step(run, k: int) -> dict[str, float]:
    """:meth:`gama.align.Run._align_step` for every task: one update of every ``D_i`` (the sum of their
    losses), then one of the maps (the tasks' mean of ``lambda * generator + BC``)."""
    c = run.config
    if c.lr_decay:
        for name, lr in (("maps", c.map_lr), ("discriminators", c.discriminator_lr)):
            cosine_rate(run.optimizers[name], lr, k, c.align_steps)
    start = run.batches["x_windows"].draw(run.rng, c.batch_size)
    ux = run.batches["x"].fields[1][start]
    real_start = run.batches["y_windows"].draw(run.rng, c.batch_size)
    ys, ya, ys2 = run.batches["y"].fields
    states = window(ys, ys2, real_start, k=c.discriminator_steps)
    actions = None if c.demo_discriminator else [ya[real_start + t] for t in range(c.discriminator_steps)]
    noise_std = None
    if c.match_action_noise:
        with torch.no_grad():
            noise_std = (actions[0] - run.stacked["policies"](states[0])).std(dim=1, keepdim=True)
    fake_tuple, ux_hat = fake(run, start, noise_std, run.maps)
    real = run._tuple(states, actions).requires_grad_(c.grad_penalty > 0)
    D = run.stacked["discriminators"]
    D.requires_grad_(True)
    real_logits, fake_logits = D(real), D(fake_tuple.detach())
    d_loss = _task_bce(real_logits, 1.0) + _task_bce(fake_logits, 0.0)
    if c.grad_penalty > 0:  # R1, per task as in the one-task step
        (grad,) = torch.autograd.grad(real_logits.sum(), real, create_graph=True)
        d_loss = d_loss + c.grad_penalty / 2 * grad.pow(2).sum(dim=2).mean(dim=1)
    opt = run.optimizers["discriminators"]
    opt.zero_grad()
    d_loss.sum().backward()
    opt.step()

    D.requires_grad_(False)
    gen = _task_bce(D(fake_tuple), 1.0).mean()
    bc = _task_mse(ux_hat, ux).mean()
    opt = run.optimizers["maps"]
    opt.zero_grad()
    (c.adversarial_weight * gen + bc).backward()
    opt.step()
    run._average_maps()
    return {"bc": bc.item(), "discriminator": d_loss.mean().item(), "generator": gen.item()}


@torch.no_grad()
def gama_loss(run) -> float:
    """:meth:`gama.align.Run.gama_loss` computed for every task at once (the same number, to float tolerance)."""
    idx = run.batches["x"].local(run.eval_idx)
    fake_tuple, ux_hat = fake(run, idx, None, run.averaged)
    ux = run.batches["x"].fields[1][idx]
    gen = _task_bce(run.stacked["discriminators"](fake_tuple), 1.0)
    return float((_task_mse(ux_hat, ux) + run.config.adversarial_weight * gen).mean())
