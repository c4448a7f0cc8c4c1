"""Generative Adversarial MDP Alignment (GAMA, paper Algorithm 1) in torch, resumable and reproducible.

Given an alignment task set of unpaired self (x) and expert (y) demonstrations, :func:`align` learns

- ``pi_y,Ti``: an expert policy per alignment task, by behavioural cloning on the expert demonstrations;
- ``P_x``: a model of the self-domain dynamics, by regression on the self transitions;
- ``f: S_x -> S_y`` and ``g: A_y -> A_x`` so that the composite ``g . pi_y,Ti . f`` imitates the self
  demonstrations (the BC term standing for the paper's KL term, eq. 6) while per-task discriminators
  ``D_i`` cannot tell expert tuples ``(s_y, a_y, s'_y)`` from the fake tuples
  ``(f(s), pi_y(f(s)), f(P_x(s, g(pi_y(f(s))))))`` (distribution matching, ``sigma_xy = sigma_yy``);
- ``f^-1: S_y -> S_x`` afterwards, as the inverse of the selected ``f`` (for GAMA-DA).

With several restarts, the lowest-GAMA-loss one is kept, or (``average_restarts_within``) the mean of the
restarts whose maps agree with it, its ``f^-1`` refitted.

Training runs through four stages on one global step counter (``models``, ``pretrain``, ``align``,
``inverse``); a run directory holds ``checkpoint.pt`` (everything needed to resume exactly, written
atomically), ``log.csv`` and, when done, the :class:`Alignment` (``alignment.json``, ``alignment.pt``).
The alignment kept is the one with the lowest GAMA loss (BC + weighted generator loss on a fixed
evaluation batch), as in the released code. See docs/gama.md for defaults and departures.

The hyperparameters are in :mod:`gama.config` (``GamaConfig``), the saved result in :mod:`gama.alignment`
(``Alignment``), the run directory's files in :mod:`gama.rundir` (``CheckpointError``): import them from there.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from gama.alignment import ALIGNMENT_FORMAT, Alignment, MeanMap, alignment_modules, load_error, unsafe_pickle
from gama.batched import StackedMLP, TaskBatches, models_step
from gama.config import GamaConfig, trained_config
from gama.demos import MAX_ABS_VALUE, check_demonstrations, transitions
from gama.domains import get_domain
from gama.networks import Affine, BCPolicy, mlp
from gama.rundir import (
    CheckpointError,
    RunLog,
    atomic_write,
    check_sha256,
    check_tensorboard,
    content_sha256,
    load_optimiser,
    run_lock,
)
from gama.training import cosine_rate, window, window_starts

__all__ = ["align", "Run", "NonFiniteLossError"]

CHECKPOINT_FORMAT = "gama-checkpoint/1"


class NonFiniteLossError(FloatingPointError, ValueError):
    """A loss became NaN or infinite: :func:`align` stopped before checkpointing that step, so the run
    directory keeps its last good checkpoint. A ``ValueError`` too: the cause is the settings (the demonstrations
    were checked finite and bounded before training)."""


class Dynamics(nn.Module):
    """``P_x(s, a) = s + net(s, a)`` in normalised coordinates (a residual model of the self dynamics)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(obs_dim + act_dim, obs_dim, hidden)

    def forward(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return z + self.net(torch.cat([z, u], dim=1))


# ------------------------------------------------------------------------------------------------- data


def _transitions(episodes: Sequence, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`gama.demos.transitions` with the task named in its error."""
    try:
        return transitions(episodes)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}; every alignment task needs self and expert demonstrations") from None


def _domain_layout(name: str, obs_dim: int, act_dim: int) -> dict:
    domain = get_domain(name)
    dims = sorted(domain.agent_dims + domain.goal_dims)
    if dims != list(range(obs_dim)):
        raise ValueError(
            f"domain {name!r}: agent_dims {domain.agent_dims} and goal_dims {domain.goal_dims} must partition "
            f"the {obs_dim} observation entries of its demonstrations"
        )
    return {
        "name": name,
        "agent_dims": list(domain.agent_dims),
        "goal_dims": list(domain.goal_dims),
        "obs_dim": obs_dim,
        "act_dim": act_dim,
    }


def _fingerprint(arrays: Sequence[np.ndarray]) -> str:
    digest = hashlib.sha256()
    for a in arrays:
        digest.update(str(a.shape).encode())
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()


# -------------------------------------------------------------------------------------------------- run


class Run:
    """All state of one GAMA run: data, networks, optimisers, random generators, the best alignment so far.

    :func:`align` drives it; diagnostics (``benchmarks/``) read it. In normalised coordinates: ``x_data[i]`` and
    ``y_data[i]`` are task ``i``'s self and expert transitions ``(s, a, s')``, ``x_pooled`` the self ones of all
    tasks; ``maps`` holds ``f``, ``g``, ``f^-1`` and the normalisations, ``averaged`` their moving average;
    ``policies[i]`` is ``pi_y,Ti``, ``dynamics`` ``P_x``; ``eval_idx[i]`` the fixed evaluation starts of the GAMA
    loss; :meth:`fake` makes the fake tuples of Algorithm 1. ``step`` counts updates over all stages.
    """

    def __init__(self, task_set, seed: int, config: GamaConfig, restart: int = 0):
        self.seed, self.config, self.restart = int(seed), config, int(restart)
        # restart 0 draws from the seed itself, restart r > 0 from the seed sequence (seed, r)
        init_seed = self.seed
        if restart:
            init_seed = int(np.random.SeedSequence([self.seed, restart]).generate_state(1)[0])
        pair = task_set.spec
        self.tasks = list(task_set.alignment)
        if not self.tasks:
            raise ValueError(f"task set for {task_set.pair!r} has no alignment tasks")
        raw = {
            t: (
                _transitions(task_set.alignment[t][0], f"alignment task {t!r} (self)"),
                _transitions(task_set.alignment[t][1], f"alignment task {t!r} (expert)"),
            )
            for t in self.tasks
        }
        x_all = [np.concatenate([raw[t][0][k] for t in self.tasks]) for k in range(3)]
        y_all = [np.concatenate([raw[t][1][k] for t in self.tasks]) for k in range(3)]
        x = _domain_layout(pair.self_domain, x_all[0].shape[1], x_all[1].shape[1])
        y = _domain_layout(pair.expert_domain, y_all[0].shape[1], y_all[1].shape[1])
        if len(x["goal_dims"]) != len(y["goal_dims"]):
            raise ValueError(f"pair {pair.name!r}: self and expert goals differ in size, so goals cannot be copied")
        self.pair, self.truth = pair, pair.ground_truth
        self.fingerprint = {
            "pair": pair.name,
            "seed": self.seed,
            "restart": self.restart,
            "config": config.trained_dict(),
            "data": _fingerprint([a for t in self.tasks for side in raw[t] for a in side]),
        }
        norms = {
            "x_obs": Affine.standardize(x_all[0]),
            "y_obs": Affine.standardize(y_all[0]),
            "x_act": Affine.unit_box(x_all[1]),
            "y_act": Affine.unit_box(y_all[1]),
        }
        self.spec = {
            "format": ALIGNMENT_FORMAT,
            "pair": pair.name,
            "self": x,
            "expert": y,
            "config": config.to_dict(),
            "info": {"seed": self.seed, "tasks": self.tasks},
        }

        def normalised(side, obs_norm, act_norm):
            s, a, s2 = (torch.as_tensor(v) for v in side)
            return obs_norm.normalize(s), act_norm.normalize(a), obs_norm.normalize(s2)

        self.x_data = [normalised(raw[t][0], norms["x_obs"], norms["x_act"]) for t in self.tasks]
        self.y_data = [normalised(raw[t][1], norms["y_obs"], norms["y_act"]) for t in self.tasks]
        # where a window of discriminator_steps transitions starts inside one episode: the expert's real windows
        # and, with demo_discriminator, the self demonstrations' fake ones (else every self transition starts one)
        k = config.discriminator_steps
        self.y_starts = [window_starts(task_set.alignment[t][1], k, "expert") for t in self.tasks]
        k_x = k if config.demo_discriminator else 1
        self.x_starts = [window_starts(task_set.alignment[t][0], k_x, "self") for t in self.tasks]
        self.x_raw_obs = [torch.as_tensor(raw[t][0][0]) for t in self.tasks]
        self.x_pooled = [torch.cat([d[k] for d in self.x_data]) for k in range(3)]
        y_steps = torch.cat([d[2] - d[0] for d in self.y_data])
        self.step_scale = y_steps.std(dim=0).clamp_min(1e-3) if config.transition_features else None

        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(init_seed)
            self.maps = alignment_modules(self.spec, norms)
            n = len(self.tasks)
            self.policies = nn.ModuleList(
                BCPolicy(norms["y_obs"], norms["y_act"], config.policy_hidden) for _ in self.tasks
            )
            self.dynamics = Dynamics(x["obs_dim"], x["act_dim"], config.dynamics_hidden)
            d_in = (k + 1) * y["obs_dim"] + (0 if config.demo_discriminator else k * y["act_dim"])
            self.discriminators = nn.ModuleList(mlp(d_in, 1, config.discriminator_hidden) for _ in range(n))
        # with batched_models, the models stage trains the policies as one stacked network (gama.batched); the
        # per-task modules keep the saved format and are synchronised with it (sync_tasks)
        self.stacked = StackedMLP([p.net for p in self.policies]) if config.batched_models else None
        self.batches = TaskBatches(self.y_data) if config.batched_models else None
        policies = self.policies if self.stacked is None else self.stacked
        f, g, f_inv = self.maps["f"], self.maps["g"], self.maps["f_inv"]
        # The exponential moving average of (f, g) (Yazici et al. 2019: averaging a GAN's generator damps the
        # oscillation around the equilibrium); with map_average = 0 it is the raw maps themselves. It starts
        # from the initial weights and is updated on alignment steps only; by the time selection starts
        # (select_after) the initial weights' share is map_average ** (select_after * align_steps), e.g. 5e-5.
        self.averaged = (
            nn.ModuleDict({**self.maps, "f": copy.deepcopy(f), "g": copy.deepcopy(g)})
            if config.map_average
            else self.maps
        )
        # foreach: one fused update over the many small tensors (the same numbers, a few percent faster on CPU)
        self.optimizers = {
            name: torch.optim.Adam(params, lr=lr, foreach=True)
            for name, params, lr in (
                ("models", [*policies.parameters(), *self.dynamics.parameters()], config.model_lr),
                ("maps", [*f.parameters(), *g.parameters()], config.map_lr),
                ("discriminators", self.discriminators.parameters(), config.discriminator_lr),
                ("inverse", f_inv.parameters(), config.map_lr),
            )
        }
        self.rng = np.random.default_rng([self.seed, 0] + ([restart] if restart else []))  # minibatches
        # the fixed evaluation batch for the GAMA loss: the same for every restart, so their losses compare
        eval_rng = np.random.default_rng([self.seed, 1])
        self.eval_idx = [s[torch.as_tensor(eval_rng.integers(len(s), size=config.eval_size))] for s in self.x_starts]
        self.step = 0
        self._trainable_stage: str | None = None  # the stage whose modules are unfrozen (_set_trainable)
        self.best: dict[str, Any] = {"loss": math.inf, "step": -1, "f": None, "g": None}

    def sync_tasks(self, to_stacked: bool = False) -> None:
        """With ``batched_models``: copy the stacked policies' weights into the per-task ones (or, with ``to_stacked``,
        back), so that what is saved, read or restored is the same either way."""
        if self.stacked is not None:
            modules = [p.net for p in self.policies]
            self.stacked.stack_from(modules) if to_stacked else self.stacked.unstack_into(modules)

    # ------------------------------------------------------------------ schedule

    @property
    def total_steps(self) -> int:
        return sum(self.config.stage_steps.values())

    def stage_at(self, step: int) -> tuple[str, int]:
        """The stage of global ``step`` and the step's index inside that stage."""
        start = 0
        for stage, n in self.config.stage_steps.items():
            if step < start + n:
                return stage, step - start
            start += n
        raise IndexError(step)

    def _batch(self, data: Sequence[torch.Tensor]) -> list[torch.Tensor]:
        idx = torch.as_tensor(self.rng.integers(len(data[0]), size=self.config.batch_size))
        return [d[idx] for d in data]

    # ------------------------------------------------------------------ losses

    def fake(self, i: int, start: torch.Tensor, maps: nn.ModuleDict | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """For the self transitions ``start`` of task ``i``: the fake tuple
        ``(f(s), pi(f(s)), f(P_x(s, g(pi(f(s))))))`` and the composite's actions ``g(pi(f(s)))``.

        With ``discriminator_steps = k > 1`` the tuple goes on for k steps of the composite policy through
        ``P_x``: ``(f(s_0), pi(f(s_0)), f(s_1), ..., f(s_k))``. With ``demo_discriminator`` the tuple is instead
        the self demonstration's own next k states from ``start``, mapped: ``(f(s_0), ..., f(s_k))``, with no
        fitted policy or model in it: under an exact reduction, at the ground truth it has the expert windows'
        distribution whatever the fitted models' errors.
        ``maps`` defaults to the maps being trained.
        """
        maps = self.maps if maps is None else maps
        f, g = maps["f"], maps["g"]
        s, _, s2 = self.x_data[i]
        k = self.config.discriminator_steps
        if self.config.demo_discriminator:
            # one call of f on the k + 1 state batches stacked (cheaper than k + 1 calls on small batches)
            states = list(f(torch.cat(window(s, s2, start, k))).split(len(start)))
            return self._tuple(states, None), g(self.policies[i](states[0]))
        x = s[start]
        z = f(x)
        states, actions, ux = [z], [], None
        for _ in range(k):
            uy = self.policies[i](z)
            u = g(uy)
            ux = u if ux is None else ux
            x = self.dynamics(x, u)
            z = f(x)
            states.append(z)
            actions.append(uy)
        return self._tuple(states, actions), ux

    def _real(self, i: int) -> tuple[list[torch.Tensor], list[torch.Tensor] | None]:
        """A minibatch of the expert's windows of k consecutive steps of task ``i``: states, and actions
        (``None`` with ``demo_discriminator``, whose windows have none)."""
        s, a, s2 = self.y_data[i]
        k, starts = self.config.discriminator_steps, self.y_starts[i]
        start = starts[torch.as_tensor(self.rng.integers(len(starts), size=self.config.batch_size))]
        actions = None if self.config.demo_discriminator else [a[start + t] for t in range(k)]
        return window(s, s2, start, k), actions

    def _tuple(self, states: list[torch.Tensor], actions: list[torch.Tensor] | None) -> torch.Tensor:
        """A discriminator's input ``(s_0, a_0, s_1, ..., s_k)``, or ``(s_0, ..., s_k)`` with ``actions=None``.
        With ``transition_features``, each ``s_t+1`` enters as the step ``s_t+1 - s_t`` divided by the expert
        steps' spread: the same information (an invertible linear change of variables), but a transition's
        dynamics show on the scale of the state instead of as a small difference between two large inputs."""
        parts = [states[0]]
        for t in range(1, len(states)):
            if actions is not None:
                parts.append(actions[t - 1])
            parts.append(states[t] if self.step_scale is None else (states[t] - states[t - 1]) / self.step_scale)
        return torch.cat(parts, dim=-1)

    def _set_trainable(self, stage: str) -> None:
        """Freeze every module but the stage's (done once per stage: walking all parameters each step cost
        about a tenth of a reacher step)."""
        if stage == self._trainable_stage:
            return
        self._trainable_stage = stage
        for module, on in (
            (self.policies, stage == "models"),
            (self.dynamics, stage == "models"),
            (self.maps["f"], stage in ("pretrain", "align")),
            (self.maps["g"], stage in ("pretrain", "align")),
            (self.discriminators, False),
            (self.maps["f_inv"], stage == "inverse"),
        ):
            module.requires_grad_(on)
        if self.stacked is not None:
            self.stacked.requires_grad_(stage == "models")
            if stage != "models":  # the one-task stages use the per-task policies
                self.sync_tasks()

    def train_step(self) -> tuple[str, int, dict[str, float]]:
        """One update; returns the stage, how many of its steps are now done, and the losses. With
        ``batched_models`` a models update is of every task and counts as N steps (fewer at the stage's end, which it
        does not pass)."""
        stage, k = self.stage_at(self.step)
        self._set_trainable(stage)
        if self.stacked is not None and stage == "models":
            losses = models_step(self, k)
            n = min(len(self.tasks), self.config.stage_steps[stage] - k)
        else:
            losses, n = getattr(self, f"_{stage}_step")(k), 1
        self.step += n
        return stage, k + n, losses

    def _models_step(self, k: int) -> dict[str, float]:
        """One BC update of ``pi_y,Ti`` and, when the fake tuples use it, one of ``P_x`` (the demonstration
        windows of ``demo_discriminator`` do not)."""
        c, i = self.config, k % len(self.tasks)
        opt = self.optimizers["models"]
        if c.model_lr_decay:
            cosine_rate(opt, c.model_lr, k, c.model_steps)
        zy, uy = self._batch(self.y_data[i][:2])
        losses = {"policy": F.mse_loss(self.policies[i](zy), uy)}  # BCPolicy.loss, for either kind of policy
        if not c.demo_discriminator:
            zx, ux, zx2 = self._batch(self.x_pooled)
            losses["dynamics"] = F.mse_loss(self.dynamics(zx, ux), zx2)
        opt.zero_grad()
        sum(losses.values()).backward()
        opt.step()
        return {name: loss.item() for name, loss in losses.items()}

    def _pretrain_step(self, k: int) -> dict[str, float]:
        i = k % len(self.tasks)
        zx, ux = self._batch(self.x_data[i][:2])
        bc = F.mse_loss(self.maps["g"](self.policies[i](self.maps["f"](zx))), ux)
        opt = self.optimizers["maps"]
        opt.zero_grad()
        bc.backward()
        opt.step()
        return {"bc": bc.item()}

    def _align_step(self, k: int) -> dict[str, float]:
        """Algorithm 1's inner step for task ``i = k mod N``: one discriminator update, then one map update."""
        c, i = self.config, k % len(self.tasks)
        if c.lr_decay:
            for name, lr in (("maps", c.map_lr), ("discriminators", c.discriminator_lr)):
                cosine_rate(self.optimizers[name], lr, k, c.align_steps)
        starts = self.x_starts[i]
        start = starts[torch.as_tensor(self.rng.integers(len(starts), size=c.batch_size))]
        ux = self.x_data[i][1][start]
        states, actions = self._real(i)
        fake, ux_hat = self.fake(i, start)
        real = self._tuple(states, actions).requires_grad_(c.grad_penalty > 0)
        D = self.discriminators[i]
        D.requires_grad_(True)
        real_logits, fake_logits = D(real), D(fake.detach())
        d_loss = F.binary_cross_entropy_with_logits(real_logits, torch.ones_like(real_logits))
        d_loss = d_loss + F.binary_cross_entropy_with_logits(fake_logits, torch.zeros_like(fake_logits))
        if c.grad_penalty > 0:  # R1: penalise the discriminator's gradient on real tuples
            (grad,) = torch.autograd.grad(real_logits.sum(), real, create_graph=True)
            d_loss = d_loss + c.grad_penalty / 2 * grad.pow(2).sum(dim=1).mean()
        opt = self.optimizers["discriminators"]
        opt.zero_grad()
        d_loss.backward()
        opt.step()

        D.requires_grad_(False)
        gen = self.generator_loss(i, fake)
        bc = F.mse_loss(ux_hat, ux)
        opt = self.optimizers["maps"]
        opt.zero_grad()
        (c.adversarial_weight * gen + bc).backward()
        opt.step()
        self._average_maps()
        return {"bc": bc.item(), "discriminator": d_loss.item(), "generator": gen.item()}

    @torch.no_grad()
    def _average_maps(self) -> None:
        """One step of the maps' moving average (``map_average``), after an alignment update."""
        if self.config.map_average:
            for name in ("f", "g"):
                for avg, new in zip(self.averaged[name].parameters(), self.maps[name].parameters()):
                    avg.lerp_(new, 1.0 - self.config.map_average)

    def generator_loss(self, i: int, fake: torch.Tensor) -> torch.Tensor:
        logits = self.discriminators[i](fake)
        return F.binary_cross_entropy_with_logits(logits, torch.ones_like(logits))

    def _inverse_step(self, k: int) -> dict[str, float]:
        if k == 0 and self.best["f"] is not None:  # f^-1 inverts the selected alignment
            for maps in (self.maps, self.averaged):
                maps["f"].load_state_dict(self.best["f"])
                maps["g"].load_state_dict(self.best["g"])
        zx = self._batch(self.x_pooled[:1])[0]
        return {"inverse": _inverse_update(self.maps["f"], self.maps["f_inv"], self.optimizers["inverse"], zx)}

    @torch.no_grad()
    def gama_loss(self) -> float:
        """BC + lambda * generator loss, summed over tasks, on the fixed evaluation batch (model selection)."""
        total = 0.0
        for i, d in enumerate(self.x_data):
            fake, ux_hat = self.fake(i, self.eval_idx[i], self.averaged)
            ux = d[1][self.eval_idx[i]]
            total += (
                F.mse_loss(ux_hat, ux).item() + self.config.adversarial_weight * self.generator_loss(i, fake).item()
            )
        return total / len(self.tasks)

    @torch.no_grad()
    def truth_error(self) -> float | None:
        """Table 1's metric of the current ``f`` on the evaluation states (logged only; never used to select)."""
        if self.truth is None:
            return None
        from gama.metrics import state_map_error

        obs = torch.cat([o[i] for o, i in zip(self.x_raw_obs, self.eval_idx)]).numpy()
        return state_map_error(Alignment(self.spec, self.averaged).map_states, self.pair, obs)

    def consider_best(self, done: int) -> float:
        """The GAMA loss after ``done`` alignment steps; the maps become the best so far if it is the lowest
        since ``select_after`` of the stage (before that the discriminators are weak, and a weak
        discriminator gives a low loss to a poor map)."""
        loss = self.gama_loss()
        if done >= self.config.select_after * self.config.align_steps and loss < self.best["loss"]:
            self.best = {
                "loss": loss,
                "step": self.step,
                "f": _copy_state(self.averaged["f"]),
                "g": _copy_state(self.averaged["g"]),
            }
        return loss

    def align_stalled(self, done: int) -> bool:
        """Whether the align stage ends here (``align_patience``): selection has started and the last
        ``align_patience`` GAMA-loss evaluations brought no new lowest one. Read from the step of the best so far,
        so a resumed run stops where the uninterrupted one does."""
        c = self.config
        return (
            c.align_patience > 0
            and c.select_after * c.align_steps <= done < c.align_steps
            and self.step - self.best["step"] >= c.align_patience * c.eval_every
        )

    def alignment(self, complete: bool) -> Alignment:
        spec = json.loads(json.dumps(self.spec))
        spec["info"].update(
            step=self.step,
            complete=complete,
            restart=self.restart,
            best_step=self.best["step"],
            gama_loss=self.best["loss"] if self.best["f"] is not None else None,
        )
        modules = alignment_modules(spec)
        modules.load_state_dict(self.averaged.state_dict())
        if self.best["f"] is not None:
            modules["f"].load_state_dict(self.best["f"])
            modules["g"].load_state_dict(self.best["g"])
        return Alignment(spec, modules)

    # ------------------------------------------------------------------ checkpoints

    def state(self) -> dict[str, Any]:
        """Everything :meth:`restore` needs, with its SHA-256 (``"sha256"``, checked on restore)."""
        self.sync_tasks()
        state = {
            "format": CHECKPOINT_FORMAT,
            "fingerprint": self.fingerprint,
            "step": self.step,
            "modules": {
                name: getattr(self, name).state_dict()
                for name in ("maps", "averaged", "policies", "dynamics", "discriminators")
            },
            "optimizers": {name: opt.state_dict() for name, opt in self.optimizers.items()},
            "rng": {"numpy": json.dumps(self.rng.bit_generator.state)},
            "best": self.best,
        }
        return {**state, "sha256": content_sha256(state)}

    def restore(self, path: Path) -> None:
        """Resume from the checkpoint ``path``, refusing (a :class:`CheckpointError`, nothing restored) one that is
        damaged, altered, of another run, or re-signed with a step outside the run."""
        if not path.is_file():  # a FIFO would block torch.load forever, a device never end it
            raise CheckpointError(f"{path} is not a regular file (a directory, a FIFO or a device); remove it")
        try:
            state = torch.load(path, weights_only=True)
            if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
                raise CheckpointError(f"{path} is not a GAMA checkpoint (format {CHECKPOINT_FORMAT!r} expected)")
        except CheckpointError:
            raise
        except Exception as exc:  # torch.load raises many types on a damaged file
            if unsafe_pickle(exc):  # torch's several-line refusal would suggest loading it unsafely
                raise CheckpointError(
                    f"{path} holds more than tensors and plain values and is not loaded (loading it could run code); "
                    "delete it to start over"
                ) from exc
            raise CheckpointError(
                f"{path} is corrupt or truncated ({load_error(exc)}); delete it to start over"
            ) from exc
        check_sha256(
            {k: v for k, v in state.items() if k != "sha256"},
            state.get("sha256"),
            path,
            "delete it to start the run over, or put back a copy",
        )
        for key, value in self.fingerprint.items():
            saved = state["fingerprint"].get(key)
            if key == "config":
                saved = GamaConfig.saved_with_defaults(saved)
                saved = trained_config(saved) if isinstance(saved, dict) else saved
            if saved != value:
                detail = "the demonstrations differ" if key == "data" else f"saved {saved!r}, now {value!r}"
                raise CheckpointError(
                    f"{path} belongs to another run: its {key} does not match ({detail}); use a new output "
                    f"directory or the original settings to resume"
                )
        step = state.get("step")
        if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step <= self.total_steps:
            raise CheckpointError(
                f"{path} records step {str(step)[:40]}, outside this run's 0..{self.total_steps} steps; delete it to "
                "start over"
            )
        try:  # re-signed content of other shapes: torch raises at load, or at the next step for an optimiser
            for name, module_state in state["modules"].items():
                getattr(self, name).load_state_dict(module_state)
            self.sync_tasks(to_stacked=True)
            for name, opt_state in state["optimizers"].items():
                load_optimiser(self.optimizers[name], opt_state)
        except (RuntimeError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise CheckpointError(
                f"{path} does not fit this run's networks ({load_error(exc)}); delete it to start over"
            ) from exc
        self.rng.bit_generator.state = json.loads(state["rng"]["numpy"])
        self.step, self.best = int(state["step"]), state["best"]


def _inverse_update(f: nn.Module, f_inv: nn.Module, optimizer: torch.optim.Optimizer, zx: torch.Tensor) -> float:
    """One update of ``f^-1`` towards ``f^-1 . f = identity`` on the (normalised) self states ``zx``."""
    with torch.no_grad():
        zy_hat = f(zx)
    loss = F.mse_loss(f_inv(zy_hat), zx)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return loss.item()


def _copy_state(module: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def align(
    task_set,
    seed: int = 0,
    config: GamaConfig | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
    max_steps: int | None = None,
    tensorboard: bool = False,
) -> Alignment:
    """Learn an alignment from ``task_set``'s alignment tasks by GAMA (Algorithm 1).

    Args:
        task_set: a :class:`gama.demos.TaskSet` (its ``pair`` must be registered).
        seed: fixes initialisation, minibatches and noise: the same seed and data give the same result,
            resumed or not.
        config: hyperparameters; by default :meth:`GamaConfig.for_pair` of the task set's pair (the defaults
            with that pair's measured adjustments).
        out: run directory: checkpoints, ``log.csv`` and the final alignment go there; if it holds a
            checkpoint of the same run, training resumes from it (another run's gives :class:`CheckpointError`).
        progress: show a progress bar with the current losses.
        max_steps: stop (checkpointed) after this many global steps, e.g. to split a run; calling again
            with the same ``out`` resumes. The alignment returned by a stopped run is marked incomplete.
        tensorboard: also write the log's numbers as TensorBoard scalars to ``out/tensorboard`` (needs ``out``
            and the ``tensorboard`` package); view them with ``tensorboard --logdir out``.

    With ``config.restarts = R > 1`` the run is made of R independent runs (in ``out/restart-0`` ...;
    restart 0 is the plain run of ``seed``, restart r draws its maps, discriminators and minibatches from the
    seed sequence ``(seed, r)`` and reuses restart 0's fitted models), run one after the other; the
    alignment with the lowest GAMA loss (on the same evaluation batch and models for all) is kept, as the
    released code kept the lowest-loss run of several seeds, or with ``config.average_restarts_within`` the
    mean of the restarts whose ``f`` agrees with the kept one's; the result is saved in ``out``. ``max_steps``
    then counts each restart's steps, and an unfinished restart's alignment is returned (marked incomplete).
    The restarts' run directories do not depend on ``restarts`` or ``average_restarts_within``: changing
    either reuses the restarts already trained (a one-restart run's files move to ``out/restart-0`` when
    ``restarts`` is raised, and with ``restart-0`` present ``restarts = 1`` keeps restart 0 from there).

    Demonstrations holding NaN, infinity or a magnitude above :data:`gama.demos.MAX_ABS_VALUE` are refused
    (``ValueError``) before any training, whatever built the task set. A NaN or infinite loss then stops the run with
    :class:`NonFiniteLossError` before that step is checkpointed.
    """
    check_demonstrations(task_set)
    config = GamaConfig.for_pair(task_set.pair) if config is None else config
    out = Path(out) if out is not None else None
    if tensorboard:
        check_tensorboard(out)
    torch_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with run_lock(out):
            return _align(task_set, seed, config, out, progress, max_steps, tensorboard)
    finally:
        torch.set_num_threads(torch_threads)


def _align(task_set, seed, config, out, progress, max_steps, tensorboard) -> Alignment:
    if config.restarts == 1 and (out is None or not (out / "restart-0").is_dir()):
        return _align_once(task_set, seed, config, 0, out, progress, max_steps, tensorboard)[0]
    if out is not None:
        _adopt_plain_run(out)
    candidates, models = [], None
    for r in range(config.restarts):
        sub = out / f"restart-{r}" if out is not None else None
        alignment, run = _align_once(task_set, seed, config, r, sub, progress, max_steps, tensorboard, models)
        if not alignment.info["complete"]:
            return alignment
        candidates.append(alignment)
        models = models or {"policies": run.policies.state_dict(), "dynamics": run.dynamics.state_dict()}
    losses = [a.info["gama_loss"] if a.info["gama_loss"] is not None else math.inf for a in candidates]
    result = _combine_restarts(run, candidates, int(np.argmin(losses)))
    result.info["restart_gama_losses"] = losses
    if out is not None:
        result.save(out)
    return result


# what a run with one restart keeps in its directory; the checkpoint last, so that a move cut short is taken up again
_RUN_FILES = ("log.csv", "tensorboard", "alignment.pt", "alignment.json", "checkpoint.pt")


def _adopt_plain_run(out: Path) -> None:
    """Move a one-restart run's files in ``out`` to ``out/restart-0``, where a run of several restarts keeps
    restart 0 (the same run: its fingerprint leaves out the restart fields), so raising ``restarts`` resumes it
    instead of starting over."""
    if not (out / "checkpoint.pt").is_file() or (out / "restart-0" / "checkpoint.pt").exists():
        return
    (out / "restart-0").mkdir(exist_ok=True)
    for name in _RUN_FILES:
        if (out / name).exists():
            os.replace(out / name, out / "restart-0" / name)


def _combine_restarts(run: Run, candidates: list[Alignment], kept: int) -> Alignment:
    """The kept restart's alignment or, with ``average_restarts_within`` > 0, the mean of the restarts whose ``f``
    is within that distance of the kept one's (the mean l2 distance in the expert's standardised coordinates, on
    the evaluation states), with ``f^-1`` refitted to the mean ``f``.

    Restarts that both work differ by a part of their error, which the mean cancels in part; the distance
    guard keeps out a restart on another branch (the reacher's other elbow, the pendulum's mirror), which is
    far from the kept one (docs/gama.md, "Restarts and their mean"). Deterministic: a resumed run recombines the
    same."""
    within, base = run.config.average_restarts_within, candidates[kept]
    z = torch.cat([d[0][i] for d, i in zip(run.x_data, run.eval_idx)])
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
    config, states = run.config, run.x_pooled[0]
    optimizer = torch.optim.Adam(modules["f_inv"].parameters(), lr=config.map_lr, foreach=True)
    rng = np.random.default_rng([run.seed, 2])
    for _ in range(config.inverse_steps):
        zx = states[torch.as_tensor(rng.integers(len(states), size=config.batch_size))]
        _inverse_update(modules["f"], modules["f_inv"], optimizer, zx)
    return Alignment(spec, modules)


def _check_finite(losses: dict[str, Any], step: int, stage: str, checkpoint: Path | None, saved: int | None) -> None:
    """Stop a run whose loss is NaN or infinite (:class:`NonFiniteLossError`) before that step is checkpointed."""
    for name, value in losses.items():
        if name != "truth_error" and isinstance(value, float) and not math.isfinite(value):
            if checkpoint is None:
                kept = "nothing was saved (no run directory)"
            elif saved is None:
                kept = f"no checkpoint had been written to {checkpoint.parent} yet"
            else:
                kept = (
                    f"the last good checkpoint, {checkpoint} (step {saved}), was kept: the same command resumes "
                    "from it but, runs being deterministic, meets the same loss again"
                )
            raise NonFiniteLossError(
                f"the {name} loss is {value} at step {step} ({stage} stage), so training stopped; {kept}. The "
                f"demonstrations were checked finite and within {MAX_ABS_VALUE:g} in magnitude before training, so the "
                "suspects are the settings: change them (e.g. a lower map_lr or discriminator_lr, a grad_penalty, "
                "another seed) in a new output directory"
            )


def _passes(count: int, n: int, every: int) -> bool:
    """Whether going from ``count - n`` to ``count`` passed a multiple of ``every``
    (``count % every == 0`` for n = 1)."""
    return count // every > (count - n) // every


def _align_once(
    task_set, seed, config, restart, out, progress, max_steps, tensorboard, models=None
) -> tuple[Alignment, Run]:
    """One run; with ``models`` (restart 0's fitted ``pi_y,Ti`` and ``P_x``), a fresh run starts after the
    ``models`` stage with them: restarts differ in the maps and discriminators only, and their GAMA losses
    are taken under the same models."""
    run = Run(task_set, seed, config, restart)
    checkpoint = out / "checkpoint.pt" if out is not None else None
    if checkpoint is not None:
        out.mkdir(parents=True, exist_ok=True)
    if checkpoint is not None and checkpoint.exists():
        run.restore(checkpoint)
    elif models is not None:
        run.policies.load_state_dict(models["policies"])
        run.dynamics.load_state_dict(models["dynamics"])
        run.sync_tasks(to_stacked=True)
        run.step = config.model_steps
    log = RunLog(out / "log.csv" if out is not None else None, run.step, tensorboard)
    stop = run.total_steps if max_steps is None else min(run.total_steps, max_steps)
    started, saved = time.perf_counter(), run.step if checkpoint is not None and checkpoint.exists() else None
    name = "GAMA" if config.restarts == 1 else f"GAMA {restart + 1}/{config.restarts}"
    bar = tqdm(total=run.total_steps, initial=run.step, desc=name, disable=not progress, dynamic_ncols=True)
    with bar, contextlib.closing(log):
        while run.step < stop:
            before = run.step
            stage, done, row = run.train_step()
            n = run.step - before  # 1, or N in a batched models step: the checks below fire when a multiple is passed
            stalled = False
            if stage == "align" and (_passes(done, n, config.eval_every) or done == config.align_steps):
                row["gama"] = run.consider_best(done)
                row["truth_error"] = run.truth_error()
                stalled = run.align_stalled(done)
            _check_finite(row, run.step, stage, checkpoint, saved)
            if _passes(run.step, n, config.log_every):
                log.write({"step": run.step, "stage": stage, "seconds": round(time.perf_counter() - started, 2), **row})
            if stalled:  # align_patience: the rest of the align stage is skipped
                run.step += config.align_steps - done
            if checkpoint is not None and (
                stalled or _passes(run.step, n, config.checkpoint_every) or run.step >= stop
            ):
                atomic_write(checkpoint, lambda p: torch.save(run.state(), p))
                saved = run.step
            bar.set_description(f"{name} [{stage}]")
            bar.set_postfix({k: f"{v:.4g}" for k, v in row.items() if isinstance(v, float)}, refresh=False)
            bar.update(run.step - before)
    run.sync_tasks()
    complete = run.step >= run.total_steps
    alignment = run.alignment(complete)
    if out is not None and complete:
        alignment.save(out)
    return alignment, run
