"""``gama dail``: the alignment- and adaptation-complexity curves (paper, Figures 4 and 5) as one resumable grid,
a specification of an experiment (:mod:`gama.experiment`).

Two stages of jobs: first one GAMA alignment per (pair, N, seed) that a method needs, saved by
:func:`gama.run.align` under ``out/alignments/`` and shared by the problems of one pair (D-R2R/D-R2P,
E-R2R/E-R2P); then one job per (problem, method, N, K, seed): fit the method's policy and score it on the
problem's target tasks (:func:`gama.dail.methods.score`). Each finished job is recorded in ``out/results.json``
(``"alignments"``, ``"scores"``) at once, so a rerun of the same command recomputes nothing finished.
``dail.csv``, ``dail.md`` and one figure per curve are written from it.

Grid points, from each method's record (:class:`gama.dail.methods.Method`): the alignment curve is (N, K_max) for
N in ``alignment_ns``, the adaptation curve (N_max, K) for K in ``adaptation_ks``, a reference (N_max, K_max),
each with 0 for what the method does not use (Pretrain: K; Self-Demo, TPIL, SAIL: N; the references: both). The
SAC methods are opt-in (not in the default ``methods``): each is a run of ``rl.steps`` environment steps,
checkpointed under ``out/rl/``, minutes each (docs/dail-baselines.md).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from gama import experiment
from gama.baselines import BASELINES, QUICK_HYPER
from gama.config import QUICK_GAMA, GamaConfig
from gama.dail.methods import METHODS, BCSettings, Method, eval_seeds, method_policy, score
from gama.dail.problems import PROBLEMS, get_problem, sanity_problem
from gama.dail.rl import AdversarialSettings, SACSettings
from gama.demos import TaskSet
from gama.devices import resolve_device
from gama.errors import UsageError
from gama.jobs import Backend, Job, in_this_process

__all__ = [
    "DailConfig",
    "full_config",
    "quick_config",
    "chosen_methods",
    "curve_points",
    "grid_points",
    "score_key",
    "rl_run_dir",
    "run",
    "fit_alignment",
    "fit_and_score",
]


@dataclass(frozen=True)
class DailConfig:
    """What one ``gama dail`` grid fits and scores."""

    problems: tuple[str, ...] = tuple(PROBLEMS)  # names in gama.dail.problems.PROBLEMS
    # names in gama.dail.methods.METHODS (the references always run); the SAC methods only when named
    methods: tuple[str, ...] = tuple(m.name for m in METHODS.values() if not (m.sac or m.always))
    seeds: int = 5  # grid seeds 0..seeds-1: alignment, cloning and scored episodes all follow the seed
    only_seeds: tuple[int, ...] = ()  # the seeds of 0..seeds-1 this run computes (empty: all); tables show every one
    alignment_ns: tuple[int, ...] = (1, 2, 4, 8, 12)  # N of the alignment curve; the largest is the adaptation's N
    adaptation_ks: tuple[int, ...] = (1, 2, 5, 10, 25, 50)  # K of the adaptation curve; the largest is "ample"
    episodes: int | None = None  # alignment demos per task and side for a task set made here (None: ~1e5 steps)
    rollouts: int = 5  # scored episodes per target task and seed (the released code's 5)
    bc: BCSettings = field(default_factory=BCSettings)  # behavioural cloning of every fitted policy
    gama: dict[str, Any] = field(default_factory=dict)  # GamaConfig overrides for the alignments
    rl: SACSettings = field(default_factory=SACSettings)  # every RL method's SAC run: budget and hyper-parameters
    baselines: dict[str, dict[str, Any]] = field(default_factory=dict)  # baseline -> fit keyword arguments (RL methods)
    adversarial: AdversarialSettings = field(default_factory=AdversarialSettings)  # TPIL's and SAIL's discriminator
    device: str | None = None  # where GAMA, cloning and SAC train (gama.devices; None: CUDA if torch sees one)

    def __post_init__(self) -> None:
        for name in self.problems:
            get_problem(name)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise UsageError(f"unknown methods {unknown}; choose from: {', '.join(METHODS)}")
        if (
            not self.problems
            or self.seeds < 1
            or self.rollouts < 1
            or (self.episodes is not None and self.episodes < 1)
        ):
            raise UsageError("a grid needs at least one problem, seed, rollout and alignment episode")
        if not self.alignment_ns or not self.adaptation_ks or min(self.adaptation_ks) < 1:
            raise UsageError(f"N and K values must be >= 1, got {self.alignment_ns} and {self.adaptation_ks}")
        for name in self.problems:
            get_problem(name).alignment_tasks(max(self.alignment_ns))  # an N out of range fails here
        orders = {}
        for problem in map(get_problem, self.problems):  # one alignment per (pair, N, seed) needs one order
            if orders.setdefault(problem.pair, problem.alignment_order) != problem.alignment_order:
                raise UsageError(f"problems of pair {problem.pair!r} take their alignment tasks in different orders")
        object.__setattr__(self, "alignment_ns", tuple(sorted(set(self.alignment_ns))))
        object.__setattr__(self, "adaptation_ks", tuple(sorted(set(self.adaptation_ks))))
        outside = [s for s in self.only_seeds if not 0 <= s < self.seeds]
        if outside:
            raise UsageError(
                f"--only-seeds {outside}: the grid's seeds are 0..{self.seeds - 1}; raise --seeds to "
                f"{max(outside) + 1} or drop them"
            )
        object.__setattr__(self, "only_seeds", tuple(sorted(set(self.only_seeds))))
        GamaConfig(**self.gama)  # a bad override fails here
        for method in (m for m in self.methods if METHODS[m].state_map == "exact"):
            from gama.alignment import has_truth_alignment

            for problem in map(get_problem, self.problems):
                if not has_truth_alignment(problem.pair):
                    raise UsageError(
                        f"methods: {method} needs a pair with an exact ground truth; {problem.name}'s "
                        f"pair {problem.pair} has none: drop {problem.name} or {method}"
                    )
        unknown = [b for b in self.baselines if b not in BASELINES]
        if unknown:
            raise UsageError(f"baselines: unknown baselines {unknown}; choose from: {', '.join(BASELINES)}")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def settings(self) -> dict[str, Any]:
        """What fits and scores depend on: a resumed grid must share them (problems, methods, seeds, N, K may grow)."""
        fitting = ("episodes", "rollouts", "bc", "gama", "rl", "baselines", "adversarial")
        return {k: v for k, v in self.to_dict().items() if k in fitting}


def full_config(**overrides: Any) -> DailConfig:
    """The paper-scale grid: six problems, both curves, 5 seeds, GAMA's per-pair defaults."""
    return DailConfig(**overrides)


