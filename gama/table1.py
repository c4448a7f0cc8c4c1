"""``gama table1``: the paper's Table 1 (MDP alignment performance) and its Figure 3-style state-map plots.

For each pair and seed, the self episodes of every alignment task are split (a fifth held out, at
least one), GAMA (:func:`gama.run.align`) and every baseline (:mod:`gama.baselines`) are fitted on the
rest, and each learned state map is scored by Table 1's metric (:func:`gama.metrics.state_map_error`:
mean l2 distance to the ground truth on its covered dims) on two sets of states no fit has seen: the
self expert's own rollouts (:func:`gama.metrics.expert_states`, the table's main row, as ``gama
evaluate``) and the held-out demonstrations (the demonstrator's noise, effort, decision period and
warm-up reach more of the state space, so this row is harder).
This module is Table 1's specification of an experiment (:mod:`gama.experiment`): one stage of (pair, method,
seed) fits, each recorded in ``results.json``'s ``"fits"`` under :func:`fit_key` as soon as it finishes, so an
interrupted run picks up where it stopped; ``table1.csv``, ``table1.md`` and ``table1-maps.png`` are written
from it at the end.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gama import experiment
from gama.baselines import QUICK_HYPER
from gama.config import QUICK_GAMA, GamaConfig
from gama.demos import held_out_split
from gama.devices import resolve_device
from gama.domains import get_domain, get_pair
from gama.errors import UsageError
from gama.jobs import Backend, Job, in_this_process
from gama.rundir import atomic_write

__all__ = [
    "PAPER",
    "PAIRS",
    "ALIGNERS",
    "Table1Config",
    "quick_config",
    "full_config",
    "fit_key",
    "run",
    "summarise",
    "write_tables",
    "plot_learned_against_truth",
    "fit_and_score",
]

# The paper's Table 1 (mean +- std over 5 seeds; ">100" where it gives no number). Its reach2<->reach2-tp row
# does not say which third-person variant it used; it is shown beside both.
PAPER: dict[str, dict[str, str]] = {
    "pen-pen": {
        "gama": "0.057 ± 0.017",
        "cca": "0.72 ± 0.25",
        "uma": ">100",
        "if": "2.50 ± 1.08",
        "ifo": "2.24 ± 0.82",
        "random": ">100",
    },
    "pen-cart": {
        "gama": "0.178 ± 0.051",
        "cca": "3.92 ± 3.77",
        "uma": ">100",
        "if": "1.62 ± 0.52",
        "ifo": "3.31 ± 1.2",
        "random": ">100",
    },
    "reach2-reach2tp": {
        "gama": "0.092 ± 0.043",
        "cca": "10.14 ± 5.31",
        "uma": ">100",
        "if": "12.41 ± 3.12",
        "ifo": "5.12 ± 2.41",
        "random": ">100",
    },
}
PAPER_ROW = {
    "pen-pen": "pen-pen",
    "pen-cart": "pen-cart",
    "reach2-reach2tp1": "reach2-reach2tp",
    "reach2-reach2tp2": "reach2-reach2tp",
}

# Table 1's pairs; reach2<->reach2-tp is the 180-degree variant (the one the released code had).
PAIRS: tuple[str, ...] = ("pen-pen", "pen-cart", "reach2-reach2tp2")
# The state-map learners the table compares: GAMA and the baselines (gama.baselines), name -> label.
ALIGNERS: dict[str, str] = {
    "gama": "GAMA",
    "cca": "CCA",
    "uma": "UMA",
    "if": "IF",
    "ifo": "IfO",
    "random": "Random",
    "gw": "GW (not in paper)",
}
FIGURE_ALIGNERS: tuple[str, ...] = ("gama", "cca", "if")  # as the paper's Figure 3
# What one fit records, and the suffix of its columns in summarise's rows: the error on the expert's rollouts, the
# same against the nearest of the ground truth and its symmetries, and on the held-out demonstrations.
ERRORS = {"error": "", "error_up_to_symmetry": "_sym", "error_held_out": "_held"}


@dataclass(frozen=True)
class Table1Config:
    """What a Table 1 run fits: pairs, seeds, methods, GAMA's config and each baseline's hyper-parameters.

    ``episodes`` is per task and side for a task set this run has to generate (an existing one is used as is).
    """

    pairs: tuple[str, ...] = PAIRS
    seeds: int = 5
    methods: tuple[str, ...] = tuple(ALIGNERS)
    gama: dict[str, Any] = field(default_factory=dict)  # GamaConfig overrides
    hyper: dict[str, dict[str, Any]] = field(default_factory=dict)  # baseline name -> fit keyword arguments
    episodes: int | None = None  # None: about 1e5 transitions per domain (gama.datasets.episodes_for_transitions)
    eval_episodes: int = 5  # expert rollouts per alignment task for the main row (gama.metrics.expert_states)
    device: str | None = None  # where GAMA trains (gama.devices; None: CUDA if torch sees one); not a setting

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in ALIGNERS]
        if unknown:
            raise UsageError(f"unknown methods {unknown}; choose from: {', '.join(ALIGNERS)}")
        if self.seeds < 1 or self.eval_episodes < 1:
            raise UsageError(f"seeds and eval_episodes must be >= 1, got {self.seeds} and {self.eval_episodes}")
        if not self.pairs:
            raise UsageError("pairs must name at least one pair")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def settings(self) -> dict[str, Any]:
        """What the fits depend on: a resumed run must share them (pairs, methods and seeds may grow)."""
        return {k: v for k, v in self.to_dict().items() if k in ("gama", "hyper", "episodes", "eval_episodes")}


def full_config(**overrides: Any) -> Table1Config:
    """The paper-scale run: GAMA's defaults except that f^-1 (not scored here) is not trained."""
    return Table1Config(**{"gama": {"inverse_steps": 0}, **overrides})


