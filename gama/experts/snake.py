"""Central-pattern-generator experts for the snakes: a travelling wave of joint torques.

Joint i (1-based, head to tail) is driven by ``a_i(t) = amplitude * sin(2 pi f t - i * phase_lag)``: a
wave running from head to tail pushes the fluid backwards and the snake forwards; reversing the lag
swims backwards. ``t`` counts environment steps of ``dt`` seconds (the policy keeps its own clock, the
observation holds no time). The frequency and lag per snake were tuned for forward speed by
:func:`tune_cpg` (grid search; the command and the measured speeds are in docs/environments-mujoco.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gama.envs.snake import FRAME_SKIP, TIMESTEP, SnakeEnv

__all__ = ["CPG", "TUNED", "SnakeExpert", "snake_expert", "tune_cpg", "cpg_return"]

DT = TIMESTEP * FRAME_SKIP


@dataclass(frozen=True)
class CPG:
    """A travelling torque wave: frequency (Hz), phase lag between neighbouring joints (rad), amplitude."""

    frequency: float
    phase_lag: float
    amplitude: float = 1.0


# tune_cpg(3) and tune_cpg(4) with their default grids (seed 0, 1000 steps)
TUNED: dict[int, CPG] = {3: CPG(0.5, 0.6), 4: CPG(0.4, 0.8)}


class SnakeExpert:
    """A :class:`CPG` open-loop controller for a snake of ``n_pods`` pods; ``direction=-1`` swims backwards."""

    def __init__(self, n_pods: int, cpg: CPG | None = None, direction: int = 1):
        if cpg is None and n_pods not in TUNED:
            raise ValueError(f"no tuned CPG for {n_pods} pods; pass cpg= (see tune_cpg)")
        self.n_pods = n_pods
        self.cpg = TUNED[n_pods] if cpg is None else cpg
        self.direction = direction
        self._step = 0

    def reset(self, seed: int | None = None) -> None:
        self._step = 0

    def act(self, observation: np.ndarray) -> np.ndarray:
        c = self.cpg
        t = self._step * DT
        self._step += 1
        joints = np.arange(1, self.n_pods)
        phase = 2 * math.pi * c.frequency * t - self.direction * joints * c.phase_lag
        return (c.amplitude * np.sin(phase)).astype(np.float32)


def snake_expert(task_kwargs: dict, n_pods: int) -> SnakeExpert:
    """The expert for one task of a snake domain (``task_kwargs`` as in the domain's task table)."""
    return SnakeExpert(n_pods, direction=int(task_kwargs.get("direction", 1)))


def cpg_return(n_pods: int, cpg: CPG, seeds: Sequence[int] = (0,), steps: int = 1000) -> tuple[float, float]:
    """Mean (return, forward distance) of the CPG over ``steps``-step episodes from each seed."""
    env = SnakeEnv(n_pods)
    returns, distances = [], []
    for seed in seeds:
        policy = SnakeExpert(n_pods, cpg)
        observation, info = env.reset(seed=seed)
        total = 0.0
        for _ in range(steps):
            observation, reward, _, _, info = env.step(policy.act(observation))
            total += reward
        returns.append(total)
        distances.append(info["forward_distance"])
    return float(np.mean(returns)), float(np.mean(distances))


def tune_cpg(
    n_pods: int,
    frequencies: Sequence[float] = (0.3, 0.4, 0.5, 0.6, 0.7),
    phase_lags: Sequence[float] = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4),
    steps: int = 1000,
) -> tuple[CPG, float]:
    """Grid-search frequency and lag for the fastest forward swim over ``steps`` steps; (best, its return)."""
    scored = [(cpg_return(n_pods, CPG(f, lag), steps=steps)[0], CPG(f, lag)) for f in frequencies for lag in phase_lags]
    best_return, best = max(scored, key=lambda pair: pair[0])
    return best, best_return
