"""GAMA on finite deterministic MDPs: soft maps trained on the paper's two objectives, read off exactly.

On a finite MDP pair the paper's alignment problem is small enough to hold the learned maps against the
exact set Γ of reductions that :mod:`alignability` computes. The maps are soft (softmax-parameterised):

- ``F[s_x, s_y]``, row-stochastic |S_x| x |S_y|: the state map ``f: S_x -> S_y``;
- ``G[a_y, a_x]``, row-stochastic |A_y| x |A_x|: the action map ``g: A_y -> A_x``.

They compose the self policy ``pi_x = g . pi_y . f``, ``pi_x = F Pi_y G`` as matrices, and are trained on
the two objectives of section "Learning MDP Reductions", summed over N alignment tasks (pairs with shared
dynamics and different rewards):

1. optimality of ``pi_x``, by behavioural cloning of the self-domain optimal policy
   ``KL(pi*_x(.|s) || pi_x(.|s))`` weighted by its state occupancy (the first term of eq. (6));
2. ``sigma_xy = sigma_yy``, the state-action-next distributions of the co-domain process (Definition 4)
   and of the expert.

:func:`align_exact` takes both from exact occupancies made differentiable in torch (the discriminator at
its optimum: the Jensen-Shannon divergence). :func:`align_sampled` follows Algorithm 1 on sampled
demonstrations: a tabular BC expert policy and dynamics model, one tabular discriminator per task. The
maps are read off by argmax into an ``alignability`` :class:`~alignability.Reduction`, which
:func:`~alignability.check_reduction` checks exactly. The chain quantities both modes differentiate through
(occupancy, Cesàro limit, ``sigma``) are :mod:`gama.finite_chains`. Both objectives see the maps only on the
states reached from each task's start (:mod:`alignability.occupancy_support`), so a state no optimal policy
reaches is left to the logits' drift.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import torch

from alignability import FiniteMDP, Reduction, check_reduction, covering_policy, occupancy_measure, triple_distribution
from alignability.reductions import ReductionCheck
from gama.finite_chains import DTYPE, composite_policy, dynamics_tensor, state_distribution, triple

__all__ = [
    "SIGMAS",
    "FiniteConfig",
    "FiniteAlignment",
    "Demonstrations",
    "ExactTargets",
    "exact_targets",
    "exact_objective",
    "align_exact",
    "align_exact_prefixes",
    "sample_demonstrations",
    "align_sampled",
    "align_sampled_prefixes",
]

#: Which long-run distribution objective 2 matches: the paper's Cesàro limit, or the normalised
#: discounted occupancy from the initial distribution (what demonstrations started at ``eta`` sample).
SIGMAS = ("cesaro", "discounted")


@dataclass(frozen=True)
class FiniteConfig:
    """Training settings. ``restarts`` random initialisations run as one batch; the lowest-loss one is kept
    (as the paper keeps its lowest-loss seed). ``lam`` weighs objective 2 against objective 1."""

    steps: int = 300
    lr: float = 0.1
    restarts: int = 8
    lam: float = 1.0
    init_scale: float = 0.5
    sigma: str = "discounted"

    def __post_init__(self) -> None:
        if self.sigma not in SIGMAS:
            raise ValueError(f"sigma: {self.sigma!r} is not one of {', '.join(SIGMAS)}")
        for name in ("steps", "restarts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: {getattr(self, name)} must be >= 1")
        for name in ("lr", "lam"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: {getattr(self, name)} must be > 0")


@dataclass(frozen=True)
class FiniteAlignment:
    """The kept restart's soft maps ``f`` (|S_x| x |S_y|) and ``g`` (|A_y| x |A_x|), its final loss, and
    the argmax read-off: ``phi(s_x) = argmax f[s_x]``; ``psi`` inverts ``g_hat(a_y) = argmax g[a_y]`` on
    its image (so ``psi . g_hat = id`` where ``g_hat`` is injective, as Theorem 2's construction) and is
    ``argmax g[:, a_x]`` (the expert action most likely to produce ``a_x``) elsewhere."""

    f: np.ndarray
    g: np.ndarray
    loss: float
    losses: np.ndarray

    @property
    def reduction(self) -> Reduction:
        g_hat = self.g.argmax(1)
        image = self.g + (g_hat[:, None] == np.arange(self.g.shape[1]))  # preimages under g_hat first
        return Reduction(tuple(int(s) for s in self.f.argmax(1)), tuple(int(a) for a in image.argmax(0)))

    def check(self, pairs: Sequence[tuple[FiniteMDP, FiniteMDP]]) -> list[ReductionCheck]:
        """:func:`~alignability.check_reduction` of the read-off on every pair (exact, with violations)."""
        return [check_reduction(mx, my, *self.reduction) for mx, my in pairs]


# -- the objectives' floats and divergence ------------------------------------------------------------
def _floats(values) -> torch.Tensor:
    return torch.tensor(np.array(values, dtype=float), dtype=DTYPE)


def _js(p: torch.Tensor, q: torch.Tensor, dims: int) -> torch.Tensor:
    """Jensen-Shannon divergence over the last ``dims`` axes: what GAN training minimises at the optimal
    discriminator (Goodfellow et al. 2014), zero iff ``p = q``."""
    m = (p + q) / 2
    axes = tuple(range(-dims, 0))

    def kl(a):
        return torch.where(a > 0, a * (torch.log(a.clamp_min(1e-300)) - torch.log(m.clamp_min(1e-300))), 0.0).sum(axes)

    return (kl(p) + kl(q)) / 2


# -- the two modes ------------------------------------------------------------------------------------
def _check_tasks(tasks: Sequence[tuple[FiniteMDP, FiniteMDP]]) -> tuple[FiniteMDP, FiniteMDP]:
    if len(tasks) == 0:
        raise ValueError("tasks: is empty; give at least one (M_x, M_y) alignment task")
    mx0, my0 = tasks[0]
    for i, (mx, my) in enumerate(tasks):
        if mx.transitions != mx0.transitions or my.transitions != my0.transitions:
            raise ValueError(f"tasks[{i}]: its dynamics differ from tasks[0]; alignment tasks share both domains")
        if mx.gamma != mx0.gamma or my.gamma != my0.gamma:
            raise ValueError(f"tasks[{i}]: its discount differs from tasks[0]; give every task the same gamma")
    return mx0, my0


def _prefix_mask(counts: Sequence[int], n_tasks: int) -> torch.Tensor:
    """``mask[p, 0, i] = [i < counts[p]]``: problem ``p`` trains on the first ``counts[p]`` tasks."""
    if len(counts) == 0 or not all(1 <= n <= n_tasks for n in counts):
        raise ValueError(f"counts: {list(counts)} must be a non-empty list of task counts in 1..{n_tasks}")
    return (torch.arange(n_tasks) < torch.tensor(list(counts))[:, None]).to(DTYPE)[:, None, :]


def _maps(shapes, config: FiniteConfig, seed: int, problems: int) -> list[torch.nn.Parameter]:
    """Logits for ``problems`` x ``config.restarts`` independent fits; every problem starts from the same
    ``restarts`` draws of ``seed`` (so batching problems leaves each one's result unchanged: Adam is per
    coordinate and the losses are summed over independent problems)."""
    gen = torch.Generator().manual_seed(seed)
    draws = [config.init_scale * torch.randn(config.restarts, *s, generator=gen, dtype=DTYPE) for s in shapes]
    return [torch.nn.Parameter(d.expand(problems, *d.shape).clone()) for d in draws]


def _finish(theta_f, theta_g, final: torch.Tensor, history: list[torch.Tensor]) -> list[FiniteAlignment]:
    """Per problem (first axis), the restart with the lowest final loss."""
    history_ = torch.stack(history)
    out = []
    with torch.no_grad():
        for p, best in enumerate(torch.argmin(final, -1).tolist()):
            f = torch.softmax(theta_f[p, best], -1).numpy()
            g = torch.softmax(theta_g[p, best], -1).numpy()
            out.append(FiniteAlignment(f, g, float(final[p, best]), history_[:, p, best].numpy()))
    return out


@dataclass(frozen=True)
class ExactTargets:
    """What mode 1 matches for N tasks, from exact :mod:`alignability` quantities (as floats): the covering
    optimal policies ``pi_x`` (N x S_x x A_x) and ``pi_y``, the state occupancy ``d_x`` of ``pi_x``
    (normalised), the initial distributions ``eta_x`` and ``sigma_yy`` (N x S_y x A_y x S_y)."""

    pi_x: torch.Tensor
    pi_y: torch.Tensor
    d_x: torch.Tensor
    eta_x: torch.Tensor
    sigma_yy: torch.Tensor
    successors: torch.Tensor
    gamma: float
    sigma: str


def exact_targets(tasks: Sequence[tuple[FiniteMDP, FiniteMDP]], sigma: str = "discounted") -> ExactTargets:
    """The targets of :func:`exact_objective`; ``sigma`` as :data:`SIGMAS` (Cesàro: Definition 4)."""
    if sigma not in SIGMAS:
        raise ValueError(f"sigma: {sigma!r} is not one of {', '.join(SIGMAS)}")
    mx0, my0 = _check_tasks(tasks)
    target = torch.zeros(len(tasks), my0.n_states, my0.n_actions, my0.n_states, dtype=DTYPE)
    for i, (_, my) in enumerate(tasks):
        pi = covering_policy(my)
        if sigma == "cesaro":
            triples = triple_distribution(my, pi)
        else:
            q = occupancy_measure(my, pi)
            triples = {
                (s, a, my.transitions[s][a]): p * (1 - my.gamma) for s, row in enumerate(q) for a, p in enumerate(row)
            }
        for key, p in triples.items():
            target[(i, *key)] = float(p)
    return ExactTargets(
        pi_x=_floats([covering_policy(mx) for mx, _ in tasks]),
        pi_y=_floats([covering_policy(my) for _, my in tasks]),
        d_x=_floats(
            [[sum(row) * (1 - mx.gamma) for row in occupancy_measure(mx, covering_policy(mx))] for mx, _ in tasks]
        ),
        eta_x=_floats([mx.initial for mx, _ in tasks]),
        sigma_yy=target,
        successors=dynamics_tensor(mx0),
        gamma=float(mx0.gamma),
        sigma=sigma,
    )


def exact_objective(targets: ExactTargets, f: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per task, objective 1 ``E_{s ~ pi*_x} KL(pi*_x(.|s) || pi_x(.|s))`` and objective 2
    ``JS(sigma_xy, sigma_yy)`` for soft maps ``f`` (... x S_x x S_y) and ``g`` (... x A_y x A_x); both zero
    at a reduction's maps (Theorem 2, =>) and shaped (..., N)."""
    t = targets
    f, g = f.unsqueeze(-3), g.unsqueeze(-3)  # one map for every task
    policy = composite_policy(f, t.pi_y, g)
    kl = torch.where(t.pi_x > 0, t.pi_x * (torch.log(t.pi_x.clamp_min(1e-300)) - torch.log(policy)), 0.0)
    bc = (t.d_x * kl.sum(-1)).sum(-1)
    mu = state_distribution(t.successors, policy, t.eta_x, t.gamma, t.sigma)
    return bc, _js(triple(mu, f, t.pi_y, g, t.successors), t.sigma_yy, 3)


def align_exact(
    tasks: Sequence[tuple[FiniteMDP, FiniteMDP]], config: FiniteConfig | None = None, seed: int = 0
) -> FiniteAlignment:
    """Learn ``(f, g)`` for N tasks from exact occupancies (mode 1): minimise
    ``sum_i BC_i + lam * JS_i`` of :func:`exact_objective`, where ``sigma_xy`` is taken under the
    occupancy of ``pi_x`` itself (``config.sigma``: Cesàro, as Definition 4, or discounted)."""
    return align_exact_prefixes(tasks, [len(tasks)], config, seed)[0]


def align_exact_prefixes(
    tasks: Sequence[tuple[FiniteMDP, FiniteMDP]],
    counts: Sequence[int],
    config: FiniteConfig | None = None,
    seed: int = 0,
) -> list[FiniteAlignment]:
    """:func:`align_exact` on ``tasks[:n]`` for each ``n`` in ``counts``, trained as one batch (the same
    result as separate calls, at the cost of about one)."""
    config = config or FiniteConfig()
    targets = exact_targets(tasks, config.sigma)
    mask = _prefix_mask(counts, len(tasks))
    mx0, my0 = tasks[0]
    shapes = [(mx0.n_states, my0.n_states), (my0.n_actions, mx0.n_actions)]
    theta_f, theta_g = _maps(shapes, config, seed, len(counts))
    opt = torch.optim.Adam([theta_f, theta_g], lr=config.lr)

    def loss() -> torch.Tensor:
        bc, js = exact_objective(targets, torch.softmax(theta_f, -1), torch.softmax(theta_g, -1))
        return ((bc + config.lam * js) * mask).sum(-1)

    history = []
    for _ in range(config.steps):
        value = loss()
        history.append(value.detach())
        opt.zero_grad()
        value.sum().backward()
        opt.step()
    with torch.no_grad():
        final = loss()
    return _finish(theta_f, theta_g, final, history)


@dataclass(frozen=True)
class Demonstrations:
    """Sampled ``(s, a, s')`` transitions of one domain for one task, as an int array of shape (K, 3)."""

    transitions: np.ndarray

    def counts(self, n_states: int, n_actions: int) -> np.ndarray:
        """Empirical triple counts, S x A x S."""
        out = np.zeros((n_states, n_actions, n_states))
        np.add.at(out, tuple(self.transitions.T), 1.0)
        return out


def sample_demonstrations(
    m: FiniteMDP, policy: Sequence[Sequence[Fraction]], episodes: int, horizon: int, rng: np.random.Generator
) -> Demonstrations:
    """``episodes`` rollouts of ``horizon`` steps of ``policy`` from ``m.initial``."""
    if episodes < 1 or horizon < 1:
        raise ValueError(f"episodes, horizon: {episodes}, {horizon} must both be >= 1")
    pi = np.array(policy, dtype=float)
    s = rng.choice(m.n_states, size=episodes, p=np.array(m.initial, dtype=float))
    rows = []
    for _ in range(horizon):
        a = (rng.random(episodes)[:, None] > np.cumsum(pi[s], 1)).sum(1).clip(max=m.n_actions - 1)
        nxt = m.next_state[s, a]
        rows.append(np.stack([s, a, nxt], 1))
        s = nxt
    return Demonstrations(np.concatenate(rows))


def align_sampled(
    demos: Sequence[tuple[Demonstrations, Demonstrations]],
    sizes: tuple[int, int, int, int],
    config: FiniteConfig | None = None,
    seed: int = 0,
) -> FiniteAlignment:
    """Learn ``(f, g)`` from sampled demonstrations (mode 2, Algorithm 1), ``demos[i] = (D_x^i, D_y^i)``.

    ``sizes = (|S_x|, |A_x|, |S_y|, |A_y|)``. Fitted by counting, as the tabular case allows: ``pi_y^i``
    by BC on ``D_y^i`` (uniform where a state was never seen) and one dynamics model ``P_x`` from every
    task's ``D_x`` (uniform over next states for unseen pairs). Each step updates one tabular
    discriminator per task (real: ``D_y^i``'s triples; fake: ``(f(s_x), a_y, f(P_x(s_x, g(a_y))))`` for
    ``s_x`` from ``D_x^i``) and then the maps on ``BC + lam * (-log D(fake))``, 1:1. The buffers are used
    whole (full batch) and the fake tuples' distribution given ``s_x`` is taken exactly, not sampled.
    """
    if len(demos) == 0:
        raise ValueError("demos: is empty; give one (D_x, D_y) pair per alignment task")
    return align_sampled_prefixes(demos, [len(demos)], sizes, config, seed)[0]


def align_sampled_prefixes(
    demos: Sequence[tuple[Demonstrations, Demonstrations]],
    counts: Sequence[int],
    sizes: tuple[int, int, int, int],
    config: FiniteConfig | None = None,
    seed: int = 0,
) -> list[FiniteAlignment]:
    """:func:`align_sampled` on ``demos[:n]`` for each ``n`` in ``counts``, trained as one batch (each
    prefix with its own dynamics model, from its own tasks' ``D_x``)."""
    config = config or FiniteConfig()
    mask = _prefix_mask(counts, len(demos))
    nx_, ax, ny, ay = sizes
    cx = np.stack([dx.counts(nx_, ax) for dx, _ in demos])
    cy = np.stack([dy.counts(ny, ay) for _, dy in demos])
    seen = np.stack([cx[:n].sum(0) for n in counts])  # one x dynamics for all of a prefix's tasks
    model = np.where(seen.sum(-1, keepdims=True) > 0, seen / np.maximum(seen.sum(-1, keepdims=True), 1), 1 / nx_)
    sy = cy.sum(-1)
    pi_y = np.where(sy.sum(-1, keepdims=True) > 0, sy / np.maximum(sy.sum(-1, keepdims=True), 1), 1 / ay)
    px = cx.sum(-1)
    px /= px.sum((-1, -2), keepdims=True)  # empirical (s_x, a_x) of D_x^i
    real = torch.tensor(cy / cy.sum((-1, -2, -3), keepdims=True), dtype=DTYPE)
    model, pi_y, px = (torch.tensor(v, dtype=DTYPE) for v in (model, pi_y, px))
    model = model[:, None, None]  # (prefix, restart, task, S_x, A_x, S_x)
    state_x = px.sum(-1)
    shapes = [(nx_, ny), (ay, ax), (len(demos), ny, ay, ny)]
    theta_f, theta_g, disc = _maps(shapes, config, seed, len(counts))
    opt = torch.optim.Adam([theta_f, theta_g], lr=config.lr)
    opt_d = torch.optim.Adam([disc], lr=config.lr)
    logsig = torch.nn.functional.logsigmoid

    def fake_and_bc() -> tuple[torch.Tensor, torch.Tensor]:
        f = torch.softmax(theta_f, -1)[..., None, :, :]
        g = torch.softmax(theta_g, -1)[..., None, :, :]
        bc = -(px * torch.log(composite_policy(f, pi_y, g))).sum((-1, -2))
        return triple(state_x, f, pi_y, g, model), bc

    history = []
    for _ in range(config.steps):
        fake, bc = fake_and_bc()
        d_loss = -(real * logsig(disc)).sum((-1, -2, -3)) - (fake.detach() * logsig(-disc)).sum((-1, -2, -3))
        opt_d.zero_grad()
        (d_loss * mask).sum().backward()
        opt_d.step()
        value = ((bc - config.lam * (fake * logsig(disc.detach())).sum((-1, -2, -3))) * mask).sum(-1)
        history.append(value.detach())
        opt.zero_grad()
        value.sum().backward()
        opt.step()
    with torch.no_grad():
        fake, bc = fake_and_bc()
        final = ((bc + config.lam * _js(fake, real, 3)) * mask).sum(-1)  # kept by the objective, not the game's
    return _finish(theta_f, theta_g, final, history)
