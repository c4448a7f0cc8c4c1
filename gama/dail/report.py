"""The DAIL grid's results (:mod:`gama.dail.curves`) as tables and figures: one row per (problem, curve, method,
N, K) with the raw and the normalised score (0 = the uniform-random policy, 1 = the self expert, of the same seed),
``dail.csv``, ``dail.md`` and a figure per complexity curve (paper, Figures 4 and 5)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gama import experiment
from gama.dail.curves import DailConfig, chosen_methods, curve_points, score_key
from gama.dail.methods import METHODS, Method
from gama.dail.problems import normalised

__all__ = ["summarise", "format_tables", "write_tables", "plot_curves"]


def summarise(results: dict[str, Any], config: DailConfig) -> list[dict[str, Any]]:
    """One row per (problem, curve, method, N, K) with results: the raw task score (``score``), the normalised
    score (``norm``: 0 = the uniform-random policy, 1 = the self expert, of the same seed) and the return, each
    mean and sample std over its seeds."""
    scores = results["scores"]
    rows = []
    for problem in config.problems:
        for curve, method, n, k in curve_points(config):
            got = {
                s: scores[score_key(problem, method, n, k, s)]
                for s in range(config.seeds)
                if score_key(problem, method, n, k, s) in scores
            }
            if not got:
                continue
            norm = []
            for s, r in got.items():
                lo, hi = (scores.get(score_key(problem, m, 0, 0, s)) for m in ("random-policy", "self-expert"))
                norm.append(normalised(r["score"], lo["score"], hi["score"]) if lo and hi else float("nan"))
            row = {"problem": problem, "curve": curve, "method": method, "N": n, "K": k, "seeds": len(got)}
            for name, values in (
                ("score", [r["score"] for r in got.values()]),
                ("norm", norm),
                ("return", [r["return"] for r in got.values()]),
            ):
                row[f"{name}_mean"], row[f"{name}_std"] = experiment.mean_std(values)
            rows.append(row)
    return rows


def _on(curve: str, config: DailConfig) -> list[Method]:
    """The methods of ``config`` on ``curve`` (a grid of TPIL alone has no alignment curve)."""
    return [m for m in chosen_methods(config) if curve in m.curves]


def _cell(row: dict[str, Any] | None) -> str:
    return "pending" if row is None else f"{row['norm_mean']:.2f} ± {row['norm_std']:.2f}"


def format_tables(rows: Sequence[dict[str, Any]], config: DailConfig) -> str:
    """Markdown: the references' raw scores, then each curve's normalised scores (mean ± std over seeds)."""
    cells = {(r["problem"], r["curve"], r["method"], r["N"], r["K"]): r for r in rows}
    n_max, k_max = max(config.alignment_ns), max(config.adaptation_ks)
    refs = _on("reference", config)
    sac = f", SAC on the true reward ({config.rl.steps} steps)" if "sac-true" in config.methods else ""
    lines = [
        f"Raw task scores (success rate; write: fraction of vertices), references and the random map at N={n_max}, "
        f"K={k_max}{sac}:",
        "",
        "| problem | " + " | ".join(m.label for m in refs) + " |",
        "|---|" + "---|" * len(refs),
    ]
    for problem in config.problems:
        got = [cells.get((problem, "reference", m.name, *m.point(n_max, k_max))) for m in refs]
        lines.append(
            f"| {problem} | "
            + " | ".join("pending" if r is None else f"{r['score_mean']:.3f} ± {r['score_std']:.3f}" for r in got)
            + " |"
        )
    for curve, axis, values in (("alignment", "N", config.alignment_ns), ("adaptation", "K", config.adaptation_ks)):
        if not _on(curve, config):
            continue
        other = f"K={k_max} target demonstrations" if curve == "alignment" else f"N={n_max} alignment tasks"
        if curve == "adaptation" and any(m.sac for m in _on(curve, config)):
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
            for m in _on(curve, config):
                points = [m.point(v, k_max) if curve == "alignment" else m.point(n_max, v) for v in values]
                row = [_cell(cells.get((problem, curve, m.name, n, k))) for n, k in points]
                lines.append(f"| {problem} | {m.label} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def write_tables(results: dict[str, Any], config: DailConfig, out: Path) -> str:
    """Write ``dail.csv`` (every row of :func:`summarise`) and ``dail.md`` under ``out``; return the Markdown."""
    rows = summarise(results, config)
    table = format_tables(rows, config)
    experiment.write_report(out, "dail", rows, table)
    return table


def plot_curves(results: dict[str, Any], config: DailConfig, out: Path) -> list[Path]:
    """``dail-alignment.png`` and ``dail-adaptation.png`` under ``out`` (each where a method of the grid is on that
    curve): a panel per problem, the normalised score (mean ± std over seeds) of each method against N or K, the
    random map as a dotted line (SAC on the true reward dash-dotted), 0 and 1 marked."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summarise(results, config)
    paths = []
    for curve, axis in (("alignment", "N"), ("adaptation", "K")):
        if not _on(curve, config):
            continue
        fig, axes = plt.subplots(1, len(config.problems), figsize=(3.4 * len(config.problems), 3.0), squeeze=False)
        for ax, problem in zip(axes[0], config.problems):
            for method in _on(curve, config):
                mine = sorted(
                    (r for r in rows if (r["problem"], r["curve"], r["method"]) == (problem, curve, method.name)),
                    key=lambda r: r[axis],
                )
                if mine:
                    x = [r[axis] for r in mine]
                    mean, std = np.array([r["norm_mean"] for r in mine]), np.array([r["norm_std"] for r in mine])
                    ax.plot(x, mean, marker="o", label=method.label)
                    ax.fill_between(x, mean - std, mean + std, alpha=0.2)
            for method, style in (("random-map", ":"), ("sac-true", "-.")):
                level = [r for r in rows if (r["problem"], r["method"]) == (problem, method)]
                if level:
                    ax.axhline(level[0]["norm_mean"], color="grey", ls=style, label=METHODS[method].label)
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
        paths.append(experiment.save_figure(fig, out / f"dail-{curve}.png"))
    return paths
