"""State-only adversarial imitation on SB3 SAC: the paper's TPIL (Stadie et al. 2017) and SAIL (Liu et al. 2020)
baselines, both one :class:`AdversarialImitation` (docs/dail-baselines.md, decisions 12-19), its settings
:class:`gama.dail.rl.AdversarialSettings`.

A discriminator (torch) separates expert-demonstration states from the agent's; the agent's reward for the step
into state ``s`` is the discriminator's logit ``log D(s) - log(1 - D(s))`` clipped to
``[-reward_clip, reward_clip]`` (``D`` the probability that ``s`` is an expert state). The env's own reward is
discarded: :class:`RelabelledReplayBuffer` recomputes every sampled batch's rewards from the *current*
discriminator when SAC samples it (as Kostrikov et al.'s DAC), so no stale reward trains the critic. Every
``update_every`` environment steps from SAC's ``learning_starts`` on (after that step's transition is stored,
before its gradient step), the discriminator takes ``updates`` Adam steps, each on ``batch_size`` expert states,
``batch_size`` of the agent's states drawn from the last ``recent`` replay entries and, if there are any,
``batch_size`` expert-domain non-expert states.

* **TPIL** (:func:`tpil`): a feature extractor F shared by both domains (observations zero-padded at the end to the
  wider domain's width), a classifier on F (expert demonstrations against the agent's states and expert-domain
  failure data: uniform-random-action episodes, :func:`failure_states`) whose logit is the reward, and a domain
  classifier on F trained through a gradient-reversal layer (weight ``domain_weight``), so that F confuses the
  domains. Each of the three networks has the appendix's three hidden layers of 128 ReLU units.
* **SAIL** (:func:`sail`), distilled as the paper does to state-occupancy matching: the classifier alone, on a
  feature both domains expose with no learned map, each domain's ``task_dims`` (the reacher's fingertip and goal
  (x, y); on a third-person expert the viewed coordinates, since SAIL has no map).

Inputs are z-scored per entry by the expert-domain data (demonstrations and failure data), the same scaling for
both domains. Everything is seeded (the networks' initialisation from the seed, without touching torch's global
generator; the batches from a numpy generator of the seed), and the parameters, Adam's state and that generator go
into :func:`gama.dail.rl.train_sac`'s checkpoint (:meth:`AdversarialImitation.state_dict`), so a killed run
resumes bit-identically.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from gama.baselines.common import Standardizer
from gama.dail.rl import AdversarialSettings
from gama.domains import Domain
from gama.rollouts import UniformPolicy, rollout
from gama.rundir import load_optimiser

__all__ = [
    "AdversarialSettings",
    "AdversarialImitation",
    "RelabelledReplayBuffer",
    "Discriminator",
    "tpil",
    "sail",
    "failure_states",
    "pad",
]


def _mlp(width: int, hidden: Sequence[int], out: int | None) -> torch.nn.Sequential:
    """Linear + ReLU per hidden layer, then a linear output of ``out`` units (None: end at the last hidden layer)."""
    nn = torch.nn
    layers, sizes = [], [width, *hidden]
    for a, b in zip(sizes, sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    if out is not None:
        layers.append(nn.Linear(sizes[-1], out))
    return nn.Sequential(*layers)


class _ReverseGradient(torch.autograd.Function):
    """The identity forward; the gradient times ``-weight`` backward (Ganin and Lempitsky's reversal layer)."""

    @staticmethod
    def forward(ctx: Any, value: torch.Tensor, weight: float) -> torch.Tensor:
        ctx.weight = weight
        return value.view_as(value)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        return -ctx.weight * grad, None


class Discriminator(torch.nn.Module):
    """``features`` (an MLP ending at its last hidden layer, or the identity), ``classifier`` (on the features, one
    logit: expert state or not) and ``domain`` (on the features, one logit: expert domain or not; None without a
    domain classifier)."""

    def __init__(self, width: int, hidden: Sequence[int], feature_extractor: bool, domain_classifier: bool):
        super().__init__()
        self.features = _mlp(width, hidden, None) if feature_extractor else torch.nn.Identity()
        inner = hidden[-1] if feature_extractor else width
        self.classifier = _mlp(inner, hidden, 1)
        self.domain = _mlp(inner, hidden, 1) if domain_classifier else None

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """The classifier's logits (n,)."""
        return self.classifier(self.features(inputs)).squeeze(-1)


class RelabelledReplayBuffer(ReplayBuffer):
    """SB3's replay buffer whose sampled rewards are ``reward_fn(next_observations)``, computed at sampling time
    (the stored env rewards are never returned); ``reward_fn`` is attached by the hook's callback and is not
    pickled with the buffer (the checkpoint holds the discriminator itself)."""

    reward_fn: Callable[[np.ndarray], np.ndarray] | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "reward_fn"}

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        if self.reward_fn is None:
            raise RuntimeError(
                "RelabelledReplayBuffer: no reward_fn attached; train through an AdversarialImitation "
                "hook (gama.dail.rl.train_sac(..., hook=...))"
            )
        rewards = self.reward_fn(samples.next_observations.cpu().numpy()).reshape(-1, 1)
        return samples._replace(rewards=self.to_torch(rewards))


