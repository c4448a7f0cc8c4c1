"""N perceptrons of one shape as one module, for updating every alignment task's network in one step.

GAMA keeps one expert policy ``pi_y,Ti`` and one discriminator ``D_i`` per alignment task (paper, Algorithm 1).
Run one after the other they cost a step of Python and small-matrix overhead each; stacked, the N networks'
layers are N-deep batched matrix products (``torch.baddbmm``), one call per layer for all tasks
(docs/benchmarks.md, "GAMA, per seed").
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["StackedMLP"]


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
