"""The DAIL methods as data (paper, section 6: GAMA-PA, GAMA-DA, Self-Demo, Pretrain; a random map as the floor,
the self expert as the ceiling; the transfer baselines on SAC): each a :class:`Method` record in :data:`METHODS`,
with the function that fits it, so a new method is one record and one function.

Every fitted policy is one goal-conditioned network for all of a problem's target tasks (the goal is in the
observation), cloned on the first ``k`` demonstrations of each target task, or, for the SAC methods, trained by
SAC (:mod:`gama.dail.rl`) on those demonstrations' proxy reward (:mod:`gama.dail.proxy`), on an adversarial
reward from a discriminator of the demonstrations against the agent (:mod:`gama.dail.adversarial`), or on the
tasks' own reward; every method of one (problem, seed) is scored on the same episodes (reset seeds from
:func:`eval_seeds`) by :func:`score`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from gama.dail.problems import Problem, task_score
from gama.dail.proxy import ComparisonSpace, MultiTaskEnv, ProxyReward
from gama.dail.rl import AdversarialSettings, SACSettings, TrainingHook
from gama.demos import Episode, TaskSet, transitions
from gama.domains import get_domain
from gama.errors import UnknownName, UsageError
from gama.rollouts import Policy, UniformPolicy, rollout

__all__ = [
    "CURVES",
    "METHODS",
    "Method",
    "Inputs",
    "BCSettings",
    "eval_seeds",
    "proxy_envs",
    "score",
    "method_policy",
]

CURVES = ("reference", "alignment", "adaptation")  # a reference is scored once per (problem, seed), at (N, K)
EVAL_SEED = 50_000  # reset seeds of the scored episodes start here, away from the demonstrations' seeds


@dataclass(frozen=True)
class BCSettings:
    """Behavioural cloning for every fitted policy (:func:`gama.adapt.behavioral_cloning`)."""

    steps: int = 3000  # minibatch Adam updates (gama evaluate's default)
    hidden: tuple[int, ...] = (300, 200)  # the paper's policy network (appendix)


class _LastInfo(gym.Wrapper):
    """Keeps the last step's ``info``, where the target tasks' success is read (:func:`task_score`)."""

    def step(self, action):
        obs, reward, terminated, truncated, self.last_info = self.env.step(action)
        return obs, reward, terminated, truncated, self.last_info


def eval_seeds(seed: int, rollouts: int) -> list[int]:
    """The reset seeds of the ``rollouts`` scored episodes per target task of grid seed ``seed``."""
    return [EVAL_SEED + 1000 * seed + i for i in range(rollouts)]


def score(problem: Problem, policy_for: Callable[[str], Policy], seeds: Sequence[int]) -> dict[str, Any]:
    """Run ``policy_for(task)`` in the self domain on each target task from each reset seed: the mean task score
    (:func:`task_score`) and return over all those episodes, and the mean score per task."""
    x = get_domain(problem.self_domain)
    per_task, returns = {}, []
    for task in problem.targets:
        env, scores = _LastInfo(x.make(task)), []
        for s in seeds:
            returns.append(rollout(env, policy_for(task), int(s))["return"])
            scores.append(task_score(task, env.last_info))
        env.close()
        per_task[task] = float(np.mean(scores))
    return {"score": float(np.mean(list(per_task.values()))), "return": float(np.mean(returns)), "tasks": per_task}


def _task_demos(task_set: TaskSet, task: str, side: int, k: int) -> list[Episode]:
    """The first ``k`` target demonstrations of ``task`` on ``side`` (0 = self, 1 = expert)."""
    available = task_set.target[task][side]
    if len(available) < k:
        raise ValueError(
            f"pair {task_set.pair!r}: task {task!r} has {len(available)} target demonstrations per "
            f"side, {k} are needed; regenerate the task set with more (gama data make "
            f"--target-episodes)"
        )
    return available[:k]


def _target_episodes(task_set: TaskSet, problem: Problem, side: int, k: int) -> list[Episode]:
    return [e for task in problem.targets for e in _task_demos(task_set, task, side, k)]


@dataclass(frozen=True)
class Inputs:
    """What one job fits a policy from: a problem and its task set, the first ``n`` alignment tasks, the first ``k``
    target demonstrations per target task and side, the grid seed, and the settings of the fits."""

    problem: Problem
    task_set: TaskSet
    n: int
    k: int
    seed: int
    bc: BCSettings = field(default_factory=BCSettings)
    alignment: Any = None  # the maps (map_states, map_actions, inverse_map_states) of a method with an alignment
    rl: SACSettings = field(default_factory=SACSettings)  # a SAC method's run
    run_dir: Path | None = None  # where a SAC method checkpoints its run
    hyper: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)  # baseline -> fit keyword arguments
    adversarial: AdversarialSettings = field(default_factory=AdversarialSettings)  # TPIL's and SAIL's discriminator
    progress: bool = False  # a SAC run's progress bar
    device: str | None = None  # where cloning and SAC train (gama.devices; None: CUDA if torch sees one)

    def target_demos(self, side: int) -> tuple[np.ndarray, np.ndarray]:
        """Observations and actions of every target task's first ``k`` demonstrations on ``side`` (0: self)."""
        obs, act, _ = transitions(_target_episodes(self.task_set, self.problem, side, self.k))
        return obs, act

    def clone(self, obs: np.ndarray, act: np.ndarray) -> Policy:
        """Behavioural cloning under ``bc`` (:func:`gama.adapt.behavioral_cloning`)."""
        from gama.adapt import behavioral_cloning  # torch, only once a policy is fitted

        return behavioral_cloning(
            obs, act, seed=self.seed, steps=self.bc.steps, hidden=self.bc.hidden, device=self.device
        )


