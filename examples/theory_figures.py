"""Draw the stored minimal counterexamples of Theorems 1-2 as pictures: ``docs/img/theory-*.png``.

Run from the repository root: ``python examples/theory_figures.py``. Each picture shows the self MDP
M_x (left) and the expert MDP M_y (right): states are circles (a thick rim marks an initial state),
each arrow is an action labelled ``action:reward``; solid dark arrows are optimal pairs (O_M = 1),
dotted grey ones are not. A state of M_x has the colour of its image under phi (or f); expert states
outside R_y (never reached optimally) are drawn with a dashed rim.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402

from alignability import FiniteMDP, optimality  # noqa: E402
from alignability.alignments import optimally_reachable  # noqa: E402
from alignability.audit import load_counterexamples  # noqa: E402

COLOURS = ["#8dd3c7", "#fdb462", "#bebada", "#fb8072", "#80b1d3", "#b3de69"]
OUT = Path("docs/img")


def _positions(m: FiniteMDP) -> dict[int, tuple[float, float]]:
    if m.n_states == 1:
        return {0: (0.0, 0.0)}
    return nx.circular_layout(range(m.n_states))


def _draw(ax: plt.Axes, m: FiniteMDP, colours: list[str], title: str) -> None:
    o = optimality(m)
    reach = optimally_reachable(m)
    pos = _positions(m)
    ax.set_title(title, fontsize=10)
    for s in range(m.n_states):
        x, y = pos[s]
        rim = 3 if m.initial[s] else 1
        ax.add_patch(
            plt.Circle((x, y), 0.17, facecolor=colours[s], edgecolor="black", lw=rim, ls="-" if s in reach else "--")
        )
        ax.text(x, y, str(s), ha="center", va="center", fontsize=12, zorder=5)
    for s in range(m.n_states):
        targets: dict[int, list[int]] = {}
        for a, t in enumerate(m.transitions[s]):
            targets.setdefault(t, []).append(a)
        for t, actions in targets.items():
            for rank, a in enumerate(actions):
                optimal = bool(o[s][a])
                style = dict(color="#222222" if optimal else "#aaaaaa", lw=1.8 if optimal else 1.0)
                label = f"{a}:{m.rewards[s][a]}"
                if t == s:  # a self-loop: a small circle above the state
                    x, y = pos[s]
                    r = 0.12 + 0.07 * rank
                    ax.add_patch(plt.Circle((x, y + 0.17 + r), r, fill=False, ls="-" if optimal else ":", **style))
                    ax.text(x, y + 0.2 + 2 * r, label, ha="center", va="bottom", fontsize=8)
                    continue
                (x0, y0), (x1, y1) = pos[s], pos[t]
                bend = 0.25 + 0.2 * rank
                ax.annotate(
                    "",
                    xy=(x1, y1),
                    xytext=(x0, y0),
                    arrowprops=dict(
                        arrowstyle="-|>",
                        connectionstyle=f"arc3,rad={bend}",
                        shrinkA=14,
                        shrinkB=14,
                        ls="-" if optimal else ":",
                        **style,
                    ),
                )
                mx_, my_ = (x0 + x1) / 2, (y0 + y1) / 2
                ax.text(mx_ + bend * (y1 - y0) / 2, my_ - bend * (x1 - x0) / 2, label, fontsize=8, ha="center")
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.4, 1.8)
    ax.set_aspect("equal")
    ax.axis("off")


def draw_fixture(fixture: dict, path: Path) -> None:
    w = fixture["witness"]
    mx, my = FiniteMDP.from_dict(w["mx"]), FiniteMDP.from_dict(w["my"])
    state_map = w["reduction"][0] if "reduction" in w else w["f"]
    map_name = "phi" if "reduction" in w else "f"
    colours_y = [COLOURS[s % len(COLOURS)] for s in range(my.n_states)]
    colours_x = [colours_y[state_map[s]] for s in range(mx.n_states)]
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 4.3))
    _draw(left, mx, colours_x, "M_x (colour = image under " + map_name + ")")
    _draw(right, my, colours_y, "M_y")
    objects = {k: v for k, v in w.items() if k not in ("mx", "my")}
    failed = [c for c, ok in fixture["conclusions"].items() if not ok]
    caption = f"{fixture['theorem']} [{fixture['variant']}]: fails {', '.join(failed)}.  " + ", ".join(
        f"{k} = {v}" for k, v in objects.items()
    )
    fig.text(0.5, 0.02, "\n".join(textwrap.wrap(caption, 110)), ha="center", fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for fixture in load_counterexamples():
        path = OUT / f"theory-{fixture['name']}.png"
        draw_fixture(fixture, path)
        print(path)


if __name__ == "__main__":
    main()
