"""The paper's Figure 3 (and its appendix's extended one), "MDP Alignment Visualization": learned state maps f
drawn as pictures.

A strip of self-domain states along one self demonstration of an alignment task, and under it one row per state
map (GAMA's alignment, baselines): each cell is the expert-domain state ``f(s)`` of the state above it, drawn as a
stick figure read from the observation (:mod:`gama.stick_figures`, the drawer each domain names), and, where the
pair has one, a row of the ground truth. A map that recovers the correspondence repeats the self row's motion in
the expert's body (pen<->pen: the same pole; reach2<->reach2-tp2: the same arm turned 180 degrees, as the
expert sees it). ``gama maps`` draws one pair (:mod:`gama.cli.maps`). Table 1's ``table1-maps.png`` is the
numeric counterpart (learned against true entries).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gama.baselines.common import StateMap
from gama.demos import TaskSet
from gama.domains import Domain, Pair, get_pair
from gama.errors import UnknownName, UsageError
from gama.rundir import atomic_write
from gama.stick_figures import StickFigure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.lines import Line2D

__all__ = ["episode_states", "truth_states", "draw", "plot_maps"]

SELF_COLOR, TRUTH_COLOR = "0.15", "tab:green"
MAP_COLORS = ("tab:blue", "tab:orange", "tab:purple", "tab:red", "tab:brown", "tab:olive")


def episode_states(
    task_set: TaskSet, task: str | None = None, episode: int = 0, columns: int = 6, steps: Sequence[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, observations)`` of self demonstration ``episode`` of alignment task ``task`` (default the first):
    the given ``steps``, else ``columns`` steps from the first to the last observation evenly spaced along the path
    the agent entries trace (cumulative distance, each entry scaled by its spread over the episode), so that equal
    changes of state lie between columns: a swing-up done by step 40 of 200 is not drawn upright five times."""
    task = task or task_set.tasks[0]
    if task not in task_set.alignment:
        raise UnknownName(
            f"task set {task_set.pair!r} has no alignment task {task!r}; choose one of: {', '.join(task_set.tasks)}"
        )
    episodes = task_set.alignment[task][0]
    if not 0 <= episode < len(episodes):
        raise UsageError(
            f"alignment task {task!r} of {task_set.pair!r} has self episodes 0..{len(episodes) - 1}, not {episode}"
        )
    observations = episodes[episode].observations
    last = len(observations) - 1
    if steps is None:
        if columns < 1:
            raise UsageError(f"columns must be >= 1, got {columns}")
        agent = task_set.spec.domains[0].agent_dims
        trace = observations[:, list(agent)].astype(np.float64)
        trace /= np.maximum(trace.std(axis=0), 1e-8)
        path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(trace, axis=0), axis=1))])
        steps = np.searchsorted(path, np.linspace(0.0, path[-1], columns)).clip(0, last)
    steps = np.asarray(steps, dtype=int)
    if steps.ndim != 1 or len(steps) == 0 or steps.min() < 0 or steps.max() > last:
        raise UsageError(
            f"steps must be step numbers in 0..{last} (episode {episode} of {task!r}), got {steps.tolist()}"
        )
    return steps, np.asarray(observations[steps], dtype=np.float64)


def truth_states(pair: Pair | str, states: np.ndarray) -> np.ndarray | None:
    """The ground-truth expert observations of self ``states`` (None when the pair has no ground truth): the
    truth's dims from its state map, goal entries copied from the self states as every map copies them, and the
    entries the truth leaves free (pen<->cart: the cart's x and x_dot) at 0."""
    pair = get_pair(pair)
    if pair.ground_truth is None:
        return None
    x, y = pair.domains
    out = np.zeros((len(states), len(y.agent_dims) + len(y.goal_dims)))
    out[:, list(pair.ground_truth.state_dims)] = pair.ground_truth.state_map(states)
    out[:, list(y.goal_dims)] = states[:, list(x.goal_dims)]
    return out


def draw(ax: Axes, figure: StickFigure, color: str) -> list[Line2D]:
    """Draw ``figure`` on ``ax`` in its domain's view (fixed per domain, so the cells of a row compare); a figure
    that leaves the view (a map's out-of-bounds output) is clipped and the cell says so. Returns the lines: the body
    (gid ``"body"``), the marks (``"marks"``) and the scenery (``"scenery"``)."""
    lines = [ax.plot(*s.T, color="0.7", lw=1.0, gid="scenery")[0] for s in figure.scenery]
    lines += [ax.plot(*b.T, color=color, lw=2.2, solid_capstyle="round", gid="body")[0] for b in figure.body]
    if len(figure.marks):
        lines += ax.plot(*figure.marks.T, "o", color=color, ms=3.5, gid="marks")
    xmin, xmax, ymin, ymax = figure.extent
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    bx0, bx1, by0, by1 = figure.bounds()
    if bx0 < xmin or bx1 > xmax or by0 < ymin or by1 > ymax:
        reach = max(abs(bx0), abs(bx1), abs(by0), abs(by1))
        ax.text(
            0.5,
            0.03,
            f"leaves the view (|coord| {reach:.3g})",
            transform=ax.transAxes,
            ha="center",
            va="bottom",
            fontsize=6,
            color="tab:red",
        )
    return lines


def _figures(domain: Domain, observations: np.ndarray) -> list[StickFigure]:
    if domain.stick_figure is None:
        raise UsageError(f"domain {domain.name!r} has no stick figure (gama.stick_figures), so it cannot be drawn")
    return [domain.stick_figure(obs) for obs in observations]


def plot_maps(
    pair: Pair | str,
    steps: np.ndarray,
    states: np.ndarray,
    maps: Mapping[str, StateMap],
    path: str | Path,
    title: str | None = None,
) -> Path:
    """Write the Figure 3 picture of ``pair`` to ``path`` (PNG): the self ``states`` (taken at ``steps``), then a
    row per named map (its ``map_states``), then the ground truth where the pair has one. Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pair = get_pair(pair)
    x, y = pair.domains
    rows = [(_figures(x, states), SELF_COLOR, f"self\n{x.name}")]
    for k, (name, state_map) in enumerate(maps.items()):
        mapped = np.asarray(state_map.map_states(states), dtype=np.float64)
        rows.append((_figures(y, mapped), MAP_COLORS[k % len(MAP_COLORS)], f"{name}\nf(s)"))
    truth = truth_states(pair, states)
    if truth is not None:
        rows.append((_figures(y, truth), TRUTH_COLOR, "ground\ntruth"))
    width = 1.5  # inches per cell; a row is as tall as its domain's view is, at that width
    heights = [width * (f[0].extent[3] - f[0].extent[2]) / (f[0].extent[1] - f[0].extent[0]) for f, _, _ in rows]
    size = (width * len(steps) + 0.4, 0.9 * sum(heights) + 0.2 * len(rows) + 0.5)  # room for labels and titles
    fig, axes = plt.subplots(len(rows), len(steps), figsize=size, squeeze=False, gridspec_kw={"height_ratios": heights})
    for ax_row, (figures, color, label) in zip(axes, rows):
        for ax, figure in zip(ax_row, figures):
            draw(ax, figure, color)
            ax.set_xticks([])
            ax.set_yticks([])
        ax_row[0].set_ylabel(label, fontsize=8)
    for ax, step in zip(axes[0], steps):
        ax.set_title(f"t = {step}", fontsize=8)
    fig.suptitle(title or f"{pair.name}: self {x.name} -> expert {y.name}", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    return path