PolicyFor = Callable[[str], Policy]


@dataclass(frozen=True)
class Method:
    """One DAIL method: its name and label, how it is fitted (``fit(method, inputs) -> policy_for(task)``, given its
    own record), and what a grid needs to place it."""

    name: str
    label: str
    fit: Callable[[Method, Inputs], PolicyFor]
    curves: tuple[str, ...]  # of CURVES: the alignment curve takes every N at the largest K, the adaptation every K
    uses: str = "NK"  # N (alignment tasks) and K (target demonstrations) it uses: the other is 0 in its job's key
    # The state map it goes through: "gama", GAMA's alignment of N tasks (the grid's first stage); "untrained",
    # GAMA's maps as initialised; "exact", the pair's ground truth (a pair must have one); or a baseline's name
    # (gama.baselines), its map fitted on N tasks.
    state_map: str | None = None
    sac: bool = False  # a SAC run (minutes): opt-in in a grid, checkpointed under its run directory
    always: bool = False  # not fitted: scored on every (problem, seed), the ends of the normalised scale
    per_sanity_problem: bool = False  # one run for the problems of one sanity_problem (it sees no expert domain)

    def point(self, n: int, k: int) -> tuple[int, int]:
        """The (N, K) of its job at the grid's (n, k): 0 for what it does not use."""
        return (n if "N" in self.uses else 0, k if "K" in self.uses else 0)


def _same(policy: Policy) -> PolicyFor:
    return lambda task: policy


def _self_expert(method: Method, inputs: Inputs) -> PolicyFor:
    return get_domain(inputs.problem.self_domain).expert


def _random_policy(method: Method, inputs: Inputs) -> PolicyFor:
    return _same(UniformPolicy(get_domain(inputs.problem.self_domain).make(inputs.problem.targets[0]).action_space))


def _self_demo(method: Method, inputs: Inputs) -> PolicyFor:
    """A self policy cloned on self-domain target demonstrations (the paper's upper bound)."""
    return _same(inputs.clone(*inputs.target_demos(0)))


