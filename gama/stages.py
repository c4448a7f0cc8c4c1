"""One GAMA run's state and updates (:class:`Run`): its data, networks, optimisers, random generators and best
alignment so far, the fake and real tuples of Algorithm 1, and one update of each of the four stages (``models``,
``pretrain``, ``align``, ``inverse``) with the GAMA loss that selects the alignment kept.

:func:`gama.run.align` drives a Run step by step (with its restarts, :mod:`gama.restarts`); :mod:`gama.checkpoint`
saves and restores one; the diagnostics in ``benchmarks/`` read one. ``P_x``, the fitted self-domain dynamics
(:class:`Dynamics`), is defined here, being part of no saved alignment.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gama.alignment import ALIGNMENT_FORMAT, Alignment, alignment_modules
from gama.batched import StackedMLP, TaskBatches, models_step
from gama.checkpoint import checkpoint_state, restore_checkpoint
from gama.config import GamaConfig
from gama.networks import Affine, BCPolicy, mlp
from gama.task_data import data_fingerprint, domain_layout, task_transitions
from gama.training import cosine_rate, inverse_update, window, window_starts

__all__ = ["Run", "Dynamics"]


class Dynamics(nn.Module):
    """``P_x(s, a) = s + net(s, a)`` in normalised coordinates (a residual model of the self dynamics)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(obs_dim + act_dim, obs_dim, hidden)

    def forward(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return z + self.net(torch.cat([z, u], dim=1))


def _copy_state(module: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


class Run:
    """All state of one GAMA run: data, networks, optimisers, random generators, the best alignment so far.

    :func:`gama.run.align` drives it; diagnostics (``benchmarks/``) read it. In normalised coordinates:
    ``x_data[i]`` and ``y_data[i]`` are task ``i``'s self and expert transitions ``(s, a, s')``, ``x_pooled`` the
    self ones of all tasks; ``maps`` holds ``f``, ``g``, ``f^-1`` and the normalisations, ``averaged`` their moving
    average; ``policies[i]`` is ``pi_y,Ti``, ``dynamics`` ``P_x``; ``eval_idx[i]`` the fixed evaluation starts of
    the GAMA loss; :meth:`fake` makes the fake tuples of Algorithm 1. ``step`` counts updates over all stages.
    """

    def __init__(self, task_set, seed: int, config: GamaConfig, restart: int = 0, device: Any = None):
        self.seed, self.config, self.restart = int(seed), config, int(restart)
        self.device = torch.device("cpu" if device is None else device)  # gama.devices: built here, then moved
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
                task_transitions(task_set.alignment[t][0], f"alignment task {t!r} (self)"),
                task_transitions(task_set.alignment[t][1], f"alignment task {t!r} (expert)"),
            )
            for t in self.tasks
        }
        x_all = [np.concatenate([raw[t][0][k] for t in self.tasks]) for k in range(3)]
        y_all = [np.concatenate([raw[t][1][k] for t in self.tasks]) for k in range(3)]
        x = domain_layout(pair.self_domain, x_all[0].shape[1], x_all[1].shape[1])
        y = domain_layout(pair.expert_domain, y_all[0].shape[1], y_all[1].shape[1])
        if len(x["goal_dims"]) != len(y["goal_dims"]):
            raise ValueError(f"pair {pair.name!r}: self and expert goals differ in size, so goals cannot be copied")
        self.pair, self.truth = pair, pair.ground_truth
        self.fingerprint = {
            "pair": pair.name,
            "seed": self.seed,
            "restart": self.restart,
            "config": config.trained_dict(),
            "data": data_fingerprint([a for t in self.tasks for side in raw[t] for a in side]),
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

        self.x_data = [self._moved(normalised(raw[t][0], norms["x_obs"], norms["x_act"])) for t in self.tasks]
        self.y_data = [self._moved(normalised(raw[t][1], norms["y_obs"], norms["y_act"])) for t in self.tasks]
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
        for module in (self.maps, self.policies, self.dynamics, self.discriminators):
            module.to(self.device)
        # with batched_models, the models stage trains the policies as one stacked network (gama.batched); the
        # per-task modules keep the saved format and are synchronised with it (sync_tasks)
        self.stacked = StackedMLP([p.net for p in self.policies]).to(self.device) if config.batched_models else None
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

    def _moved(self, tensors: Sequence[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        return tuple(t.to(self.device) for t in tensors)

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
        return {"inverse": inverse_update(self.maps["f"], self.maps["f_inv"], self.optimizers["inverse"], zx)}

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
            device=str(self.device),
            gama_loss=self.best["loss"] if self.best["f"] is not None else None,
        )
        modules = alignment_modules(spec)
        modules.load_state_dict(self.averaged.state_dict())
        if self.best["f"] is not None:
            modules["f"].load_state_dict(self.best["f"])
            modules["g"].load_state_dict(self.best["g"])
        return Alignment(spec, modules)

    # ------------------------------------------------------------------ checkpoints (gama.checkpoint)

    def state(self) -> dict[str, Any]:
        """Everything :meth:`restore` needs, with its SHA-256 (:func:`gama.checkpoint.checkpoint_state`)."""
        return checkpoint_state(self)

    def restore(self, path: Path) -> None:
        """Resume from the checkpoint ``path``, refusing one that is damaged, altered, of another run, or re-signed
        with a step outside the run (:func:`gama.checkpoint.restore_checkpoint`)."""
        restore_checkpoint(self, path)
