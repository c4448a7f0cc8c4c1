"""Small torch building blocks for GAMA: multilayer perceptrons and per-domain affine normalisers.

Every GAMA network works in *normalised* coordinates: states standardised per domain (mean 0, std 1
from that domain's demonstrations) and actions scaled per domain to the box [-1, 1]. Normalising
each domain separately is what lets one learning rate suit maps between, say, a pendulum velocity in
[-8, 8] and a cosine in [-1, 1].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["mlp", "Affine", "BCPolicy"]


def mlp(
    in_dim: int,
    out_dim: int,
    hidden: Sequence[int],
    squash: bool = False,
    spectral_norm: bool = False,
    slope: float = 0.2,
) -> nn.Sequential:
    """A leaky-ReLU perceptron ``in_dim -> hidden... -> out_dim``; ``squash`` ends with tanh (outputs in [-1, 1]).

    ``spectral_norm`` wraps every linear layer in spectral normalisation (a 1-Lipschitz discriminator). ``slope`` is
    the leaky ReLU's negative slope: 0.2 for GAMA's networks, torch's default 0.01 for the neural baselines'.
    """
    sizes = [in_dim, *hidden, out_dim]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        linear = nn.Linear(a, b)
        layers.append(nn.utils.parametrizations.spectral_norm(linear) if spectral_norm else linear)
        if i < len(sizes) - 2:
            layers.append(nn.LeakyReLU(slope))
    if squash:
        layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class Affine(nn.Module):
    """The elementwise map ``x -> (x - shift) / scale`` (``normalize``) and its inverse (``denormalize``).

    Built from data with :meth:`standardize` (states) or :meth:`unit_box` (actions); saved with the
    module's state dict (shift and scale are buffers).
    """

    def __init__(self, shift: np.ndarray, scale: np.ndarray):
        super().__init__()
        self.register_buffer("shift", torch.as_tensor(np.asarray(shift, dtype=np.float32)))
        self.register_buffer("scale", torch.as_tensor(np.asarray(scale, dtype=np.float32)))

    @classmethod
    def standardize(cls, data: np.ndarray, min_scale: float = 1e-3) -> Affine:
        """Mean 0 and standard deviation 1 on ``data`` (rows are samples); near-constant columns keep scale
        ``min_scale``."""
        data = np.asarray(data, dtype=np.float64)
        return cls(data.mean(axis=0), np.maximum(data.std(axis=0), min_scale))

    @classmethod
    def unit_box(cls, data: np.ndarray, min_scale: float = 1e-3) -> Affine:
        """Maps the per-column range of ``data`` onto [-1, 1] (what a tanh-squashed output can reach)."""
        data = np.asarray(data, dtype=np.float64)
        low, high = data.min(axis=0), data.max(axis=0)
        return cls((high + low) / 2, np.maximum((high - low) / 2, min_scale))

    @classmethod
    def identity(cls, dim: int) -> Affine:
        return cls(np.zeros(dim), np.ones(dim))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.shift) / self.scale

    def denormalize(self, z: torch.Tensor) -> torch.Tensor:
        return z * self.scale + self.shift


class BCPolicy(nn.Module):
    """A deterministic policy ``obs -> action``: a tanh-squashed perceptron between normalised coordinates.

    ``forward`` works on normalised tensors (differentiable, used inside GAMA's generator);
    ``act`` on one raw numpy observation (the :class:`~gama.domains.Policy` protocol).
    """

    def __init__(self, obs_norm: Affine, act_norm: Affine, hidden: Sequence[int] = (300, 200)):
        super().__init__()
        self.obs_norm, self.act_norm = obs_norm, act_norm
        self.net = mlp(len(obs_norm.shift), len(act_norm.shift), hidden, squash=True)

    def forward(self, z_obs: torch.Tensor) -> torch.Tensor:
        return self.net(z_obs)

    def loss(self, z_obs: torch.Tensor, u_act: torch.Tensor) -> torch.Tensor:
        """The behavioural-cloning loss: mean squared error in normalised action units."""
        return ((self(z_obs) - u_act) ** 2).mean()

    def reset(self, seed: int | None = None) -> None:
        pass

    @torch.no_grad()
    def act(self, observation: np.ndarray) -> np.ndarray:
        z = self.obs_norm.normalize(torch.as_tensor(np.asarray(observation, dtype=np.float32)))
        return self.act_norm.denormalize(self(z)).numpy()
