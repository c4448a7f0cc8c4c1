"""``gama dail``: the alignment- and adaptation-complexity curves (paper, Figures 4 and 5) as one resumable grid.

Two stages, each a :func:`gama.grid.run_grid`: first one GAMA alignment per (pair, N, seed) that a fitted method
needs, saved by :func:`gama.run.align` under ``out/alignments/`` and shared by the problems of one pair
(D-R2R/D-R2P, E-R2R/E-R2P); then one job per (problem, method, N, K, seed): fit the method's policy, score it
on the problem's target tasks (:func:`gama.dail.methods.score`). Every finished job is recorded in
``out/results.json`` (written atomically) before the next, so a rerun of the same command recomputes nothing
finished. ``dail.csv``, ``dail.md`` and one figure per curve are written from it.

Grid points: the alignment curve is (N, K_max) for N in ``alignment_ns`` (GAMA-PA, GAMA-DA, Pretrain); the
adaptation curve is (N_max, K) for K in ``adaptation_ks`` (GAMA-PA, GAMA-DA, Self-Demo, and the transfer
baselines when chosen: SAC on the proxy reward of CCA's, UMA's, IF's, IfO's or GW's state map, and TPIL and SAIL,
SAC on a discriminator's reward under ``adversarial`` (N = 0: they use no alignment task set), each a run of
``rl.steps`` environment steps, checkpointed under ``out/rl/``); the random map is scored at (N_max, K_max), the
two references (uniform-random policy, self expert) and, when chosen, SAC on the true reward once per (problem,
seed). The RL methods are opt-in (not in the default ``methods``): they cost minutes each (docs/dail-baselines.md).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gama import datasets, table1
from gama.baselines import BASELINES
from gama.config import QUICK_GAMA, GamaConfig
from gama.dail.methods import (
    ADVERSARIAL,
    ALIGNED,
    METHODS,
    REFERENCES,
    RL_METHODS,
    SAC_BASELINES,
    TRUTH_PROXY,
    BCSettings,
    eval_seeds,
    method_policy,
    score,
)
from gama.dail.problems import PROBLEMS, get_problem, normalised, sanity_problem
from gama.dail.rl import AdversarialSettings, SACSettings
from gama.demos import TaskSet
from gama.errors import UsageError
from gama.grid import Backend, Job, run_grid
from gama.rundir import atomic_write, run_lock

__all__ = [
    "DailConfig",
    "full_config",
    "quick_config",
    "grid_points",
    "score_key",
    "rl_run_dir",
    "mean_std",
    "run",
    "summarise",
    "write_tables",
    "plot_curves",
    "fit_alignment",
    "fit_and_score",
]

CURVES = {
    "alignment": ("gama-pa", "gama-da", "pretrain"),
    "adaptation": ("gama-pa", "gama-da", "self-demo", *SAC_BASELINES),
}
UNALIGNED = ("self-demo", *ADVERSARIAL)  # adaptation-curve methods without an alignment task set: N = 0
# settings younger than some results files: a file without them has no job that depends on them
NEW_SETTINGS = ("rl", "baselines", "adversarial")


@dataclass(frozen=True)
class DailConfig:
    """What one ``gama dail`` grid fits and scores."""

    problems: tuple[str, ...] = tuple(PROBLEMS)  # names in gama.dail.problems.PROBLEMS
    # names in gama.dail.methods.METHODS (the references always run); the RL methods only when named
    methods: tuple[str, ...] = tuple(m for m in METHODS if m not in RL_METHODS)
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
        if TRUTH_PROXY in self.methods:
            from gama.alignment import has_truth_alignment

            for problem in map(get_problem, self.problems):
                if not has_truth_alignment(problem.pair):
                    raise UsageError(
                        f"methods: {TRUTH_PROXY} needs a pair with an exact ground truth; {problem.name}'s "
                        f"pair {problem.pair} has none: drop {problem.name} or {TRUTH_PROXY}"
                    )
        unknown = [b for b in self.baselines if b not in BASELINES]
        if unknown:
            raise UsageError(f"baselines: unknown baselines {unknown}; choose from: {', '.join(BASELINES)}")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def settings(self) -> dict[str, Any]:
        """What fits and scores depend on: a resumed grid must share them (problems, methods, seeds, N, K may grow)."""
        return {k: v for k, v in self.to_dict().items() if k in ("episodes", "rollouts", "bc", "gama", *NEW_SETTINGS)}


def full_config(**overrides: Any) -> DailConfig:
    """The paper-scale grid: six problems, both curves, 5 seeds, GAMA's per-pair defaults."""
    return DailConfig(**overrides)