def quick_config(**overrides: Any) -> DailConfig:
    """A short grid (about 10 minutes on a 2-core CPU, docs/experiments/command-times.md): D-R2R and D-R2P (one
    shared alignment per N and seed), 2 seeds, N in {2, 12}, K in {1, 5}, 10-episode task sets, short GAMA and
    cloning, 2 scored episodes per task, Table 1's quick baseline fits for the SAC methods (when named; their SAC
    budget is the default's)."""
    quick = {
        "problems": ("D-R2R", "D-R2P"),
        "seeds": 2,
        "alignment_ns": (2, 12),
        "adaptation_ks": (1, 5),
        "episodes": 10,
        "rollouts": 2,
        "bc": BCSettings(steps=1000, hidden=(64, 64)),
        "gama": dict(QUICK_GAMA),
        "baselines": QUICK_HYPER,
    }
    return DailConfig(**{**quick, **overrides})


def chosen_methods(config: DailConfig) -> list[Method]:
    """The methods a grid scores: the references and those named, in :data:`METHODS`'s order."""
    return [m for m in METHODS.values() if m.always or m.name in config.methods]


def curve_points(config: DailConfig) -> list[tuple[str, str, int, int]]:
    """(curve, method, N, K) of every method of ``config`` on every curve it joins, in table order: the reference
    points at (N_max, K_max), the alignment curve at each N with K_max, the adaptation curve at each K with N_max
    (each method's unused N or K is 0)."""
    n_max, k_max = max(config.alignment_ns), max(config.adaptation_ks)
    at = {
        "reference": [(n_max, k_max)],
        "alignment": [(n, k_max) for n in config.alignment_ns],
        "adaptation": [(n_max, k) for k in config.adaptation_ks],
    }
    return [
        (curve, m.name, *m.point(n, k))
        for curve in at
        for m in chosen_methods(config)
        if curve in m.curves
        for n, k in at[curve]
    ]