def _pretrain(method: Method, inputs: Inputs) -> PolicyFor:
    """A self policy cloned on the N alignment tasks' self demonstrations, zero-shot on the targets."""
    episodes = [e for task in inputs.problem.alignment_tasks(inputs.n) for e in inputs.task_set.alignment[task][0]]
    obs, act, _ = transitions(episodes)
    return _same(inputs.clone(obs, act))


def _policy_adaptation(method: Method, inputs: Inputs) -> PolicyFor:
    """``g . pi_y,T . f``: an expert-domain policy cloned on the expert's target demonstrations, through the maps."""
    from gama.adapt import adapt_policy

    return _same(adapt_policy(inputs.alignment, inputs.clone(*inputs.target_demos(1))))


def _demonstration_adaptation(method: Method, inputs: Inputs) -> PolicyFor:
    """A self policy cloned on the expert's target demonstrations carried over by ``(f^-1, g)``."""
    from gama.adapt import adapt_demonstrations

    return _same(inputs.clone(*adapt_demonstrations(inputs.alignment, *inputs.target_demos(1))))


def proxy_envs(inputs: Inputs, state_map: str) -> dict[str, ProxyReward]:
    """Each target task's self-domain env paying a proxy reward against that task's first ``k`` expert
    demonstrations, through ``state_map``: a baseline's map fitted on the first ``n`` alignment tasks with
    ``inputs.hyper[state_map]``, or "exact", the pair's ground truth. What a proxy row's SAC trains on."""
    problem, task_set = inputs.problem, inputs.task_set
    if state_map == "exact":
        from gama.alignment import TruthAlignment

        mapping = TruthAlignment(problem.pair)
    else:
        from gama.baselines import fitter

        aligned = replace(task_set, alignment={t: task_set.alignment[t] for t in problem.alignment_tasks(inputs.n)})
        fit_kwargs = inputs.hyper.get(state_map, {})
        mapping = fitter(state_map)(aligned, np.random.default_rng([inputs.seed, 1]), **fit_kwargs)
    demos = {task: [e.observations for e in _task_demos(task_set, task, 1, inputs.k)] for task in problem.targets}
    space = ComparisonSpace.fit(
        mapping.map_states, [d for ds in demos.values() for d in ds], get_domain(problem.expert_domain).agent_dims
    )
    x = get_domain(problem.self_domain)
    return {
        task: ProxyReward(x.make(task), space.embed, [space.expert(d) for d in demos[task]]) for task in problem.targets
    }


def _sac(inputs: Inputs, envs: Mapping[str, gym.Env], hook: TrainingHook | None = None) -> PolicyFor:
    """One goal-conditioned SAC policy for all target tasks, checkpointed in ``inputs.run_dir``."""
    from gama.dail.rl import train_sac  # torch and SB3, only once a policy is trained

    if inputs.run_dir is None:
        raise UsageError("a SAC method needs run_dir, a directory for its checkpoints")
    run_dir = Path(inputs.run_dir)
    policy = train_sac(
        MultiTaskEnv(envs),
        run_dir,
        inputs.rl,
        inputs.seed,
        progress=inputs.progress,
        desc=run_dir.name,
        hook=hook,
        device=inputs.device,
    )
    return _same(policy)


def _proxy_sac(method: Method, inputs: Inputs) -> PolicyFor:
    """SAC on the proxy reward through the method's state map (:func:`proxy_envs`)."""
    return _sac(inputs, proxy_envs(inputs, method.state_map))


def _true_reward_sac(method: Method, inputs: Inputs) -> PolicyFor:
    """SAC on each target task's own reward: the transfer baselines' sanity row."""
    return _sac(inputs, {task: get_domain(inputs.problem.self_domain).make(task) for task in inputs.problem.targets})