def quick_config(**overrides: Any) -> DailConfig:
    """A short grid (about 10 minutes on a 2-core CPU, docs/experiments/command-times.md): D-R2R and D-R2P (one
    shared alignment per N and seed), 2 seeds, N in {2, 12}, K in {1, 5}, 10-episode task sets, short GAMA and
    cloning, 2 scored episodes per task, Table 1's quick baseline fits for the RL methods (when named; their SAC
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
        "baselines": table1.quick_config().hyper,
    }
    return DailConfig(**{**quick, **overrides})


def grid_points(config: DailConfig) -> list[tuple[str, str, int, int, int]]:
    """Every (problem, method, N, K, seed) job of the grid (of ``only_seeds`` where given), references first; N = 0
    or K = 0 where unused."""
    n_max, k_max = max(config.alignment_ns), max(config.adaptation_ks)
    points: dict[tuple[str, int, int], None] = {}
    for method in CURVES["alignment"]:
        for n in config.alignment_ns:
            points[method, n, 0 if method == "pretrain" else k_max] = None
    for method in CURVES["adaptation"]:
        for k in config.adaptation_ks:
            points[method, 0 if method in UNALIGNED else n_max, k] = None
    points["random-map", n_max, k_max] = None
    points["sac-true", 0, 0] = None
    chosen = [(m, 0, 0) for m in REFERENCES] + [p for p in points if p[0] in config.methods]
    seeds = config.only_seeds or range(config.seeds)
    return [(problem, m, n, k, s) for problem in config.problems for s in seeds for m, n, k in chosen]


def score_key(problem: str, method: str, n: int, k: int, seed: int) -> str:
    """The key of one job's score in ``results.json``'s ``"scores"``."""
    return f"{problem} {method} N={n} K={k} seed={seed}"


def rl_run_dir(out: Path, problem: str, method: str, n: int, k: int, seed: int) -> Path:
    """Where one RL job of a grid in ``out`` checkpoints its SAC run (sac-true: under its :func:`sanity_problem`,
    one run for the problems that share it)."""
    problem = sanity_problem(problem) if method == "sac-true" else problem
    return Path(out) / "rl" / f"{problem}-{method}-n{n}-k{k}-seed{seed}"


def _alignment_dir(out: Path, pair: str, n: int, seed: int) -> Path:
    return out / "alignments" / f"{pair}-n{n}-seed{seed}"


@functools.lru_cache(maxsize=4)
def _task_set(pair: str, root: str | None, episodes: int | None, target_episodes: int) -> TaskSet:
    """The pair's task set under ``root``, generated first if there is none (once per process)."""
    if not datasets.task_set_dir(pair, root).exists():
        n = episodes if episodes is not None else datasets.episodes_for_transitions(pair)
        print(f"dail: generating the {pair} task set ({n} episodes per task and side, {target_episodes} per target)")
        return datasets.make_task_set(pair, episodes=n, target_episodes=target_episodes, root=root, progress=False)
    return datasets.load_task_set(pair, root)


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
    )
    return {"seconds": round(time.perf_counter() - started, 1), "gama_loss": alignment.info.get("gama_loss")}