def grid_points(config: DailConfig) -> list[tuple[str, str, int, int, int]]:
    """Every (problem, method, N, K, seed) job of the grid (of ``only_seeds`` where given), references first; N = 0
    or K = 0 where unused."""
    points = dict.fromkeys((method, n, k) for _, method, n, k in curve_points(config))
    seeds = config.only_seeds or range(config.seeds)
    return [(problem, m, n, k, s) for problem in config.problems for s in seeds for m, n, k in points]


def score_key(problem: str, method: str, n: int, k: int, seed: int) -> str:
    """The key of one job's score in ``results.json``'s ``"scores"``."""
    return f"{problem} {method} N={n} K={k} seed={seed}"


def _alignment_key(pair: str, n: int, seed: int) -> str:
    """The key of one GAMA alignment's record in ``results.json``'s ``"alignments"``."""
    return f"{pair} N={n} seed={seed}"


def rl_run_dir(out: Path, problem: str, method: str, n: int, k: int, seed: int) -> Path:
    """Where one SAC job of a grid in ``out`` checkpoints its run (a method run once per sanity problem: under its
    :func:`sanity_problem`, one run for the problems that share it)."""
    problem = sanity_problem(problem) if METHODS[method].per_sanity_problem else problem
    return Path(out) / "rl" / f"{problem}-{method}-n{n}-k{k}-seed{seed}"


def _alignment_dir(out: Path, pair: str, n: int, seed: int) -> Path:
    return out / "alignments" / f"{pair}-n{n}-seed{seed}"


@functools.lru_cache(maxsize=4)
def _task_set(pair: str, root: str | None, episodes: int | None, target_episodes: int) -> TaskSet:
    """The pair's task set under ``root``, generated first if there is none (once per process)."""
    return experiment.task_set(pair, root, episodes, False, "dail", target_episodes)


def _restricted(task_set: TaskSet, tasks: Sequence[str]) -> TaskSet:
    missing = [t for t in tasks if t not in task_set.alignment]
    if missing:
        raise UsageError(
            f"the {task_set.pair} task set has no alignment task {missing[0]!r}; regenerate it with all "
            f"12 (gama data make {task_set.pair} --force)"
        )
    return replace(task_set, alignment={t: task_set.alignment[t] for t in tasks})


def fit_alignment(config: DailConfig, out: Path, root: str | None, pair: str, n: int, seed: int) -> dict[str, Any]:
    """One job of the first stage: GAMA on the first ``n`` alignment tasks of ``pair``'s problems."""
    from gama.run import align  # torch, only in the jobs

    order = next(get_problem(p).alignment_order for p in config.problems if get_problem(p).pair == pair)
    task_set = _task_set(pair, root, config.episodes, max(config.adaptation_ks))
    started = time.perf_counter()
    alignment = align(
        _restricted(task_set, order[:n]),
        seed=seed,
        config=GamaConfig.for_pair(pair, **config.gama),
        out=_alignment_dir(out, pair, n, seed),
        progress=False,
        device=config.device,
    )
    seconds = round(time.perf_counter() - started, 1)
    return {"seconds": seconds, "gama_loss": alignment.info.get("gama_loss"), "device": alignment.info["device"]}


def _random_alignment(task_set: TaskSet, seed: int, config: DailConfig) -> Any:
    """GAMA's maps as initialised (one alignment step, every other stage skipped): the random-map floor."""
    from gama.run import align

    untrained = GamaConfig.for_pair(
        task_set.pair,
        **{**config.gama, "model_steps": 0, "pretrain_steps": 0, "align_steps": 1, "inverse_steps": 0, "restarts": 1},
    )
    return align(task_set, seed=seed, config=untrained, progress=False, device=config.device)


