"""Expert demonstrations for alignment task sets: the data types and the demonstrator.

The alignment task set ``D_{x,y}`` of the paper (section 2) holds, for each of N tasks, expert
demonstrations in the self domain ``x`` and in the expert domain ``y``. They are *unpaired and
unaligned* (section 6): the two sides start from independent states, their lengths differ up to 2x,
and the demonstrator's execution rate varies from episode to episode (a per-episode effort gain
and decision period). Every stored ``(s, a, s')`` is one true environment step, so a dynamics model fitted to
the data learns the domain's real dynamics. docs/datasets.md explains each choice; :mod:`gama.datasets` makes,
stores and loads task sets.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from gama.domains import Pair, get_pair

__all__ = [
    "Episode",
    "Demos",
    "TaskSet",
    "SIDES",
    "SPLITS",
    "MAX_ABS_VALUE",
    "Variation",
    "ALIGNMENT_VARIATION",
    "TARGET_VARIATION",
    "EFFORT_FLOORS",
    "variation_for",
    "transitions",
    "value_problem",
    "check_demonstrations",
    "demonstrate",
    "held_out_split",
]
SIDES = ("self", "expert")
SPLITS = ("alignment", "target")
# The largest magnitude accepted in demonstrations' observations, actions and rewards, by the loader and before
# training (check_demonstrations). The project's environments stay within 100 (the reachers' goal reward; velocities
# reach 17, the cart-pole's force 20), so 1e6 leaves a wide margin for new domains while squares and sums over a full
# set (1e12 * 1e5 transitions) stay far inside float32's 3.4e38: normalisers and losses computed from the data stay
# finite.
MAX_ABS_VALUE = 1e6


@dataclass(frozen=True, eq=False)
class Episode:
    """One demonstration: ``T`` environment steps.

    ``observations[t + 1]`` is the environment's answer to ``actions[t]`` in ``observations[t]``
    (shape (T+1, obs_dim)); ``actions`` (T, act_dim), ``rewards`` (T,), all float32.
    ``terminated`` says whether the last observation is terminal; ``info`` holds how the episode
    was generated (reset seed, ``effort`` gain, decision period ``hold``, ``warmup`` steps, ``horizon``).
    Equality compares the data (arrays and ``terminated``), not ``info``.
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool = False
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        obs = np.asarray(self.observations, dtype=np.float32)
        act = np.asarray(self.actions, dtype=np.float32)
        rew = np.asarray(self.rewards, dtype=np.float32).reshape(-1)
        if act.ndim == 1:
            act = act[:, None]
        if obs.ndim != 2 or act.ndim != 2 or len(obs) != len(act) + 1 or len(rew) != len(act):
            raise ValueError(
                "Episode needs observations (T+1, obs_dim), actions (T, act_dim) and rewards (T,); got "
                f"{obs.shape}, {act.shape} and {rew.shape}"
            )
        object.__setattr__(self, "observations", obs)
        object.__setattr__(self, "actions", act)
        object.__setattr__(self, "rewards", rew)

    def __len__(self) -> int:
        return len(self.actions)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Episode):
            return NotImplemented
        return (
            np.array_equal(self.observations, other.observations)
            and np.array_equal(self.actions, other.actions)
            and np.array_equal(self.rewards, other.rewards)
            and self.terminated == other.terminated
        )

    @property
    def ret(self) -> float:
        """Undiscounted return."""
        return float(self.rewards.sum(dtype=np.float64))


Demos = tuple[list[Episode], list[Episode]]  # (self-domain episodes, expert-domain episodes)


@dataclass(frozen=True)
class TaskSet:
    """An alignment task set ``D_{x,y}`` (paper, section 2) and the target-task demonstrations.

    ``alignment[task]`` and ``target[task]`` are ``(self episodes, expert episodes)``; ``metadata`` is
    the manifest (pair, domains, seed, variation, counts).
    """

    pair: str
    alignment: dict[str, Demos]
    target: dict[str, Demos]
    metadata: dict[str, Any]

    @property
    def tasks(self) -> list[str]:
        """The alignment tasks, in order."""
        return list(self.alignment)

    @property
    def spec(self) -> Pair:
        """The registered :class:`~gama.domains.Pair` this set is of (``pair`` is its name, as the manifest has it)."""
        return get_pair(self.pair)


