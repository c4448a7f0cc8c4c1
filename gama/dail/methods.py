"""The DAIL methods, each turned into a self-domain policy and scored on a problem's target tasks (paper,
section 6: GAMA-PA, GAMA-DA, Self-Demo, Pretrain; a random map as the floor, the self expert as the ceiling).

Every fitted policy is one goal-conditioned network for all of a problem's target tasks (the goal is in the
observation), cloned on the first ``k`` demonstrations of each target task, or, for the transfer baselines
(:data:`RL_METHODS`), trained by SAC (:mod:`gama.dail.rl`) on those demonstrations' proxy reward
(:mod:`gama.dail.proxy`) or, for TPIL and SAIL (:data:`ADVERSARIAL`), on an adversarial reward from a
discriminator of the demonstrations against the agent (:mod:`gama.dail.adversarial`); every method of one
(problem, seed) is scored on the same episodes (reset seeds from :func:`eval_seeds`) by :func:`score`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from gama.dail.problems import Problem, task_score
from gama.dail.proxy import ComparisonSpace, MultiTaskEnv, ProxyReward
from gama.dail.rl import AdversarialSettings, SACSettings
from gama.demos import Episode, TaskSet, transitions
from gama.domains import get_domain
from gama.errors import UnknownName, UsageError
from gama.rollouts import Policy, UniformPolicy, rollout

__all__ = [
    "METHODS",
    "REFERENCES",
    "PROXY",
    "TRUTH_PROXY",
    "ADVERSARIAL",
    "SAC_BASELINES",
    "RL_METHODS",
    "BCSettings",
    "eval_seeds",
    "proxy_envs",
    "score",
    "method_policy",
]

METHODS: dict[str, str] = {
    "gama-pa": "GAMA-PA",  # g . pi_y,T . f, pi_y,T cloned on the expert-domain target demonstrations
    "gama-da": "GAMA-DA",  # a self policy cloned on the expert target demonstrations carried over by (f^-1, g)
    "self-demo": "Self-Demo",  # a self policy cloned on self-domain target demonstrations (the paper's bound)
    "pretrain": "Pretrain",  # a self policy cloned on the N alignment tasks' self demonstrations, zero-shot
    "random-map": "Random map",  # GAMA-PA through GAMA's untrained maps (the floor)
    # The transfer baselines (paper, appendix "Baseline Implementation Details"): SAC on the proxy reward of the
    # baseline's state map (gama.dail.proxy), and the same SAC on the target tasks' own reward (the sanity row).
    "cca-rl": "CCA + SAC",
    "uma-rl": "UMA + SAC",
    "if-rl": "IF + SAC",
    "ifo-rl": "IfO + SAC",
    "gw-rl": "GW + SAC",
    # The same proxy reward through the pair's exact ground truth (gama.alignment.TruthAlignment; D-R2R, D-R2P,
    # V-R2R, V-R2W): what a perfect map gives the proxy rows, so that their failure splits into the map's share and
    # the proxy reward's.
    "truth-rl": "Exact map + SAC",
    # Adversarial imitation on SAC with no alignment task set (gama.dail.adversarial): TPIL's domain-confused
    # features (Stadie et al. 2017) and SAIL distilled to state-occupancy matching on task space (Liu et al. 2020).
    "tpil": "TPIL + SAC",
    "sail": "SAIL + SAC",
    "sac-true": "SAC, true reward",
}
PROXY: dict[str, str] = {"cca-rl": "cca", "uma-rl": "uma", "if-rl": "if", "ifo-rl": "ifo", "gw-rl": "gw"}  # -> baseline
TRUTH_PROXY = "truth-rl"  # the proxy reward through the exact map: the proxy rows' ceiling
ADVERSARIAL = ("tpil", "sail")  # SAC on a discriminator's reward; they use no alignment task set (N = 0)
SAC_BASELINES = (*PROXY, TRUTH_PROXY, *ADVERSARIAL)  # the transfer baselines' "+ SAC" rows of the adaptation curve
# opt-in in a grid: each a SAC run of SACSettings.steps environment steps
RL_METHODS = (*SAC_BASELINES, "sac-true")
# Not fitted: the ends of the normalised scale (0 and 1), scored on every (problem, seed).
REFERENCES: dict[str, str] = {"random-policy": "Random policy", "self-expert": "Self expert"}
ALIGNED = ("gama-pa", "gama-da")  # the methods that need a trained alignment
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


def _clone(obs: np.ndarray, act: np.ndarray, seed: int, bc: BCSettings) -> Policy:
    from gama.adapt import behavioral_cloning  # torch, only once a policy is fitted (`gama dail --help` needs none)

    return behavioral_cloning(obs, act, seed=seed, steps=bc.steps, hidden=bc.hidden)


def proxy_envs(
    method: str,
    problem: Problem,
    task_set: TaskSet,
    n: int,
    k: int,
    seed: int,
    hyper: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, ProxyReward]:
    """Each target task's self-domain env paying ``method``'s proxy reward (a :data:`PROXY` row, its baseline's
    state map fitted on the first ``n`` alignment tasks with ``hyper[baseline]``, or :data:`TRUTH_PROXY`, the
    pair's exact map) against that task's first ``k`` expert demonstrations: what that row's SAC trains on."""
    if method == TRUTH_PROXY:
        from gama.alignment import TruthAlignment

        state_map = TruthAlignment(problem.pair)
    elif method in PROXY:
        from gama.baselines import fitter

        aligned = replace(task_set, alignment={t: task_set.alignment[t] for t in problem.alignment_tasks(n)})
        fit_kwargs = (hyper or {}).get(PROXY[method], {})
        state_map = fitter(PROXY[method])(aligned, np.random.default_rng([seed, 1]), **fit_kwargs)
    else:
        raise UnknownName(
            f"method {method!r} has no proxy reward; the proxy rows are {', '.join([*PROXY, TRUTH_PROXY])}"
        )
    demos = {task: [e.observations for e in _task_demos(task_set, task, 1, k)] for task in problem.targets}
    space = ComparisonSpace.fit(
        state_map.map_states, [d for ds in demos.values() for d in ds], get_domain(problem.expert_domain).agent_dims
    )
    x = get_domain(problem.self_domain)
    return {
        task: ProxyReward(x.make(task), space.embed, [space.expert(d) for d in demos[task]]) for task in problem.targets
    }


def _rl_policy(
    method: str,
    problem: Problem,
    task_set: TaskSet,
    n: int,
    k: int,
    seed: int,
    rl: SACSettings,
    run_dir: Path,
    hyper: Mapping[str, Mapping[str, Any]],
    progress: bool,
    adversarial: AdversarialSettings,
) -> Policy:
    """One goal-conditioned SAC policy for all target tasks: on each task's proxy reward from the baseline's state
    map, fitted on the first ``n`` alignment tasks (truth-rl: the pair's exact map), and that task's first ``k``
    expert demonstrations; for TPIL and SAIL, on the reward of a discriminator of every target task's first ``k``
    expert demonstrations against the agent (under ``adversarial``); or, for sac-true, on each task's own reward."""
    from gama.dail.rl import train_sac  # torch and SB3, only once a policy is trained

    hook = None
    if method in ADVERSARIAL:
        from gama.dail import adversarial as adv

        x, y = get_domain(problem.self_domain), get_domain(problem.expert_domain)
        demos = [e.observations for e in _target_episodes(task_set, problem, 1, k)]
        hook = (
            adv.tpil(x, y, demos, problem.targets, adversarial, seed)
            if method == "tpil"
            else adv.sail(x, y, demos, adversarial, seed)
        )
    if method in PROXY or method == TRUTH_PROXY:
        envs = proxy_envs(method, problem, task_set, n, k, seed, hyper)
    else:
        envs = {task: get_domain(problem.self_domain).make(task) for task in problem.targets}
    return train_sac(
        MultiTaskEnv(envs), run_dir, rl, seed, progress=progress, desc=f"{method} N={n} K={k} seed={seed}", hook=hook
    )


def method_policy(
    method: str,
    problem: Problem,
    task_set: TaskSet,
    alignment: Any,
    n: int,
    k: int,
    seed: int,
    bc: BCSettings,
    *,
    rl: SACSettings | None = None,
    run_dir: Path | None = None,
    hyper: Mapping[str, Mapping[str, Any]] | None = None,
    progress: bool = False,
    adversarial: AdversarialSettings | None = None,
) -> Callable[[str], Policy]:
    """``policy_for(task)`` of one method: ``alignment`` (an object with ``map_states``, ``map_actions`` and
    ``inverse_map_states``, for gama-pa, gama-da and random-map) learned on the first ``n`` alignment tasks;
    ``k`` target demonstrations per target task and side. The RL methods (:data:`RL_METHODS`) train SAC under
    ``rl`` (default :class:`SACSettings`) with checkpoints in ``run_dir``, their baselines fitted with ``hyper[name]``
    (keyword arguments; default each baseline's own), TPIL's and SAIL's discriminator under ``adversarial``
    (default :class:`AdversarialSettings`), a progress bar if ``progress``."""
    x = get_domain(problem.self_domain)
    if method in RL_METHODS:
        if run_dir is None:
            raise UsageError(
                f"method {method!r} trains SAC: method_policy needs run_dir, a directory for its checkpoints"
            )
        policy = _rl_policy(
            method,
            problem,
            task_set,
            n,
            k,
            seed,
            rl or SACSettings(),
            Path(run_dir),
            hyper or {},
            progress,
            adversarial or AdversarialSettings(),
        )
        return lambda task: policy
    if method == "self-expert":
        return x.expert
    if method == "random-policy":
        policy = UniformPolicy(x.make(problem.targets[0]).action_space)
        return lambda task: policy
    if method == "pretrain":
        episodes = [e for task in problem.alignment_tasks(n) for e in task_set.alignment[task][0]]
        obs, act, _ = transitions(episodes)
        policy = _clone(obs, act, seed, bc)
        return lambda task: policy
    if method not in METHODS:
        raise UnknownName(f"unknown method {method!r}; choose from: {', '.join(METHODS)}")
    side = 0 if method == "self-demo" else 1
    obs, act, _ = transitions(_target_episodes(task_set, problem, side, k))
    from gama.adapt import adapt_demonstrations, adapt_policy

    if method == "gama-da":
        obs, act = adapt_demonstrations(alignment, obs, act)
    policy = _clone(obs, act, seed, bc)
    if method in ("gama-pa", "random-map"):
        policy = adapt_policy(alignment, policy)
    return lambda task: policy