def fit_and_score(
    config: DailConfig,
    out: Path,
    root: str | None,
    problem_name: str,
    method: str,
    n: int,
    k: int,
    seed: int,
    progress: bool = False,
) -> dict[str, Any]:
    """One job of the second stage: fit ``method`` at (N, K) for ``seed`` and score it on the target tasks (a SAC
    method checkpoints its run in ``out/rl/<job>/``, with a progress bar if ``progress``)."""
    from gama.alignment import Alignment

    problem = get_problem(problem_name)
    task_set = _task_set(problem.pair, root, config.episodes, max(config.adaptation_ks))
    started = time.perf_counter()
    alignment = None
    if METHODS[method].state_map == "gama":
        alignment = Alignment.load(_alignment_dir(out, problem.pair, n, seed))
    elif METHODS[method].state_map == "untrained":
        alignment = _random_alignment(_restricted(task_set, problem.alignment_tasks(n)), seed, config)
    policy_for = method_policy(
        method,
        problem,
        task_set,
        alignment,
        n,
        k,
        seed,
        config.bc,
        rl=config.rl,
        run_dir=rl_run_dir(out, problem_name, method, n, k, seed),
        hyper=config.baselines,
        progress=progress,
        adversarial=config.adversarial,
        device=config.device,
    )
    result = score(problem, policy_for, eval_seeds(seed, config.rollouts))
    seconds = round(time.perf_counter() - started, 1)
    return {**result, "seconds": seconds, "device": str(resolve_device(config.device))}


def run(
    config: DailConfig, out: Path, root: str | None = None, progress: bool = True, backend: Backend | None = None
) -> dict[str, Any]:
    """Fit and score every job of ``config`` not already in ``out/results.json``; return the results:
    ``{"settings", "gama_config", "alignments": {key: {seconds, gama_loss}}, "scores": {key: {score, return, tasks,
    seconds}}}``. The jobs run on ``backend`` (default: here; see :class:`gama.jobs.Backend`)."""
    with experiment.open_results(out, config.settings(), ("alignments", "scores")) as results:
        done = results.data["scores"]
        for pair in dict.fromkeys(get_problem(p).pair for p in config.problems):  # no alignment of another GamaConfig
            aligned = any(key.startswith(f"{pair} N=") for key in results.data["alignments"])
            results.record_gama_config(pair, config.gama, aligned)
        points = [p for p in grid_points(config) if score_key(*p) not in done]
        for pair in dict.fromkeys(get_problem(p[0]).pair for p in points):  # made here, once, before any worker
            _task_set(pair, root, config.episodes, max(config.adaptation_ks))
        needed = dict.fromkeys(
            (get_problem(p).pair, n, s) for p, m, n, _, s in points if METHODS[m].state_map == "gama"
        )
        alignments = [Job(_alignment_key(*a), fit_alignment, (config, out, root, *a)) for a in needed]
        results.run_stage("alignments", alignments, backend, progress, "dail alignments")

        # a method run once per sanity problem is one job per (sanity_problem, seed), recorded for every problem
        runs: dict[Any, str] = {}  # what a job computes -> the first job's key
        fills: dict[str, list[str]] = {}  # a job's key -> the score keys it fills
        for p in points:
            key = score_key(*p)
            job = runs.setdefault((sanity_problem(p[0]), *p[1:]) if METHODS[p[1]].per_sanity_problem else key, key)
            fills.setdefault(job, []).append(key)
        here = progress and in_this_process(backend)  # a bar per SAC run only where the jobs run in this process
        fit = functools.partial(fit_and_score, progress=True) if here else fit_and_score
        jobs = [Job(key, fit, (config, out, root, *p)) for p in points if (key := score_key(*p)) in fills]
        results.run_stage("scores", jobs, backend, progress, "dail methods", fills)
        return results.data