def _random_alignment(task_set: TaskSet, seed: int, config: DailConfig) -> Any:
    """GAMA's maps as initialised (one alignment step, every other stage skipped): the random-map floor."""
    from gama.run import align

    untrained = GamaConfig.for_pair(
        task_set.pair,
        **{**config.gama, "model_steps": 0, "pretrain_steps": 0, "align_steps": 1, "inverse_steps": 0, "restarts": 1},
    )
    return align(task_set, seed=seed, config=untrained, progress=False)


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
    """One job of the second stage: fit ``method`` at (N, K) for ``seed`` and score it on the target tasks (an RL
    method checkpoints its SAC run in ``out/rl/<job>/``, with a progress bar if ``progress``)."""
    from gama.alignment import Alignment

    problem = get_problem(problem_name)
    task_set = _task_set(problem.pair, root, config.episodes, max(config.adaptation_ks))
    started = time.perf_counter()
    alignment = None
    if method in ALIGNED:
        alignment = Alignment.load(_alignment_dir(out, problem.pair, n, seed))
    elif method == "random-map":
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
    )
    result = score(problem, policy_for, eval_seeds(seed, config.rollouts))
    return {**result, "seconds": round(time.perf_counter() - started, 1)}


def _atomic_json(path: Path, obj: Any) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(obj, indent=1)))


