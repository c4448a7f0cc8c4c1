"""GAMA's models stage with every alignment task updated in one step (``GamaConfig.batched_models``).

GAMA keeps one expert policy ``pi_y,Ti`` per alignment task (paper, Algorithm 1), fitted by behavioural cloning in
the models stage. Run one after the other the N policies cost a step of Python and small-matrix overhead each;
stacked (:class:`StackedMLP`), their layers are N-deep batched matrix products (``torch.baddbmm``), one call per
layer for all tasks (docs/benchmarks.md, "GAMA, per seed"). :func:`models_step` is
:meth:`gama.stages.Run._models_step` for every task at once: each policy gets the same updates as in the loop, on
its own minibatch; a step counts as N one-task steps. Tensors are (task, batch, feature).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gama.training import cosine_rate

__all__ = ["StackedMLP", "TaskBatches", "models_step"]


class StackedMLP(nn.Module):
    """The perceptrons ``nets`` (each a :func:`gama.networks.mlp`: linear layers, leaky ReLU between, an
    optional final tanh, all of one shape) as one module on stacked inputs: ``x[n]`` goes through ``nets[n]``.

    The weights are copies (``weights[j][n]`` is layer j's weight of ``nets[n]``, transposed); :meth:`stack_from`
    and :meth:`unstack_into` copy them from and to per-task modules, which keep the saved format.
    """

    def __init__(self, nets: Sequence[nn.Sequential]):
        super().__init__()
        linears = [m for m in nets[0] if isinstance(m, nn.Linear)]
        self.slope = next(m.negative_slope for m in nets[0] if isinstance(m, nn.LeakyReLU)) if len(linears) > 1 else 0.0
        self.squash = isinstance(nets[0][-1], nn.Tanh)
        n = len(nets)
        self.weights = nn.ParameterList(torch.empty(n, m.in_features, m.out_features) for m in linears)
        self.biases = nn.ParameterList(torch.empty(n, 1, m.out_features) for m in linears)
        self.stack_from(nets)

    @staticmethod
    def _linears(net: nn.Sequential) -> list[nn.Linear]:
        return [m for m in net if isinstance(m, nn.Linear)]

    @torch.no_grad()
    def stack_from(self, nets: Sequence[nn.Sequential]) -> None:
        """Copy the weights of ``nets`` into this module."""
        for n, net in enumerate(nets):
            for w, b, linear in zip(self.weights, self.biases, self._linears(net)):
                w[n].copy_(linear.weight.T)
                b[n, 0].copy_(linear.bias)

    @torch.no_grad()
    def unstack_into(self, nets: Sequence[nn.Sequential]) -> None:
        """Copy this module's weights into ``nets`` (the inverse of :meth:`stack_from`)."""
        for n, net in enumerate(nets):
            for w, b, linear in zip(self.weights, self.biases, self._linears(net)):
                linear.weight.copy_(w[n].T)
                linear.bias.copy_(b[n, 0])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` of shape (N, batch, in) to (N, batch, out)."""
        last = len(self.weights) - 1
        for j, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if j < last:
                x = F.leaky_relu(x, self.slope)
        return torch.tanh(x) if self.squash else x


class TaskBatches:
    """Every task's transitions as one tensor per field (tasks concatenated), and N per-task minibatches of indices
    into them drawn in one random call."""

    def __init__(self, data: Sequence[tuple[torch.Tensor, ...]]):
        sizes = [len(d[0]) for d in data]
        self.fields = [torch.cat([d[f] for d in data]) for f in range(len(data[0]))]
        self.lengths = np.array(sizes)
        self.offsets = torch.as_tensor(np.concatenate([[0], np.cumsum(sizes)[:-1]]), dtype=torch.long)

    def draw(self, rng: np.random.Generator, size: int) -> torch.Tensor:
        """(N, size) indices: task i's uniform over its own transitions."""
        j = (rng.random((len(self.lengths), size)) * self.lengths[:, None]).astype(np.int64)
        return torch.as_tensor(j) + self.offsets[:, None]


def models_step(run, k: int) -> dict[str, float]:
    """One models-stage update of every task: each ``pi_y,Ti`` (``run.stacked``) on its own minibatch of
    ``run.batches``, and ``P_x`` (when used) on N pooled minibatches."""
    c, b = run.config, run.batches
    opt = run.optimizers["models"]
    if c.model_lr_decay:
        cosine_rate(opt, c.model_lr, k, c.model_steps)
    idx = b.draw(run.rng, c.batch_size)
    policy = (run.stacked(b.fields[0][idx]) - b.fields[1][idx]).pow(2).mean(dim=(1, 2))  # each task's MSE, (N,)
    losses = {"policy": policy.sum()}
    if not c.demo_discriminator:
        pooled = run.x_pooled
        j = torch.as_tensor(run.rng.integers(len(pooled[0]), size=c.batch_size * len(run.tasks)))
        losses["dynamics"] = F.mse_loss(run.dynamics(pooled[0][j], pooled[1][j]), pooled[2][j])
    opt.zero_grad()
    sum(losses.values()).backward()
    opt.step()
    return {"policy": policy.mean().item(), **{n: v.item() for n, v in losses.items() if n != "policy"}}