def quick_config(**overrides: Any) -> Table1Config:
    """A short run (about 15 minutes on a 2-core CPU, docs/experiments/command-times.md): 2 seeds, the quick task
    sets, short GAMA (one restart, one-step discriminators) and neural-baseline training."""
    quick = {"seeds": 2, "episodes": 10, "gama": {**QUICK_GAMA, "inverse_steps": 0}, "hyper": QUICK_HYPER}
    return Table1Config(**{**quick, **overrides})


def fit_key(pair: str, method: str, seed: int) -> str:
    """The key of one fit's errors in ``results.json``'s ``"fits"``."""
    return f"{pair} {method} seed={seed}"


def _fitter(method: str, config: Table1Config, run_dir: Path, progress: bool) -> Callable[[Any, int], Any]:
    """``fit(task_set, seed) -> state map`` for a method of the table."""
    if method == "gama":
        from gama.run import align  # torch, only when GAMA is fitted

        def fit_gama(task_set: Any, seed: int) -> Any:
            return align(
                task_set,
                seed=seed,
                config=GamaConfig.for_pair(task_set.pair, **config.gama),
                out=run_dir / "gama" / f"{task_set.pair}-seed{seed}",
                progress=progress,
                device=config.device,
            )

        return fit_gama
    from gama.baselines import fitter

    fit, hyper = fitter(method), config.hyper.get(method, {})
    return lambda task_set, seed: fit(task_set, np.random.default_rng([seed, 1]), **hyper)


def run(
    config: Table1Config,
    out: Path,
    root: str | None = None,
    progress: bool = True,
    backend: Backend | None = None,
) -> dict[str, Any]:
    """Fit and score every (pair, method, seed) of ``config`` not already in ``out/results.json``; return the
    results: ``{"settings", "gama_config", "data": {pair: {...}}, "fits": {fit_key: {error, error_up_to_symmetry,
    error_held_out}}}``: the error on the expert's rollouts, the same against the nearest of the ground truth and
    its symmetries, and the error on the held-out demonstrations. Pairs, methods and seeds may be added between
    runs into the same ``out``; the fitting settings may not, and a second process into the same ``out`` is refused
    while one runs. The fits run on ``backend`` (default: here; see :class:`gama.jobs.Backend`); each finished one
    is saved at once, and the numbers do not depend on where.

    Seed 0's predictions on the expert's rollouts by :data:`FIGURE_ALIGNERS` are kept in ``out/maps/`` for
    :func:`plot_learned_against_truth`.
    """
    with experiment.open_results(out, config.settings(), ("data", "fits")) as results:
        (out / "maps").mkdir(exist_ok=True)
        fits = results.data["fits"]
        if "gama" in config.methods:
            for pair in config.pairs:
                results.record_gama_config(pair, config.gama, any(k.startswith(f"{pair} gama seed=") for k in fits))
        here = progress and in_this_process(backend)  # a bar per fit only in this process
        jobs = [
            Job(fit_key(p, m, s), fit_and_score, (config, out, root, p, m, s, here))
            for p in config.pairs
            for m in config.methods
            for s in range(config.seeds)
        ]
        for pair in dict.fromkeys(job.args[3] for job in jobs if job.key not in fits):  # once, before any worker
            ts = experiment.task_set(pair, root, config.episodes, progress, "table1")
            results.data["data"][pair] = {
                "tasks": len(ts.alignment),
                "self_episodes": sum(len(x) for x, _ in ts.alignment.values()),
                "expert_episodes": sum(len(y) for _, y in ts.alignment.values()),
                "self_transitions": sum(len(e) for x, _ in ts.alignment.values() for e in x),
            }
        results.run_stage("fits", jobs, backend, progress, "table1")
        return results.data