def run(
    config: DailConfig, out: Path, root: str | None = None, progress: bool = True, backend: Backend | None = None
) -> dict[str, Any]:
    """Fit and score every job of ``config`` not already in ``out/results.json``; return the results:
    ``{"settings", "alignments": {key: {seconds, gama_loss}}, "scores": {key: {score, return, tasks, seconds}}}``.
    The jobs run on ``backend`` (default: here; see :class:`gama.grid.Backend`)."""
    with run_lock(out):  # one grid process per --out: results.json is read once and rewritten
        path = out / "results.json"
        settings = config.settings()
        fresh = {"settings": settings, "alignments": {}, "scores": {}}
        results = json.loads(path.read_text()) if path.exists() else fresh
        # a file older than the RL methods has no RL job, so any RL settings agree with it: record them
        results["settings"] |= {k: settings[k] for k in NEW_SETTINGS if k not in results["settings"]}
        if results["settings"] != settings:
            raise UsageError(
                f"{path} holds results made with other settings ({results['settings']}, now "
                f"{settings}); choose another --out or delete it"
            )
        for pair in dict.fromkeys(get_problem(p).pair for p in config.problems):  # no alignment of another GamaConfig
            aligned = any(key.startswith(f"{pair} N=") for key in results["alignments"])
            table1.check_gama_config(results, pair, config.gama, path, aligned)
        points = [p for p in grid_points(config) if score_key(*p) not in results["scores"]]
        for pair in dict.fromkeys(get_problem(p[0]).pair for p in points):  # made here, once, before any worker
            _task_set(pair, root, config.episodes, max(config.adaptation_ks))
        needed = dict.fromkeys((get_problem(p).pair, n, s) for p, m, n, _, s in points if m in ALIGNED)
        todo = [a for a in needed if f"{a[0]} N={a[1]} seed={a[2]}" not in results["alignments"]]

        # sac-true is one job per (sanity_problem, seed), its score recorded for every problem that shares it
        runs: dict[Any, str] = {}  # what a job computes -> the first job's key
        sharing: dict[str, list[str]] = {}  # a job's key -> the score keys it fills
        for p in points:
            key = score_key(*p)
            job = runs.setdefault((sanity_problem(p[0]), p[4]) if p[1] == "sac-true" else key, key)
            sharing.setdefault(job, []).append(key)

        def record(store: str):
            def on_done(job: Job, result: dict[str, Any]) -> None:
                for key in sharing.get(job.key, [job.key]):
                    results[store][key] = result
                _atomic_json(path, results)

            return on_done

        _atomic_json(path, results)
        alignments = [
            Job(f"{pair} N={n} seed={s}", fit_alignment, (config, out, root, pair, n, s)) for pair, n, s in todo
        ]
        run_grid(alignments, record("alignments"), backend, progress=progress, desc="dail alignments")
        # a bar per SAC run where the jobs run in this process (several workers' bars would overwrite each other)
        here = progress and (backend is None or (backend.workers == 1 and not backend.ray))
        fit = functools.partial(fit_and_score, progress=True) if here else fit_and_score
        jobs = [Job(score_key(*p), fit, (config, out, root, *p)) for p in points if score_key(*p) in sharing]
        run_grid(jobs, record("scores"), backend, progress=progress, desc="dail methods")
        return results


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and sample standard deviation of the values that are not NaN (0 for one value, NaN for none)."""
    values = [v for v in values if not math.isnan(v)]
    if not values:
        return float("nan"), float("nan")
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def summarise(results: dict[str, Any], config: DailConfig) -> list[dict[str, Any]]:
    """One row per (problem, curve, method, N, K) with results: the raw task score (``score``), the normalised
    score (``norm``: 0 = the uniform-random policy, 1 = the self expert, of the same seed) and the return, each
    mean and sample std over its seeds."""
    scores = results["scores"]
    rows = []
    for problem in config.problems:
        for curve, method, n, k in _curve_points(config):
            got = {
                s: scores[score_key(problem, method, n, k, s)]
                for s in range(config.seeds)
                if score_key(problem, method, n, k, s) in scores
            }
            if not got:
                continue
            norm = []
            for s, r in got.items():
                lo, hi = (scores.get(score_key(problem, m, 0, 0, s)) for m in REFERENCES)
                norm.append(normalised(r["score"], lo["score"], hi["score"]) if lo and hi else float("nan"))
            row = {"problem": problem, "curve": curve, "method": method, "N": n, "K": k, "seeds": len(got)}
            for name, values in (
                ("score", [r["score"] for r in got.values()]),
                ("norm", norm),
                ("return", [r["return"] for r in got.values()]),
            ):
                row[f"{name}_mean"], row[f"{name}_std"] = mean_std(values)
            rows.append(row)
    return rows


def _curve_points(config: DailConfig) -> list[tuple[str, str, int, int]]:
    """(curve, method, N, K) in table order; the references and the random map are the "reference" curve."""
    n_max, k_max = max(config.alignment_ns), max(config.adaptation_ks)
    points = [("reference", m, 0, 0) for m in REFERENCES]
    if "random-map" in config.methods:
        points.append(("reference", "random-map", n_max, k_max))
    if "sac-true" in config.methods:
        points.append(("reference", "sac-true", 0, 0))
    for method in CURVES["alignment"]:
        points += [
            ("alignment", method, n, 0 if method == "pretrain" else k_max)
            for n in config.alignment_ns
            if method in config.methods
        ]
    for method in CURVES["adaptation"]:
        points += [
            ("adaptation", method, 0 if method in UNALIGNED else n_max, k)
            for k in config.adaptation_ks
            if method in config.methods
        ]
    return points


def _curves(config: DailConfig) -> list[str]:
    """The curves that some method of ``config`` is on (a grid of TPIL alone has no alignment curve)."""
    return [curve for curve, methods in CURVES.items() if any(m in config.methods for m in methods)]


def _name(method: str) -> str:
    return {**METHODS, **REFERENCES}[method]


def _cell(row: dict[str, Any] | None) -> str:
    return "pending" if row is None else f"{row['norm_mean']:.2f} ± {row['norm_std']:.2f}"


def format_tables(rows: Sequence[dict[str, Any]], config: DailConfig) -> str:
    """Markdown: the references' raw scores, then each curve's normalised scores (mean ± std over seeds)."""
    cells = {(r["problem"], r["curve"], r["method"], r["N"], r["K"]): r for r in rows}
    n_max, k_max = max(config.alignment_ns), max(config.adaptation_ks)
    refs = [m for m in (*REFERENCES, "random-map", "sac-true") if m in REFERENCES or m in config.methods]
    sac = f", SAC on the true reward ({config.rl.steps} steps)" if "sac-true" in refs else ""
    lines = [
        f"Raw task scores (success rate; write: fraction of vertices), references and the random map at N={n_max}, "
        f"K={k_max}{sac}:",
        "",
        "| problem | " + " | ".join(map(_name, refs)) + " |",
        "|---|" + "---|" * len(refs),
    ]
    for problem in config.problems:
        got = [cells.get((problem, "reference", m, *((n_max, k_max) if m == "random-map" else (0, 0)))) for m in refs]
        lines.append(
            f"| {problem} | "
            + " | ".join("pending" if r is None else f"{r['score_mean']:.3f} ± {r['score_std']:.3f}" for r in got)
            + " |"
        )
    for curve, axis, values in (("alignment", "N", config.alignment_ns), ("adaptation", "K", config.adaptation_ks)):
        if curve not in _curves(config):
            continue
        other = f"K={k_max} target demonstrations" if curve == "alignment" else f"N={n_max} alignment tasks"
        if curve == "adaptation" and any(m in SAC_BASELINES for m in config.methods):
            other += f", SAC for {config.rl.steps} environment steps in the + SAC rows"
        lines += [
            "",
            f"{curve.capitalize()} complexity: normalised score against {axis} ({other}; Pretrain uses "
            "none, Self-Demo, TPIL and SAIL no alignment):",
            "",
            "| problem | method | " + " | ".join(f"{axis}={v}" for v in values) + " |",
            "|---|---|" + "---|" * len(values),
        ]
        for problem in config.problems:
            for method in [m for m in CURVES[curve] if m in config.methods]:
                row = []
                for v in values:
                    n, k = (v, k_max) if curve == "alignment" else (n_max, v)
                    n, k = (n, 0) if method == "pretrain" else (0, k) if method in UNALIGNED else (n, k)
                    row.append(_cell(cells.get((problem, curve, method, n, k))))
                lines.append(f"| {problem} | {_name(method)} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def write_tables(results: dict[str, Any], config: DailConfig, out: Path) -> str:
    """Write ``dail.csv`` (every row of :func:`summarise`) and ``dail.md`` under ``out``; return the Markdown."""
    import csv

    rows = summarise(results, config)

    def write_csv(tmp: Path) -> None:
        with tmp.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if rows else ["problem"])
            writer.writeheader()
            writer.writerows(rows)

    atomic_write(out / "dail.csv", write_csv)
    table = format_tables(rows, config)
    atomic_write(out / "dail.md", lambda tmp: tmp.write_text(table + "\n"))
    return table


def plot_curves(results: dict[str, Any], config: DailConfig, out: Path) -> list[Path]:
    """``dail-alignment.png`` and ``dail-adaptation.png`` under ``out`` (each where a method of the grid is on that
    curve): a panel per problem, the normalised score
    (mean ± std over seeds) of each method against N or K, the random map as a dotted line (SAC on the true reward
    dash-dotted), 0 and 1 marked."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summarise(results, config)
    paths = []
    for curve, axis in (("alignment", "N"), ("adaptation", "K")):
        if curve not in _curves(config):
            continue
        fig, axes = plt.subplots(1, len(config.problems), figsize=(3.4 * len(config.problems), 3.0), squeeze=False)
        for ax, problem in zip(axes[0], config.problems):
            for method in [m for m in CURVES[curve] if m in config.methods]:
                mine = sorted(
                    (r for r in rows if (r["problem"], r["curve"], r["method"]) == (problem, curve, method)),
                    key=lambda r: r[axis],
                )
                if mine:
                    x = [r[axis] for r in mine]
                    mean, std = np.array([r["norm_mean"] for r in mine]), np.array([r["norm_std"] for r in mine])
                    ax.plot(x, mean, marker="o", label=_name(method))
                    ax.fill_between(x, mean - std, mean + std, alpha=0.2)
            for method, style in (("random-map", ":"), ("sac-true", "-.")):
                level = [r for r in rows if (r["problem"], r["method"]) == (problem, method)]
                if level:
                    ax.axhline(level[0]["norm_mean"], color="grey", ls=style, label=_name(method))
            ax.axhline(1.0, color="k", ls="--", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_title(problem, fontsize=10)
            ax.set_xlabel("alignment tasks N" if curve == "alignment" else "target demonstrations K per task")
            ax.set_xscale("log" if curve == "adaptation" else "linear")
            ax.set_xticks(config.alignment_ns if curve == "alignment" else config.adaptation_ks, minor=False)
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        axes[0, 0].set_ylabel("normalised score")
        axes[0, 0].legend(fontsize=7)
        fig.tight_layout()
        path = out / f"dail-{curve}.png"
        atomic_write(path, lambda tmp, fig=fig: fig.savefig(tmp, dpi=110, format="png"))
        plt.close(fig)
        paths.append(path)
    return paths
