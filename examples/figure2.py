"""Draw the paper's Figure 2 reduction (M_x on the left, M_y on the right) to docs/img/figure2.png.

Nodes are states, coloured arrows are the optimal pairs (O = 1) of each MDP; dotted boxes show which
states of M_x the reduction merges into each state of M_y, and the legend shows the action map.

    python examples/figure2.py [--out docs/img/figure2.png]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

from alignability.generators import figure2  # noqa: E402
from alignability.reductions import check_reduction  # noqa: E402
from alignability.solve import optimality  # noqa: E402

COLOURS = {"blue": "tab:blue", "red": "tab:red", "green": "tab:green", "grey": "tab:gray"}


def draw_mdp(ax, m, pos, prefix):
    """Draw the optimal pairs of ``m`` as coloured arrows; parallel arrows bend apart."""
    o = optimality(m)
    g = nx.MultiDiGraph()
    nodes = {s: f"{prefix}{m.state_label(s)}" for s in range(m.n_states)}
    g.add_nodes_from(nodes.values())
    nx.draw_networkx_nodes(g, pos, ax=ax, node_color="white", edgecolors="black", node_size=900)
    nx.draw_networkx_labels(g, pos, labels={v: v[len(prefix) :] for v in nodes.values()}, ax=ax, font_size=14)
    for s in range(m.n_states):
        opt = [a for a in range(m.n_actions) if o[s, a]]
        for i, a in enumerate(opt):
            u, v = nodes[s], nodes[m.transitions[s][a]]
            rad = BENT.get((u, v), 0.25 * (2 * i - len(opt) + 1) if u != v else 0.0)
            nx.draw_networkx_edges(
                nx.DiGraph([(u, v)]),
                pos,
                ax=ax,
                edge_color=COLOURS[m.action_label(a)],
                width=2.5,
                arrowsize=20,
                node_size=900,
                connectionstyle=f"arc3,rad={rad}",
            )


# arrows that run backwards along the row bend around the others (arc3 curvature)
BENT = {("x4", "x1"): 0.3, ("x4", "x2"): -0.3, ("yc", "ya"): 0.35}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/img/figure2.png", help="PNG to write (default docs/img/figure2.png)")
    args = parser.parse_args()
    mx, my, (phi, psi) = figure2()
    assert check_reduction(mx, my, phi, psi)
    pos = {
        "x1": (0, 0.9),
        "x2": (0, -0.9),
        "x3": (1.8, 0),
        "x4": (3.6, 0),
        "ya": (6.0, 0),
        "yb": (7.8, 0),
        "yc": (9.6, 0),
    }
    fig, ax = plt.subplots(figsize=(11, 4.2))
    draw_mdp(ax, mx, pos, "x")
    draw_mdp(ax, my, pos, "y")
    for t in range(my.n_states):  # a dotted box around phi^-1(t), labelled t at its corner
        members = [pos[f"x{mx.state_label(s)}"] for s in range(mx.n_states) if phi[s] == t]
        xs, ys = [p[0] for p in members], [p[1] for p in members]
        x0, y0, x1, y1 = min(xs) - 0.4, min(ys) - 0.4, max(xs) + 0.4, max(ys) + 0.4
        ax.add_patch(
            FancyBboxPatch(
                (x0, y0), x1 - x0, y1 - y0, boxstyle="round,pad=0.02", fill=False, linestyle=":", linewidth=1.5
            )
        )
        ax.text(x1, y1 + 0.05, my.state_label(t), fontsize=13, ha="right", va="bottom", style="italic")
    action_map = ", ".join(f"{mx.action_label(a)} -> {my.action_label(psi[a])}" for a in range(mx.n_actions))
    handles = [Line2D([], [], color=COLOURS[n], linewidth=2.5, label=n) for n in ("blue", "red", "green")]
    ax.legend(handles=handles, loc="lower center", ncol=3, frameon=False, bbox_to_anchor=(0.5, -0.12))
    ax.set_title(f"$M_x$ (left) reduces to $M_y$ (right): phi(1) = phi(2) = a;  {action_map}", fontsize=12)
    ax.text(1.8, -1.75, "$M_x$: optimal pairs (grey is never optimal)", ha="center", fontsize=11)
    ax.text(7.8, -1.75, "$M_y$: optimal pairs", ha="center", fontsize=11)
    ax.set_xlim(-0.8, 10.4)
    ax.set_ylim(-2.0, 1.8)
    ax.axis("off")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    os.replace(tmp, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
