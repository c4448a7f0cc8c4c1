"""Benchmark: counting MDP permutations / reductions, `alignability` against general-purpose tools.

Every method gets the same solved MDPs (exact optimality functions computed beforehand) and answers
the same question: how many permutations (bijective reductions) or reductions are there. Each
method runs in a forked child with a time limit; times are measured inside the child around the
call alone (graph or model construction included for the baselines), the fastest of repeated runs
within one second. Counts must agree across methods. ``ours: first`` is the time to the first answer
(``reduces_to``, or the first permutation): whether there is one.

Baselines: brute force over all maps; networkx VF2 and python-igraph VF2 on a coloured-graph
encoding (permutations only: a node per state, per action and per optimal pair (s, a), with arcs
s -> (s, a) -> P(s, a) and (s, a) -> a); igraph's bliss automorphism count (permutations between
isomorphic MDPs: their number is |Aut(M_x)|); igraph's bliss canonical forms of both graphs (the
graphs built beforehand, outside the timing; permutations only: it answers whether one exists, with
one, not how many); OR-tools CP-SAT on a table model, enumerating every solution. Brute force, networkx
and CP-SAT are not run on the 10^4- and 10^5-state cases.

    python -m benchmarks.enumeration [--timeout 10] [--only NAME]
"""

from __future__ import annotations

import argparse
import itertools
import math
import multiprocessing as mp
import time
from collections.abc import Callable

import igraph as ig
import networkx as nx
import numpy as np
from networkx.algorithms import isomorphism as iso
from ortools.sat.python import cp_model

from alignability.generators import figure2, lift, random_mdp, relabel, star, torus
from alignability.mdp import FiniteMDP
from alignability.reductions import (
    count_permutations,
    count_reductions,
    permutations,
    reductions,
)
from alignability.solve import optimality  # O_M, cached on the MDP: every method reuses one exact solve

# -- the cases -----------------------------------------------------------------------------------


def relabelled(n: int, seed: int, reward_levels: int = 2) -> tuple[FiniteMDP, FiniteMDP]:
    """A random MDP and a relabelling of it; with one reward level every pair is optimal, so a
    permutation is an isomorphism of the whole coloured graph."""
    rng = np.random.default_rng(seed)
    m = random_mdp(n, 4, rng, reward_levels=reward_levels)
    return m, relabel(m, rng.permutation(n), rng.permutation(4))


def lifted(n: int, seed: int, action_copies: int = 1, state_copies: int = 3) -> tuple[FiniteMDP, FiniteMDP]:
    rng = np.random.default_rng(seed)
    base = random_mdp(n, 4, rng, reward_levels=3)
    return lift(base, rng, state_copies, action_copies)[0], base


CASES: list[tuple[str, str, Callable[[], tuple[FiniteMDP, FiniteMDP]]]] = [
    ("figure 2 (4 -> 3 states)", "reductions", lambda: figure2()[:2]),
    ("relabelled random, 10 states", "permutations", lambda: relabelled(10, 1)),
    ("relabelled random, 100 states", "permutations", lambda: relabelled(100, 2)),
    ("relabelled random, 1000 states", "permutations", lambda: relabelled(1000, 3)),
    ("5x5 torus onto itself", "permutations", lambda: (torus(5), torus(5))),
    ("star, 10 leaves x 4 actions", "permutations", lambda: (star(10, 4), star(10, 4))),
    ("lifted 15 -> 5 states", "reductions", lambda: lifted(5, 4)),
    ("lifted 30 -> 10 states", "reductions", lambda: lifted(10, 5)),
    ("lifted 15 -> 5, 8 -> 4 actions", "reductions", lambda: lifted(5, 6, action_copies=2)),
    ("relabelled random, all optimal, 10^4 states", "permutations", lambda: relabelled(10_000, 7, 1)),
    ("relabelled random, all optimal, 10^5 states", "permutations", lambda: relabelled(100_000, 8, 1)),
    ("lifted 400 -> 40 states", "reductions", lambda: lifted(40, 9, state_copies=10)),
    ("lifted 10^3 -> 10^2 states", "reductions", lambda: lifted(100, 9, state_copies=10)),
    ("lifted 10^4 -> 10^3 states", "reductions", lambda: lifted(1000, 9, state_copies=10)),
]
LARGE = 1000  # states above which the slowest baselines are not run

# -- the methods ---------------------------------------------------------------------------------


def ours_count(mx, my, kind):
    return (count_permutations if kind == "permutations" else count_reductions)(mx, my)


def ours_list(mx, my, kind):
    return sum(1 for _ in (permutations if kind == "permutations" else reductions)(mx, my))


def ours_first(mx, my, kind):
    """1 if there is one (the first listed, as ``reduces_to`` finds it), else 0."""
    return int(next((permutations if kind == "permutations" else reductions)(mx, my), None) is not None)