def transitions(episodes: Iterable[Episode]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack episodes into ``(obs, act, next_obs)`` float32 arrays: the ``(s, a, s')`` tuples GAMA matches."""
    episodes = list(episodes)
    if not episodes:
        raise ValueError("transitions() needs at least one episode")
    obs = np.concatenate([e.observations[:-1] for e in episodes])
    act = np.concatenate([e.actions for e in episodes])
    next_obs = np.concatenate([e.observations[1:] for e in episodes])
    return obs, act, next_obs


def value_problem(values: np.ndarray, shape: tuple[int, ...] | None = None) -> str | None:
    """What is wrong with an episode's array, which should be finite numbers of magnitude at most
    :data:`MAX_ABS_VALUE` (and of ``shape``, if given), or None; the loader and :func:`check_demonstrations` use it."""
    expected = values.shape if shape is None else shape
    if values.dtype.kind not in "biuf" or values.shape != expected:
        return f"are {values.dtype} of shape {values.shape}, not numbers of shape {expected}"
    magnitude = np.abs(values.astype(np.float64))  # in float64: no integer wraps around, no float32 overflows
    if np.isnan(magnitude).any():
        return "hold NaN"
    if np.isinf(magnitude).any():
        return "hold an infinite value"
    if magnitude.size and magnitude.max() > MAX_ABS_VALUE:
        return f"hold {magnitude.max():.3g}, beyond the demonstrations' bound of {MAX_ABS_VALUE:g} in magnitude"
    return None


def check_demonstrations(task_set: TaskSet) -> None:
    """Refuse (``ValueError``, naming the task, side, episode and field) a task set whose observations, actions or
    rewards :func:`value_problem` refuses: the loader checks what it reads, this checks a set built in Python
    before anything trains on it (a NaN would otherwise surface only as a NaN loss)."""
    for split, tasks in zip(SPLITS, (task_set.alignment, task_set.target)):
        for task, sides in tasks.items():
            for side, episodes in zip(SIDES, sides):
                for index, episode in enumerate(episodes):
                    for name in ("observations", "actions", "rewards"):
                        if problem := value_problem(np.asarray(getattr(episode, name))):
                            where = f"task set {task_set.pair!r}, {split} task {task!r}, {side} episode {index}"
                            raise ValueError(f"{where}: {name} {problem}; fix or drop that episode before training")


@dataclass(frozen=True)
class Variation:
    """How a demonstrator's episodes differ from one another (the "unpaired, unaligned" knobs).

    Attributes:
        noise_std: std of the Gaussian added to each expert decision, in the action's own units
            (the released code's N(0, 0.05)); the result is clipped to the action bounds.
        effort: range of the per-episode gain c applied to the expert's decision (c * pi(s)): a
            weaker demonstrator executes the task more slowly (the paper's child that cannot reach
            an adult's running speed); c >= 0.5 stays inside the gain margin a continuous-time
            linear-quadratic regulator guarantees, so stabilising experts keep stabilising.
        holds: decision periods to draw from per episode: with period k the demonstrator decides on
            every k-th step and repeats its (noisy) decision in between, so it runs at 1/k of the
            control rate.
        min_length: shortest episode as a fraction of the environment's horizon H: each episode's
            length is drawn uniformly from [ceil(min_length * H), H] (0.5: lengths differ up to 2x).
        warmup: up to this fraction of H uniformly random actions, taken after the reset and not
            recorded, widen the start distribution beyond the environment's own reset distribution.
    """

    noise_std: float = 0.05
    effort: tuple[float, float] = (0.5, 1.0)
    holds: tuple[int, ...] = (1, 2)
    min_length: float = 0.5
    warmup: float = 0.1

    def __post_init__(self) -> None:
        if not self.noise_std >= 0:
            raise ValueError(f"Variation.noise_std must be >= 0, got {self.noise_std}")
        if len(self.effort) != 2 or not 0 < self.effort[0] <= self.effort[1]:
            raise ValueError(f"Variation.effort must be a range (low, high) with 0 < low <= high, got {self.effort}")
        if not self.holds or any(int(k) != k or k < 1 for k in self.holds):
            raise ValueError(f"Variation.holds must be positive integers, got {self.holds}")
        if not 0 < self.min_length <= 1:
            raise ValueError(f"Variation.min_length must be in (0, 1], got {self.min_length}")
        if not 0 <= self.warmup < 1:
            raise ValueError(f"Variation.warmup must be in [0, 1), got {self.warmup}")


ALIGNMENT_VARIATION = Variation()
# Target-task demonstrations feed behavioural cloning (an expert policy to adapt, or the Self-Demo
# bound): plain noisy expert rollouts of the full horizon from the environment's reset distribution.
TARGET_VARIATION = Variation(effort=(1.0, 1.0), holds=(1,), min_length=1.0, warmup=0.0)


# Lowest effort gain for the domains whose expert fails at the default floor (measured, docs/datasets.md):
# at effort 0.7 the cart-pole expert drives the cart off the track in 30% of episodes, at 0.8 in 3% (stepped
# at 0.05 s, cart50: 3% at 0.7, 0.8 and 0.9 alike in 60 episodes; the same floor is kept);
# the snakes' open-loop wave swims at 77% of full speed at 0.9, at 7% (snake4) at 0.75, backwards at 0.5.
EFFORT_FLOORS: dict[str, float] = {"cart": 0.8, "cart50": 0.8, "snake3": 0.9, "snake4": 0.9}


def variation_for(domain: str, variation: Variation) -> Variation:
    """``variation`` with its effort range raised to the domain's floor in :data:`EFFORT_FLOORS`."""
    floor = EFFORT_FLOORS.get(domain, 0.0)
    low, high = variation.effort
    return replace(variation, effort=(max(low, floor), max(high, floor)))


def _box(space: gym.Space, what: str, env_id: str) -> gym.spaces.Box:
    if not isinstance(space, gym.spaces.Box):
        raise TypeError(f"{env_id}: demonstrations need a Box {what} space, got {space}")
    return space


def demonstrate(
    env: gym.Env,
    policy: Any,
    rng: np.random.Generator,
    horizon: int,
    variation: Variation = ALIGNMENT_VARIATION,
) -> Episode:
    """One demonstration of ``policy`` in ``env`` with the variation's noise, length, rate and start.

    ``env`` must allow ``horizon`` plus the warm-up steps before its time limit; ``horizon`` is the
    domain's standard episode length H. All randomness comes from ``rng``.
    """
    space = _box(env.action_space, "action", str(env.spec.id if env.spec else env))
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    length = int(rng.integers(math.ceil(variation.min_length * horizon), horizon + 1))
    hold = int(rng.choice(variation.holds))
    effort = float(rng.uniform(*variation.effort))
    n_warmup = int(rng.integers(0, int(variation.warmup * horizon) + 1))
    for _attempt in range(100):  # a warm-up that ends the episode (cartpole off the track) is redrawn
        reset_seed = int(rng.integers(2**31 - 1))
        obs, _ = env.reset(seed=reset_seed)
        done = False
        for _ in range(n_warmup):
            obs, _, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(space.dtype))
            if terminated or truncated:
                done = True
                break
        if not done:
            break
    else:
        raise RuntimeError(f"{env.spec.id if env.spec else env}: 100 random warm-ups in a row ended the episode")
    policy.reset(seed=reset_seed)
    observations, actions, rewards = [np.asarray(obs, dtype=np.float32)], [], []
    terminated = False
    for t in range(length):
        if t % hold == 0:
            decision = effort * np.asarray(policy.act(obs), dtype=np.float64).reshape(low.shape)
            action = np.clip(decision + rng.normal(0.0, variation.noise_std, low.shape), low, high).astype(space.dtype)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(np.asarray(obs, dtype=np.float32))
        actions.append(action.astype(np.float32))
        rewards.append(reward)
        if terminated or truncated:
            break
    info = {"seed": reset_seed, "effort": effort, "hold": hold, "warmup": n_warmup, "horizon": length}
    return Episode(np.stack(observations), np.stack(actions), np.asarray(rewards), bool(terminated), info)


HELD_OUT = 0.2  # the fraction of self episodes Table 1 holds out


def held_out_split(
    task_set: TaskSet, rng: np.random.Generator, fraction: float = HELD_OUT
) -> tuple[TaskSet, np.ndarray]:
    """(training task set, held-out self observations): per alignment task, ``fraction`` of the self episodes
    (at least one, and at least one left to train on) are held out; expert episodes all stay."""
    alignment, held = {}, []
    for task, (self_eps, expert_eps) in task_set.alignment.items():
        if len(self_eps) < 2:
            raise ValueError(
                f"pair {task_set.pair!r}, task {task!r}: Table 1 holds out self episodes, so it needs at least 2 "
                f"per task (has {len(self_eps)}); regenerate the task set with more episodes (gama data make)"
            )
        order = rng.permutation(len(self_eps))
        n_held = min(len(self_eps) - 1, max(1, round(fraction * len(self_eps))))
        held += [self_eps[i].observations for i in order[:n_held]]
        alignment[task] = ([self_eps[i] for i in sorted(order[n_held:])], expert_eps)
    return replace(task_set, alignment=alignment), np.concatenate(held)