@functools.lru_cache(maxsize=8)
def _scoring_data(pair: str, root: str | None, episodes: int | None, eval_episodes: int) -> tuple[Any, np.ndarray]:
    """The pair's task set and the expert-rollout states its maps are scored on (once per process)."""
    from gama.metrics import expert_states

    task_set = experiment.task_set(pair, root, episodes, False, "table1")
    return task_set, expert_states(pair, list(task_set.alignment), eval_episodes)


def fit_and_score(
    config: Table1Config, out: Path, root: str | None, pair: str, method: str, seed: int, progress: bool = False
) -> dict[str, float]:
    """One job of Table 1: fit ``method`` on ``pair``'s training split for ``seed`` and score its state map on the
    expert's rollouts (``error``, and ``error_up_to_symmetry``) and on the held-out demonstrations; ``device``: where
    it trained (the baselines on the CPU)."""
    from gama.metrics import state_map_error

    task_set, eval_states = _scoring_data(
        pair, None if root is None else str(root), config.episodes, config.eval_episodes
    )
    train_set, held_out = held_out_split(task_set, np.random.default_rng([seed, 0]))
    state_map = _fitter(method, config, out, progress)(train_set, seed)
    errors = {
        key: state_map_error(state_map.map_states, pair, states, up_to_symmetry=up_to_symmetry)
        for key, states, up_to_symmetry in (
            ("error", eval_states, False),
            ("error_up_to_symmetry", eval_states, True),
            ("error_held_out", held_out, False),
        )
    }
    if seed == 0 and method in FIGURE_ALIGNERS:
        predicted = state_map.map_states(eval_states)

        def write(tmp: Path) -> None:
            with tmp.open("wb") as handle:
                np.savez(handle, obs=eval_states, predicted=predicted)

        atomic_write(out / "maps" / f"{pair}-{method}.npz", write)
    return {**errors, "device": str(resolve_device(config.device)) if method == "gama" else "cpu"}


def summarise(results: dict[str, Any], config: Table1Config) -> list[dict[str, Any]]:
    """One row per (pair, method) of ``config`` with results: mean and sample std of the error over its seeds
    (``mean``, ``std``; ``mean_sym``, ``std_sym`` up to the pair's symmetries; ``mean_held``, ``std_held`` on
    the held-out demonstrations), the number of seeds and the paper's entry."""
    rows = []
    for pair in config.pairs:
        for method in config.methods:
            got = [results["fits"].get(fit_key(pair, method, s)) for s in range(config.seeds)]
            got = [fit for fit in got if fit is not None]
            if not got:
                continue
            row: dict[str, Any] = {"pair": pair, "method": method}
            for key, suffix in ERRORS.items():
                row[f"mean{suffix}"], row[f"std{suffix}"] = experiment.mean_std(
                    [fit[key] for fit in got], drop_nan=False
                )
            paper = PAPER.get(PAPER_ROW.get(pair, ""), {}).get(method, "")
            rows.append({**row, "seeds": len(got), "paper": paper})
    return rows