def brute_force(mx, my, kind):
    ox, oy = optimality(mx), optimality(my)
    px, py = mx.next_state, my.next_state
    req_s, req_a = set(np.flatnonzero(oy.any(axis=1))), set(np.flatnonzero(oy.any(axis=0)))
    if kind == "permutations":
        phis, psis = itertools.permutations(range(my.n_states)), list(itertools.permutations(range(my.n_actions)))
    else:
        phis = itertools.product(range(my.n_states), repeat=mx.n_states)
        psis = list(itertools.product(range(my.n_actions), repeat=mx.n_actions))
    count = 0
    for phi in phis:
        phi_arr = np.array(phi)
        if not req_s <= set(phi):
            continue
        for psi in psis:
            hit = oy[np.ix_(phi, psi)]
            if (hit & ~ox).any() or not req_a <= set(psi):
                continue
            count += bool((py[np.ix_(phi, psi)] == phi_arr[px])[hit].all())
    return count


def coloured_graph(m: FiniteMDP) -> tuple[int, list[tuple[int, int]], list[int]]:
    """A node per state (colour 0), per action (1) and per optimal pair (2), the pair ``e = (s, a)``
    with arcs ``s -> e -> P(s, a)`` and ``e -> a``."""
    n, na = m.n_states, m.n_actions
    s, a = np.nonzero(optimality(m))
    e = n + na + np.arange(len(s))
    arcs = np.concatenate([np.stack([s, e], 1), np.stack([e, m.next_state[s, a]], 1), np.stack([e, n + a], 1)])
    return n + na + len(s), arcs.tolist(), [0] * n + [1] * na + [2] * len(s)


def networkx_vf2(mx, my, kind):
    graphs = []
    for m in (mx, my):
        n, edges, colours = coloured_graph(m)
        g = nx.DiGraph()
        g.add_nodes_from((v, {"c": c}) for v, c in enumerate(colours))
        g.add_edges_from(edges)
        graphs.append(g)
    matcher = iso.DiGraphMatcher(*graphs, node_match=iso.categorical_node_match("c", None))
    return sum(1 for _ in matcher.isomorphisms_iter())


def igraph_graphs(mx, my):
    out = []
    for m in (mx, my):
        n, edges, colours = coloured_graph(m)
        out.append((ig.Graph(n=n, edges=edges, directed=True), colours))
    return out


_PREBUILT: dict[tuple[int, int], list] = {}  # per case: (graph, colours, arcs) of both sides, built untimed


def prebuild(mx: FiniteMDP, my: FiniteMDP) -> None:
    _PREBUILT.clear()
    sides = []
    for m in (mx, my):
        n, edges, colours = coloured_graph(m)
        sides.append((ig.Graph(n=n, edges=edges, directed=True), np.array(colours), np.array(edges)))
    _PREBUILT[id(mx), id(my)] = sides


def igraph_canonical(mx, my, kind):
    """1 if a permutation exists, else 0: bliss's canonical labellings of both graphs (built
    beforehand), and the isomorphism they give checked on the arcs."""
    (gx, cx, ax), (gy, cy, ay) = _PREBUILT[id(mx), id(my)]
    if len(cx) != len(cy) or len(ax) != len(ay):
        return 0
    lx, ly = (np.array(g.canonical_permutation(color=c.tolist())) for g, c in ((gx, cx), (gy, cy)))
    iso = ly[np.argsort(lx)]  # node v of x -> the node of y at its canonical position
    n = len(cx)
    same = (cx == cy[iso]).all() and np.array_equal(
        np.sort(iso[ax[:, 0]] * n + iso[ax[:, 1]]), np.sort(ay[:, 0] * n + ay[:, 1])
    )
    return int(same)


def igraph_vf2(mx, my, kind):
    (gx, cx), (gy, cy) = igraph_graphs(mx, my)
    return gx.count_isomorphisms_vf2(gy, color1=cx, color2=cy)


def igraph_bliss(mx, my, kind):
    (gx, cx), (gy, cy) = igraph_graphs(mx, my)
    if not gx.isomorphic_bliss(gy, color1=cx, color2=cy):
        return 0
    return gx.count_automorphisms(color=cx)


def cp_sat(mx, my, kind):
    ox, oy = optimality(mx), optimality(my)
    model = cp_model.CpModel()
    phi = [model.NewIntVar(0, my.n_states - 1, f"phi{s}") for s in range(mx.n_states)]
    psi = [model.NewIntVar(0, my.n_actions - 1, f"psi{a}") for a in range(mx.n_actions)]
    ys, ya = range(my.n_states), range(my.n_actions)
    for s in range(mx.n_states):
        for a in range(mx.n_actions):
            if not ox[s, a]:  # eq. 1: (phi s, psi a) must avoid O_y
                model.AddAllowedAssignments([phi[s], psi[a]], [(t, b) for t in ys for b in ya if not oy[t, b]])
                continue
            on, nxt = model.NewBoolVar(""), model.NewIntVar(0, my.n_states - 1, "")
            table = [(t, b, int(oy[t, b]), my.transitions[t][b] if oy[t, b] else 0) for t in ys for b in ya]
            model.AddAllowedAssignments([phi[s], psi[a], on, nxt], table)
            model.Add(phi[mx.transitions[s][a]] == nxt).OnlyEnforceIf(on)  # eq. 3
    if kind == "permutations":
        model.AddAllDifferent(phi)
        model.AddAllDifferent(psi)
    else:  # eq. 2
        for var, targets in ((phi, np.flatnonzero(oy.any(axis=1))), (psi, np.flatnonzero(oy.any(axis=0)))):
            for t in targets:
                hits = []
                for v in var:
                    b = model.NewBoolVar("")
                    model.Add(v == int(t)).OnlyEnforceIf(b)
                    model.Add(v != int(t)).OnlyEnforceIf(b.Not())
                    hits.append(b)
                model.AddBoolOr(hits)

    class Counter(cp_model.CpSolverSolutionCallback):
        def __init__(self):
            super().__init__()
            self.count = 0

        def on_solution_callback(self):
            self.count += 1

    solver = cp_model.CpSolver()
    solver.parameters.enumerate_all_solutions = True
    solver.parameters.num_workers = 1
    counter = Counter()
    solver.Solve(model, counter)
    return counter.count