class AdversarialImitation:
    """The discriminator, its training and the reward, as a :func:`gama.dail.rl.train_sac` hook.

    Args:
        agent_features: self observations (n, obs dim) -> the discriminator's input (n, width).
        expert: expert-domain demonstration states, already in that input (n, width).
        settings: the discriminator's settings.
        seed: initialisation and batches.
        negatives: expert-domain non-expert states in the same input (TPIL's failure data), or None.
        domain_confusion: train a domain classifier through gradient reversal (TPIL).
        kind: the method's name, recorded with the settings in the checkpoint's identity.
    """

    replay_buffer_class = RelabelledReplayBuffer  # SAC's, so that its rewards are relabelled

    def __init__(
        self,
        agent_features: Callable[[np.ndarray], np.ndarray],
        expert: np.ndarray,
        settings: AdversarialSettings,
        seed: int,
        *,
        negatives: np.ndarray | None = None,
        domain_confusion: bool = False,
        kind: str = "",
    ) -> None:
        expert = np.asarray(expert, dtype=np.float64)
        if expert.ndim != 2 or len(expert) == 0:
            raise ValueError(f"expert must be a non-empty (n, width) array of states, got shape {expert.shape}")
        if negatives is not None and (np.ndim(negatives) != 2 or np.shape(negatives)[1] != expert.shape[1]):
            raise ValueError(f"negatives must be (n, {expert.shape[1]}) like expert, got shape {np.shape(negatives)}")
        self.agent_features, self.settings, self.kind = agent_features, settings, kind
        self.scale = Standardizer.fit(expert if negatives is None else np.concatenate([expert, negatives]))
        self.expert = self.scale(expert).astype(np.float32)
        self.negatives = None if negatives is None else self.scale(np.asarray(negatives)).astype(np.float32)
        self.domain_confusion = domain_confusion
        with torch.random.fork_rng(devices=[]):  # seeded, and SAC's global torch generator is left alone
            torch.manual_seed(int(seed))
            self.network = Discriminator(expert.shape[1], settings.hidden, domain_confusion, domain_confusion)
        self.optimiser = torch.optim.Adam(self.network.parameters(), lr=settings.learning_rate)
        self.rng = np.random.default_rng([int(seed), 3])

    def inputs(self, observations: np.ndarray) -> np.ndarray:
        """Self observations (n, obs dim) as the discriminator's scaled input (n, width), float32."""
        features = np.asarray(self.agent_features(np.asarray(observations)), dtype=np.float64)
        return self.scale(features).astype(np.float32)

    def logits(self, inputs: np.ndarray) -> np.ndarray:
        """The classifier's logits ``log D - log(1 - D)`` of scaled inputs (n, width)."""
        with torch.no_grad():
            return self.network(torch.as_tensor(inputs)).numpy()

    def reward(self, next_observations: np.ndarray) -> np.ndarray:
        """The reward of the steps into ``next_observations`` (n, obs dim): the clipped logit, (n,) float32."""
        clip = self.settings.reward_clip
        return np.clip(self.logits(self.inputs(next_observations)), -clip, clip).astype(np.float32)

    def losses(self, expert: np.ndarray, agent: np.ndarray, negatives: np.ndarray | None = None) -> dict[str, Any]:
        """The training losses on scaled batches (torch scalars): ``classifier``, the mean binary cross-entropy
        of the expert states (label 1) plus that of the non-expert ones (the agent's and ``negatives``, label 0);
        with domain confusion also ``domain``, that of the expert-domain states (expert and ``negatives``, label
        1) plus the agent's (label 0), through the reversal layer."""
        net = self.network
        batches = [torch.as_tensor(b) for b in (expert, agent, *(() if negatives is None else (negatives,)))]
        features = [net.features(b) for b in batches]
        logit = [net.classifier(f).squeeze(-1) for f in features]
        non_expert = torch.cat(logit[1:])
        out = {
            "classifier": F.binary_cross_entropy_with_logits(logit[0], torch.ones_like(logit[0]))
            + F.binary_cross_entropy_with_logits(non_expert, torch.zeros_like(non_expert))
        }
        if self.domain_confusion:
            weight = self.settings.domain_weight
            domain = [net.domain(_ReverseGradient.apply(f, weight)).squeeze(-1) for f in features]
            theirs = torch.cat([domain[0], *domain[2:]])
            out["domain"] = F.binary_cross_entropy_with_logits(
                theirs, torch.ones_like(theirs)
            ) + F.binary_cross_entropy_with_logits(domain[1], torch.zeros_like(domain[1]))
        return out

    def domain_accuracy(self, expert_domain: np.ndarray, self_domain: np.ndarray) -> float:
        """The domain classifier's balanced accuracy on scaled expert-domain and self-domain inputs."""
        with torch.no_grad():
            net = self.network
            hits = [
                (net.domain(net.features(torch.as_tensor(b))).squeeze(-1) > 0).numpy() == label
                for b, label in ((expert_domain, True), (self_domain, False))
            ]
        return float(np.mean([h.mean() for h in hits]))

    def _draw(self, pool: np.ndarray) -> np.ndarray:
        return pool[self.rng.integers(len(pool), size=self.settings.batch_size)]

    def update(self, agent: np.ndarray) -> None:
        """``settings.updates`` Adam steps on batches drawn from the expert states, ``agent`` (scaled inputs of
        the agent's recent states) and the negatives."""
        for _ in range(self.settings.updates):
            e, a = self._draw(self.expert), self._draw(agent)
            n = None if self.negatives is None else self._draw(self.negatives)
            loss = sum(self.losses(e, a, n).values())
            self.optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()

    def update_from(self, buffer: ReplayBuffer) -> None:
        """:meth:`update` on the agent's last ``recent`` states of ``buffer`` (the states its steps led to)."""
        end = buffer.buffer_size if buffer.full else buffer.pos
        recent = buffer.next_observations[max(0, end - self.settings.recent) : end, 0]
        self.update(self.inputs(recent))

    def identity(self) -> dict[str, Any]:
        """What a checkpoint must share with this run: the method and the settings."""
        return {"kind": self.kind, "settings": dataclasses.asdict(self.settings)}

    def state_dict(self) -> dict[str, Any]:
        """The parameters, Adam's state and the batch generator's state (copies)."""
        return copy.deepcopy(
            {
                "network": self.network.state_dict(),
                "optimiser": self.optimiser.state_dict(),
                "rng": self.rng.bit_generator.state,
            }
        )

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`'s copy; Adam's state is refused (``ValueError``) unless it fits the network's
        parameters and is finite (``train_sac`` reports it as a ``CheckpointError`` naming the checkpoint)."""
        self.network.load_state_dict(state["network"])
        load_optimiser(self.optimiser, state["optimiser"])
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])

    def callback(self) -> BaseCallback:
        """The SB3 callback: attaches :meth:`reward` to the replay buffer, updates on the schedule."""
        return _Schedule(self)


class _Schedule(BaseCallback):
    """Relabels through the hook from the start of training; updates it after the transition of every
    ``update_every``-th step from ``learning_starts`` is stored, before that step's gradient step."""

    def __init__(self, hook: AdversarialImitation):
        super().__init__()
        self.hook = hook

    def _on_training_start(self) -> None:
        self.model.replay_buffer.reward_fn = self.hook.reward

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        since = self.model.num_timesteps - self.model.learning_starts
        if since >= 0 and since % self.hook.settings.update_every == 0:
            self.hook.update_from(self.model.replay_buffer)


def pad(observations: np.ndarray, width: int) -> np.ndarray:
    """Observations (..., d) zero-padded at the end to (..., width), d <= width (TPIL's shared input)."""
    observations = np.asarray(observations, dtype=np.float64)
    extra = width - observations.shape[-1]
    if extra < 0:
        raise ValueError(f"cannot pad observations of width {observations.shape[-1]} to {width}")
    return np.concatenate([observations, np.zeros((*observations.shape[:-1], extra))], axis=-1)


def failure_states(domain: Domain, tasks: Sequence[str], episodes: int, rng: np.random.Generator) -> np.ndarray:
    """TPIL's non-expert data: ``episodes`` uniform-random-action episodes of ``domain`` on each of ``tasks``, reset
    seeds and actions from ``rng``; every state after the first, stacked (n, obs dim)."""
    states = []
    for task in tasks:
        env = domain.make(task)
        policy = UniformPolicy(env.action_space)
        for seed in rng.integers(2**31, size=episodes):
            states.append(rollout(env, policy, int(seed))["observations"][1:])
        env.close()
    return np.concatenate(states)


def _states(demonstrations: Sequence[np.ndarray]) -> np.ndarray:
    """Every state after the first of each demonstration (the states steps lead to, as the reward's)."""
    return np.concatenate([np.asarray(d)[1:] for d in demonstrations])


def tpil(
    self_domain: Domain,
    expert_domain: Domain,
    demonstrations: Sequence[np.ndarray],
    tasks: Sequence[str],
    settings: AdversarialSettings,
    seed: int,
) -> AdversarialImitation:
    """TPIL's discriminator: ``demonstrations`` (expert-domain observation arrays (T + 1, d_y)) against the agent
    and ``settings.failure_episodes`` uniform-random expert-domain episodes per target task of ``tasks`` (generator
    ``[seed, 2]``), both domains' observations zero-padded to the wider width, with domain confusion."""
    env = self_domain.make(tasks[0])
    width = max(env.observation_space.shape[0], np.shape(demonstrations[0])[-1])
    env.close()
    failures = failure_states(expert_domain, tasks, settings.failure_episodes, np.random.default_rng([int(seed), 2]))
    return AdversarialImitation(
        lambda obs: pad(obs, width),
        pad(_states(demonstrations), width),
        settings,
        seed,
        negatives=pad(failures, width),
        domain_confusion=True,
        kind="tpil",
    )


def sail(
    self_domain: Domain,
    expert_domain: Domain,
    demonstrations: Sequence[np.ndarray],
    settings: AdversarialSettings,
    seed: int,
) -> AdversarialImitation:
    """SAIL's discriminator, distilled to state-occupancy matching: the expert demonstrations' ``task_dims``
    against the agent's own ``task_dims``, no learned map, no domain classifier."""
    for domain in (self_domain, expert_domain):
        if not domain.task_dims:
            raise ValueError(f"SAIL compares task-space states, and domain {domain.name!r} declares no task_dims")
    if len(self_domain.task_dims) != len(expert_domain.task_dims):
        raise ValueError(
            f"SAIL: domains {self_domain.name!r} and {expert_domain.name!r} have task_dims of different "
            f"lengths ({self_domain.task_dims}, {expert_domain.task_dims})"
        )
    mine, theirs = list(self_domain.task_dims), list(expert_domain.task_dims)
    return AdversarialImitation(
        lambda obs: np.asarray(obs)[..., mine], _states(demonstrations)[:, theirs], settings, seed, kind="sail"
    )