def _adversarial_sac(method: Method, inputs: Inputs) -> PolicyFor:
    """SAC on the reward of a discriminator of every target task's first ``k`` expert demonstrations against the
    agent (under ``inputs.adversarial``): TPIL's domain-confused features or SAIL's state occupancy."""
    from gama.dail import adversarial

    problem = inputs.problem
    x, y = get_domain(problem.self_domain), get_domain(problem.expert_domain)
    demos = [e.observations for e in _target_episodes(inputs.task_set, problem, 1, inputs.k)]
    if method.name == "tpil":
        hook = adversarial.tpil(x, y, demos, problem.targets, inputs.adversarial, inputs.seed)
    else:
        hook = adversarial.sail(x, y, demos, inputs.adversarial, inputs.seed)
    return _sac(inputs, {task: x.make(task) for task in problem.targets}, hook)


_METHODS = (
    # The ends of the normalised scale (0 and 1), never fitted.
    Method("random-policy", "Random policy", _random_policy, ("reference",), uses="", always=True),
    Method("self-expert", "Self expert", _self_expert, ("reference",), uses="", always=True),
    # The paper's methods, and the random map as the floor.
    Method("gama-pa", "GAMA-PA", _policy_adaptation, ("alignment", "adaptation"), state_map="gama"),
    Method("gama-da", "GAMA-DA", _demonstration_adaptation, ("alignment", "adaptation"), state_map="gama"),
    Method("self-demo", "Self-Demo", _self_demo, ("adaptation",), uses="K"),
    Method("pretrain", "Pretrain", _pretrain, ("alignment",), uses="N"),
    Method("random-map", "Random map", _policy_adaptation, ("reference",), state_map="untrained"),
    # The transfer baselines (paper, appendix "Baseline Implementation Details"): SAC on the proxy reward of the
    # baseline's state map (gama.dail.proxy).
    *(
        Method(f"{baseline}-rl", f"{label} + SAC", _proxy_sac, ("adaptation",), state_map=baseline, sac=True)
        for baseline, label in (("cca", "CCA"), ("uma", "UMA"), ("if", "IF"), ("ifo", "IfO"), ("gw", "GW"))
    ),
    # The same proxy reward through the pair's exact ground truth (gama.alignment.TruthAlignment; D-R2R, D-R2P,
    # V-R2R, V-R2W): what a perfect map gives the proxy rows, so that their failure splits into the map's share and
    # the proxy reward's. Its key keeps the proxy rows' N, beside which it is read.
    Method("truth-rl", "Exact map + SAC", _proxy_sac, ("adaptation",), state_map="exact", sac=True),
    # Adversarial imitation on SAC with no alignment task set (gama.dail.adversarial): TPIL's domain-confused
    # features (Stadie et al. 2017) and SAIL distilled to state-occupancy matching on task space (Liu et al. 2020).
    Method("tpil", "TPIL + SAC", _adversarial_sac, ("adaptation",), uses="K", sac=True),
    Method("sail", "SAIL + SAC", _adversarial_sac, ("adaptation",), uses="K", sac=True),
    # SAC on the target tasks' own reward: the transfer baselines' sanity row.
    Method(
        "sac-true", "SAC, true reward", _true_reward_sac, ("reference",), uses="", sac=True, per_sanity_problem=True
    ),
)
METHODS: dict[str, Method] = {method.name: method for method in _METHODS}


def method_policy(
    method: str,
    problem: Problem,
    task_set: TaskSet,
    alignment: Any,
    n: int,
    k: int,
    seed: int,
    bc: BCSettings,
    **settings: Any,
) -> PolicyFor:
    """``policy_for(task)`` of the method named ``method`` (:data:`METHODS`): ``alignment`` (an object with
    ``map_states``, ``map_actions`` and ``inverse_map_states``, for the methods with one) learned on the first ``n``
    alignment tasks; ``k`` target demonstrations per target task and side; ``settings`` the rest of
    :class:`Inputs` (``rl``, ``run_dir``: a SAC method's run and checkpoints; ``hyper``, ``adversarial``,
    ``progress``, ``device``)."""
    if method not in METHODS:
        raise UnknownName(f"unknown method {method!r}; choose from: {', '.join(METHODS)}")
    return METHODS[method].fit(METHODS[method], Inputs(problem, task_set, n, k, seed, bc, alignment, **settings))
