"""Domains, tasks, experts and domain pairs: the registry every other `gama` module reads.

A *domain* (paper, section 2) is an MDP without its reward: here a registered gymnasium
environment plus what the evaluation needs to know about its observation layout. A *task* is a
set of keyword arguments for that environment (a goal, say). A *pair* names a self domain ``x``
and an expert domain ``y`` and, where one exists, the ground-truth correspondence between them.

The modules of this package register their domains and pairs on import (:func:`register_domain`,
:func:`register_pair`): :mod:`gama.domains.classic` (pendulum, cart-pole) and :mod:`gama.domains.mujoco` (reachers,
snakes); :func:`get_domain` and :func:`get_pair` import them on first use. The environments themselves are in
:mod:`gama.envs`, the experts in :mod:`gama.experts`; this package ties the two together.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from gama.errors import UnknownName
from gama.rollouts import Policy

if TYPE_CHECKING:
    from gama.stick_figures import StickFigure

__all__ = [
    "Domain",
    "GroundTruth",
    "Pair",
    "register_domain",
    "register_pair",
    "get_domain",
    "get_pair",
    "domains",
    "pairs",
]

# Modules whose import registers domains and pairs (each calls register_domain / register_pair).
ENV_MODULES: tuple[str, ...] = ("gama.domains.classic", "gama.domains.mujoco")


@dataclass(frozen=True)
class Domain:
    """A registered domain.

    Attributes:
        name: short name used in pair names and on the command line, e.g. ``"pen"``.
        env_id: the gymnasium id, e.g. ``"dail/Pendulum-v0"``.
        agent_dims: observation entries that describe the agent (the state map acts on these).
        goal_dims: observation entries that describe the goal (passed through unmapped).
        alignment_tasks: task name -> environment keyword arguments, for the alignment task set.
        target_tasks: task name -> environment keyword arguments, for zero-shot adaptation.
        expert: ``expert(task) -> Policy``, a near-optimal controller for one task of this domain.
        description: one line for ``gama envs``.
        observation_labels / action_labels: names of the observation and action entries.
        stick_figure: ``stick_figure(obs) -> StickFigure``, the state drawn from one observation as lines
            (:mod:`gama.stick_figures`; the Figure 3 pictures, :mod:`gama.mapping_figure`), or None.
        task_dims: observation entries in task space, where the domain has one that another domain's can be
            compared with unmapped: the reachers' fingertip (x, y) then goal (x, y) (SAIL's shared state
            feature, :func:`gama.dail.adversarial.sail`); empty where none is declared.
    """

    name: str
    env_id: str
    agent_dims: tuple[int, ...]
    goal_dims: tuple[int, ...]
    alignment_tasks: Mapping[str, Mapping[str, Any]]
    target_tasks: Mapping[str, Mapping[str, Any]]
    expert: Callable[[str], Policy]
    description: str = ""
    observation_labels: tuple[str, ...] = ()
    action_labels: tuple[str, ...] = ()
    stick_figure: Callable[[np.ndarray], StickFigure] | None = None
    task_dims: tuple[int, ...] = ()

    @property
    def tasks(self) -> dict[str, Mapping[str, Any]]:
        return {**self.alignment_tasks, **self.target_tasks}

    def make(self, task: str, **overrides: Any) -> gym.Env:
        """``gymnasium.make`` for one task of this domain."""
        tasks = self.tasks
        if task not in tasks:
            raise UnknownName(f"domain {self.name!r} has no task {task!r}; choose one of: {', '.join(tasks)}")
        return gym.make(self.env_id, **{**tasks[task], **overrides})


@dataclass(frozen=True)
class GroundTruth:
    """A known correspondence from the self domain ``x`` to the expert domain ``y``.

    ``state_map(obs_x)`` maps self observations (batch, dim_x) to expert observations restricted to
    ``state_dims`` (batch, len(state_dims)); Table 1 scores a learned map on those dims only.
    ``action_map(act_y)`` maps expert actions to self actions, where one is known (else None).
    ``state_matrix``, when the state map is linear on the self agent dims, is that matrix.
    ``symmetries`` are other state maps (same signature as ``state_map``) that the domains' symmetries make
    equally exact correspondences for at least one task (e.g. a mirror); the paper's metric ignores them,
    ``state_map_error(..., up_to_symmetry=True)`` scores against the nearest of all.
    """

    state_map: Callable[[np.ndarray], np.ndarray]
    state_dims: tuple[int, ...]
    action_map: Callable[[np.ndarray], np.ndarray] | None = None
    state_matrix: np.ndarray | None = None
    note: str = ""
    symmetries: tuple[Callable[[np.ndarray], np.ndarray], ...] = ()


@dataclass(frozen=True)
class Pair:
    """A self/expert domain pair, named ``"<self>-<expert>"`` style on the command line."""

    name: str
    self_domain: str
    expert_domain: str
    ground_truth: GroundTruth | None = None
    description: str = ""
    aliases: tuple[str, ...] = field(default=())

    @property
    def domains(self) -> tuple[Domain, Domain]:
        """The registered self and expert :class:`Domain`."""
        return get_domain(self.self_domain), get_domain(self.expert_domain)


_DOMAINS: dict[str, Domain] = {}
_PAIRS: dict[str, Pair] = {}
_loaded = False


def register_domain(domain: Domain) -> Domain:
    if domain.name in _DOMAINS and _DOMAINS[domain.name] != domain:
        raise ValueError(f"domain {domain.name!r} is already registered")
    _DOMAINS[domain.name] = domain
    return domain


def register_pair(pair: Pair) -> Pair:
    for key in (pair.name, *pair.aliases):
        if key in _PAIRS and _PAIRS[key] != pair:
            raise ValueError(f"pair name {key!r} is already registered")
        _PAIRS[key] = pair
    return pair


def _load() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for module in ENV_MODULES:
            importlib.import_module(module)


def domains() -> dict[str, Domain]:
    """All registered domains, by name."""
    _load()
    return dict(_DOMAINS)


def pairs() -> dict[str, Pair]:
    """All registered pairs, by name (aliases included)."""
    _load()
    return dict(_PAIRS)


def get_domain(name: str) -> Domain:
    _load()
    if name not in _DOMAINS:
        raise UnknownName(f"unknown domain {name!r}; known domains: {', '.join(sorted(_DOMAINS)) or 'none'}")
    return _DOMAINS[name]


def get_pair(name: str | Pair) -> Pair:
    """The registered pair called ``name``; a :class:`Pair` is returned as it is, so functions below the command
    line take either and resolve a name once."""
    if isinstance(name, Pair):
        return name
    _load()
    if name not in _PAIRS:
        raise UnknownName(f"unknown pair {name!r}; known pairs: {', '.join(sorted(_PAIRS)) or 'none'}")
    return _PAIRS[name]