METHODS = [  # (name, function, the only kind it answers, whether it runs on the large cases)
    ("ours: count", ours_count, None, True),
    ("ours: list all", ours_list, None, True),
    ("ours: first", ours_first, None, True),
    ("brute force", brute_force, None, False),
    ("networkx VF2", networkx_vf2, "permutations", False),
    ("igraph VF2", igraph_vf2, "permutations", True),
    ("igraph bliss", igraph_bliss, "permutations", True),
    ("bliss canonical forms", igraph_canonical, "permutations", True),
    ("CP-SAT", cp_sat, None, False),
]

# -- running with a time limit -------------------------------------------------------------------


def _child(fn, mx, my, kind, conn):
    """Run ``fn`` once, then again while the total stays under a second; report the fastest run."""
    best, spent = math.inf, 0.0
    while spent < 1.0:
        start = time.perf_counter()
        result = fn(mx, my, kind)
        took = time.perf_counter() - start
        best, spent = min(best, took), spent + took
        if spent + took > 1.0:
            break
    conn.send((result, best))


def _readable(count: int) -> str:
    """The count with thousands separators, or its first digits and power of ten where it has over 24 digits."""
    digits = str(count)
    if len(digits) <= 24:
        return f"{count:,}"
    return f"{digits[0]}.{digits[1:4]} · 10^{len(digits) - 1} (exact: {len(digits)} digits)"


def timed(fn, mx, my, kind, timeout: float) -> tuple[int | None, float | None]:
    """(count, seconds) or (None, None) when the run exceeds ``timeout``."""
    recv, send = mp.Pipe(duplex=False)
    proc = mp.get_context("fork").Process(target=_child, args=(fn, mx, my, kind, send))
    proc.start()
    ready = recv.poll(timeout)
    if not ready:
        proc.kill()
        proc.join()
        return None, None
    result = recv.recv()
    proc.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per method and case (default 10)")
    parser.add_argument("--only", help="run only cases whose name contains this text")
    args = parser.parse_args()
    names = [name for name, *_ in METHODS]
    header = (
        f"| case | kind | count | {' | '.join(names)} | igraph VF2 / ours | bliss canonical / ours "
        "| fastest other / ours |"
    )
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for title, kind, make in CASES:
        if args.only and args.only not in title:
            continue
        mx, my = make()
        optimality(mx), optimality(my)  # solve once, before forking: every method reuses the exact solution
        large = max(mx.n_states, my.n_states) > LARGE
        if kind == "permutations":
            prebuild(mx, my)
        cells, counts, exists, times = [], set(), set(), {}
        for name, fn, only_kind, on_large in METHODS:
            if only_kind and only_kind != kind:
                cells.append("n/a")
                continue
            if large and not on_large:
                cells.append("not run")
                continue
            count, seconds = timed(fn, mx, my, kind, args.timeout)
            if count is None:
                cells.append(f"> {args.timeout:g} s")
                continue
            (exists if fn in (igraph_canonical, ours_first) else counts).add(count)
            times[name] = seconds
            cells.append(f"{seconds * 1e3:.1f} ms" if seconds < 1 else f"{seconds:.2f} s")
        if len(counts) > 1:
            raise SystemExit(f"{title}: methods disagree on the count: {sorted(counts)}")
        if counts and exists and exists != {int(min(counts) > 0)}:
            raise SystemExit(f"{title}: an existence answer {sorted(exists)} disagrees with the count {sorted(counts)}")
        if len(exists) > 1:
            raise SystemExit(f"{title}: the existence answers disagree: {sorted(exists)}")
        count = _readable(counts.pop()) if counts else "?"
        ours = times.get("ours: count")
        others = [t for n, t in times.items() if not n.startswith("ours")]
        ratios = [
            f"{times[n] / ours:.2f}" if ours and n in times else "-" for n in ("igraph VF2", "bliss canonical forms")
        ]
        best = f"{min(others) / ours:.2f}" if ours and others else "-"
        row = [title, kind, count, *cells, *ratios, best]
        print(f"| {' | '.join(row)} |", flush=True)
    print(f"\ncount of the 10-leaf star: 10! * 4! = {math.factorial(10) * math.factorial(4):,}")


if __name__ == "__main__":
    main()