def _cell(row: dict[str, Any], suffix: str = "") -> str:
    return f"{row['mean' + suffix]:.3g} ± {row['std' + suffix]:.2g}"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The table as Markdown: per pair, measured mean ± std on the expert's rollouts, the same up to the mirror
    where the pair has one, on the held-out demonstrations, and the paper's numbers."""

    methods = [m for m in ALIGNERS if any(r["method"] == m for r in rows)]
    pairs = list(dict.fromkeys(r["pair"] for r in rows))
    cells = {(r["pair"], r["method"]): r for r in rows}
    lines = ["| pair | | " + " | ".join(ALIGNERS[m] for m in methods) + " |", "|---|---|" + "---|" * len(methods)]
    for pair in pairs:
        seeds = max(cells[pair, m]["seeds"] for m in methods if (pair, m) in cells)
        measured = [_cell(cells[pair, m]) if (pair, m) in cells else "pending" for m in methods]
        paper = [cells[pair, m]["paper"] if (pair, m) in cells else "" for m in methods]
        lines.append(
            f"| {pair} | expert rollouts ({seeds} seed{'' if seeds == 1 else 's'}) | " + " | ".join(measured) + " |"
        )
        extra = [("_sym", "up to the mirror")] if get_pair(pair).ground_truth.symmetries else []
        for suffix, label in [*extra, ("_held", "held-out demonstrations")]:
            cells_row = [_cell(cells[pair, m], suffix) if (pair, m) in cells else "pending" for m in methods]
            lines.append(f"| | {label} | " + " | ".join(cells_row) + " |")
        lines.append("| | paper | " + " | ".join(p or "n/a" for p in paper) + " |")
    return "\n".join(lines)


def write_tables(results: dict[str, Any], config: Table1Config, out: Path) -> str:
    """Write ``table1.csv`` (the rows of :func:`summarise`) and ``table1.md`` under ``out``; return the Markdown."""
    rows = summarise(results, config)
    table = format_table(rows)
    experiment.write_report(out, "table1", rows, table)
    return table


def plot_learned_against_truth(out: Path, pairs: Sequence[str], path: Path, max_points: int = 1500) -> Path | None:
    """Figure 3's numeric counterpart: per pair (row) and method (column), each covered dim's learned map against
    the ground truth on the expert's rollouts (seed 0), both in units of that dim's ground-truth standard deviation
    so that angles and velocities share the axes; predictions beyond 3 units past the truth's range are drawn on
    the frame edge. Returns the figure path, or None when no saved predictions exist."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def saved(pair: str, method: str) -> Path:
        return out / "maps" / f"{pair}-{method}.npz"

    pairs = [p for p in pairs if any(saved(p, m).exists() for m in FIGURE_ALIGNERS)]
    methods = [m for m in FIGURE_ALIGNERS if any(saved(p, m).exists() for p in pairs)]
    if not pairs:
        return None
    fig, axes = plt.subplots(len(pairs), len(methods), figsize=(3.2 * len(methods), 3.1 * len(pairs)), squeeze=False)
    rng = np.random.default_rng(0)
    for row, pair in enumerate(pairs):
        truth = get_pair(pair).ground_truth
        labels = get_domain(get_pair(pair).expert_domain).observation_labels
        for col, method in enumerate(methods):
            ax = axes[row, col]
            if not saved(pair, method).exists():
                ax.set_axis_off()
                continue
            maps = np.load(saved(pair, method))
            keep = rng.permutation(len(maps["obs"]))[:max_points]
            true = truth.state_map(maps["obs"][keep])
            predicted = maps["predicted"][keep][:, list(truth.state_dims)]
            mean, std = true.mean(axis=0), np.maximum(true.std(axis=0), 1e-8)
            true, predicted = (true - mean) / std, (predicted - mean) / std
            low, high = true.min() - 3.0, true.max() + 3.0
            for k, dim in enumerate(truth.state_dims):
                label = labels[dim] if dim < len(labels) else f"dim {dim}"
                ax.scatter(true[:, k], np.clip(predicted[:, k], low, high), s=2, alpha=0.35, label=label)
            ax.plot([low + 3, high - 3], [low + 3, high - 3], "k--", lw=0.8)
            ax.set_ylim(low - 0.2, high + 0.2)
            ax.set_title(f"{pair}: {ALIGNERS[method]}", fontsize=9)
            if col == 0:
                ax.set_ylabel("learned map (truth std units)", fontsize=8)
            if row == len(pairs) - 1:
                ax.set_xlabel("ground truth (std units)", fontsize=8)
        axes[row, 0].legend(fontsize=6, markerscale=3, loc="upper left")
    fig.tight_layout()
    return experiment.save_figure(fig, path)
