"""Experiment: GAMA's learned maps held against the exact Γ on finite MDPs, for N = 1, 2, 4, 8 alignment tasks.

Each seeded instance is a family of 9 tasks on shared dynamics (gamma = 9/10) and a self domain built once from
the expert domain, the same for every task. Tasks 1..N are the alignment tasks, task 9 the held-out target. The
families (``--families``; seed ``s`` runs family ``families[s % len(families)]``):

- ``ring``: the expert walks a 6-state ring (forward, back, stay; a symmetric domain, so one task leaves several
  alignments), each task rewards 2 random pairs, the start is uniform, the self domain is a relabelled copy;
- ``lift``: a random 3-state, 2-action expert domain with random 0/1 rewards and a uniform start, lifted to 2
  copies of every state and 1 or 2 of every action (:func:`alignability.generators.lift`);
- ``half-start``: a random 4-state, 2-action expert domain with random 0/1 rewards, started uniformly on 2 of
  its 4 states, relabelled (:func:`alignability.generators.relabel`): states no optimal policy reaches from the
  start are common;
- ``off-path``: a random 3-state, 2-action core started uniformly, one of whose pairs leads into a fourth,
  absorbing state that pays nothing; each task's random 0/1 rewards are redrawn until that state is off every
  optimal policy, so it is reachable, but only off them. Relabelled.

``ring`` and ``lift`` (the defaults) start with full support, the other two do not. Per instance and N the table
records, exactly:

- ``start_states`` = |supp(eta_x)|, the states the tasks start in;
- ``gamma_n`` = |Γ(tasks 1..N)| and ``gamma_target`` = |Γ(target)| (:func:`joint_reductions`);
  ``subset``: Γ(N) ⊆ Γ(target), i.e. |Γ(N ∪ target)| = |Γ(N)| (every joint alignment generalises);
- ``n_unseen``: the self states outside the optimally reachable set ``R_{M_x}`` of every alignment task. An
  alignment that meets objective 1 reaches none of them, so neither objective sees where its state map sends
  them (:mod:`alignability.occupancy_support`), while the reduction's conditions constrain them;
- for the maps learned by :func:`gama.finite.align_exact` (``mode = exact``) and by
  :func:`gama.finite.align_sampled` from ``episodes`` demonstrations per domain and task
  (``mode = sampled``): ``in_gamma_n`` (a reduction for every alignment task, by
  :func:`check_reduction`), ``on_target`` (a reduction for the held-out task), ``planted`` (equal to
  the planted map), the conditions violated, the first violation ``check_reduction`` lists, and the
  failure's ``cause`` (:func:`cause`).

A learned map outside Γ(N) is counted a *tie* when its kept loss is below ``TIE_LOSS`` (both objectives
about zero at a map that is not a reduction: the objectives cannot tell it from one), and a *local
optimum* otherwise (every restart stopped at a positive loss). Its cause is ``unseen`` when it differs from a
member of Γ(N) only on states the objectives did not see, and ``seen`` otherwise.

    python -m benchmarks.discrete_alignment [--instances 100] [--first-seed 0] [--jobs 2] [--quick]
        [--families ring lift] [--sigma discounted] [--episodes 2 8 32] [--out benchmarks/results/discrete_alignment]
        [--plot PNG] [--resume]

writes ``<out>.csv`` (one row per instance, N, mode and demonstration count, appended as each instance
finishes, so an interrupted run keeps what it finished; ``--resume`` appends to it, skipping the instances it
holds) and the plot (``<out>.png`` unless ``--plot``), and prints the summary table, the failures table and the
wall time, both over every instance of the command's seeds and families.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from tqdm import tqdm

from alignability import FiniteMDP, Reduction, check_reduction, covering_policy, joint_reductions
from alignability.alignments import optimally_reachable
from alignability.generators import lift, relabel
from alignability.occupancy_support import reached_states, visible_states
from gama.finite import (
    SIGMAS,
    FiniteAlignment,
    FiniteConfig,
    align_exact,
    align_exact_prefixes,
    align_sampled_prefixes,
    sample_demonstrations,
)

N_VALUES = (1, 2, 4, 8)
HORIZON = 10
RING = 6
LIFT_SEED = 1  # the first seed whose lift keeps the projection a reduction for both tasks
FAMILIES = ("ring", "lift", "half-start", "off-path")
DEFAULT_FAMILIES = ("ring", "lift")
REWARD_DENSITY = 0.3  # the chance that a pair pays 1 in the random families
GAMMA = Fraction(9, 10)
COLUMNS = (
    "seed",
    "family",
    "n_states_x",
    "n_actions_x",
    "n_states_y",
    "n_actions_y",
    "start_states",
    "n_tasks",
    "gamma_n",
    "gamma_target",
    "gamma_n_and_target",
    "subset",
    "n_unseen",
    "mode",
    "sigma",
    "episodes",
    "loss",
    "phi",
    "psi",
    "in_gamma_n",
    "on_target",
    "planted",
    "n_violations",
    "violated",
    "first_violation",
    "cause",
)
INTS = ("seed", "n_states_x", "n_actions_x", "n_states_y", "n_actions_y", "start_states", "n_tasks", "gamma_n")
INTS += ("gamma_target", "gamma_n_and_target", "n_unseen", "n_violations")
BOOLS = ("subset", "in_gamma_n", "on_target", "planted")
TIE_LOSS = 0.01  # a failure whose kept loss is below this is a tie the objectives cannot break


@dataclass(frozen=True)
class Instance:
    seed: int
    family: str
    tasks: list[tuple[FiniteMDP, FiniteMDP]]  # N_VALUES[-1] alignment tasks, then the target
    planted: Reduction


def _rewards(rng: np.random.Generator, n_states: int, n_actions: int) -> np.ndarray:
    return (rng.random((n_states, n_actions)) < REWARD_DENSITY).astype(int)


def _relabelled(experts: list[FiniteMDP], rng: np.random.Generator) -> tuple[list[FiniteMDP], Reduction]:
    """The self domain as a copy of the expert domain with states and actions permuted at random, and the
    planted reduction (the inverse permutation)."""
    m = experts[0]
    sp, ap = rng.permutation(m.n_states), rng.permutation(m.n_actions)
    planted = Reduction(tuple(int(v) for v in np.argsort(sp)), tuple(int(v) for v in np.argsort(ap)))
    return [relabel(my, sp, ap) for my in experts], planted


def _ring_tasks(rng: np.random.Generator) -> list[FiniteMDP]:
    """A 6-ring (forward, back, stay) started uniformly, 2 random pairs paying 1 in each task."""
    transitions = [[(s + 1) % RING, (s - 1) % RING, s] for s in range(RING)]
    tasks = []
    for _ in range(N_VALUES[-1] + 1):
        table = np.zeros(RING * 3, dtype=int)
        table[rng.choice(RING * 3, 2, replace=False)] = 1
        tasks.append(FiniteMDP(transitions, table.reshape(RING, 3).tolist(), [Fraction(1, RING)] * RING, GAMMA))
    return tasks


def _half_start_tasks(rng: np.random.Generator) -> list[FiniteMDP]:
    """A random 4-state, 2-action domain started uniformly on 2 of its states, random 0/1 rewards per task."""
    transitions = rng.integers(4, size=(4, 2)).tolist()
    start = rng.choice(4, 2, replace=False)
    initial = [Fraction(1, 2) if s in start else Fraction(0) for s in range(4)]
    return [FiniteMDP(transitions, _rewards(rng, 4, 2).tolist(), initial, GAMMA) for _ in range(N_VALUES[-1] + 1)]


def _off_path_tasks(rng: np.random.Generator) -> list[FiniteMDP]:
    """A random 3-state core (uniform start) with one pair leading into an absorbing state 3 that pays nothing;
    each task's rewards are redrawn until state 3 is off every optimal policy (each draw succeeds with
    probability at least ``REWARD_DENSITY``: the entry state's other action paying 1 makes entering suboptimal)."""
    transitions = np.full((4, 2), 3)
    transitions[:3] = rng.integers(3, size=(3, 2))
    entry = (int(rng.integers(3)), int(rng.integers(2)))
    transitions[entry] = 3
    initial = [Fraction(1, 3)] * 3 + [Fraction(0)]
    tasks: list[FiniteMDP] = []
    while len(tasks) < N_VALUES[-1] + 1:
        rewards = _rewards(rng, 4, 2)
        rewards[3], rewards[entry] = 0, 0
        m = FiniteMDP(transitions.tolist(), rewards.tolist(), initial, GAMMA)
        if 3 not in optimally_reachable(m):
            tasks.append(m)
    return tasks


RELABELLED = {"ring": _ring_tasks, "half-start": _half_start_tasks, "off-path": _off_path_tasks}


def instance(seed: int, family: str) -> Instance:
    """Nine tasks (8 alignment, 1 target) on one pair of domains of ``family`` with a planted reduction."""
    if family not in FAMILIES:
        raise ValueError(f"family: {family!r} is not one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng(seed)
    if family == "lift":  # a random 3-state, 2-action domain, 0/1 rewards, lifted
        transitions = rng.integers(3, size=(3, 2)).tolist()
        rewards = [_rewards(rng, 3, 2).tolist() for _ in range(N_VALUES[-1] + 1)]
        experts = [FiniteMDP(transitions, r, [Fraction(1, 3)] * 3, GAMMA) for r in rewards]
        copies, lift_seed = int(rng.integers(1, 3)), int(rng.integers(2**32))
        lifted = [lift(my, np.random.default_rng(lift_seed), 2, copies) for my in experts]
        return Instance(seed, family, [(m, my) for (m, _), my in zip(lifted, experts)], lifted[0][1])
    experts = RELABELLED[family](rng)
    selves, planted = _relabelled(experts, rng)
    return Instance(seed, family, list(zip(selves, experts)), planted)


def seen_states(tasks: Sequence[tuple[FiniteMDP, FiniteMDP]], learned: FiniteAlignment) -> frozenset[int]:
    """The self states the exact objectives see at the learned map's read-off, on any of ``tasks``: those its
    policy ``g_hat . pi_y . phi`` reaches from ``eta_x`` (:func:`~alignability.occupancy_support.visible_states`)
    and those the covering optimal ``pi_x`` reaches (``R_{M_x}``, objective 1's weights). Sampled mode sees no
    more: its demonstrations are rollouts of that ``pi_x`` from ``eta_x``."""
    phi, g_hat = learned.reduction.phi, tuple(int(a) for a in learned.g.argmax(1))
    out: set[int] = set()
    for mx, my in tasks:
        out |= reached_states(mx, covering_policy(mx)) | visible_states(mx, my, phi, g_hat, covering_policy(my))
    return frozenset(out)


def cause(reduction: Reduction, seen: frozenset[int], members: Sequence[Reduction]) -> str:
    """Why a learned map is outside Γ(N): ``"unseen"`` when some member of Γ(N) (``members``) has its ``psi`` and
    agrees with its ``phi`` on every state in ``seen``, so that only states the objectives cannot see would need to
    change (the objectives cannot tell it from that member); ``"seen"`` otherwise."""
    for m in members:
        if m.psi == reduction.psi and all(m.phi[s] == reduction.phi[s] for s in seen):
            return "unseen"
    return "seen"


def _outcome(inst: Instance, n_tasks: int, learned: FiniteAlignment, members: list[Reduction]) -> dict:
    tasks, target = inst.tasks[:n_tasks], inst.tasks[-1]
    checks = learned.check(tasks)
    failed = [(i, c) for i, c in enumerate(checks) if not c]
    on_target = check_reduction(*target, *learned.reduction)
    first = f"task {failed[0][0] + 1}: {failed[0][1].violations[0]}" if failed else ""
    return {
        "loss": f"{learned.loss:.3g}",
        "phi": " ".join(map(str, learned.reduction.phi)),
        "psi": " ".join(map(str, learned.reduction.psi)),
        "in_gamma_n": not failed,
        "on_target": bool(on_target),
        "planted": learned.reduction == inst.planted,
        "n_violations": sum(len(c.violations) for c in checks),
        "violated": " ".join(sorted({v.condition for c in checks for v in c.violations})),
        "first_violation": first,
        "cause": cause(learned.reduction, seen_states(tasks, learned), members) if failed else "",
    }


def n_unseen(tasks: Sequence[tuple[FiniteMDP, FiniteMDP]]) -> int:
    """How many self states no alignment meeting objective 1 on every task lets the objectives see: those outside
    every task's optimally reachable set ``R_{M_x}`` (an optimal ``pi_x`` reaches no others)."""
    return tasks[0][0].n_states - len(set().union(*(optimally_reachable(mx) for mx, _ in tasks)))


def run_instance(args: tuple[int, str, FiniteConfig, FiniteConfig, tuple[int, ...]]) -> list[dict]:
    """Every row of one instance (exact counts, then the learned maps per N and mode)."""
    seed, family, config, sampled_config, episodes = args
    inst = instance(seed, family)
    mx, my = inst.tasks[0]
    base = {
        "seed": seed,
        "family": inst.family,
        "n_states_x": mx.n_states,
        "n_actions_x": mx.n_actions,
        "n_states_y": my.n_states,
        "n_actions_y": my.n_actions,
        "start_states": sum(1 for p in mx.initial if p),
    }
    rng = np.random.default_rng([seed, 1])
    demos = {
        e: [
            tuple(sample_demonstrations(m, covering_policy(m), e, HORIZON, rng) for m in pair)
            for pair in inst.tasks[:-1]
        ]
        for e in episodes
    }
    sizes = (mx.n_states, mx.n_actions, my.n_states, my.n_actions)
    exact_fits = align_exact_prefixes(inst.tasks[:-1], N_VALUES, config, seed)
    sampled_fits = {e: align_sampled_prefixes(demos[e], N_VALUES, sizes, sampled_config, seed) for e in episodes}
    gamma_target = len(list(joint_reductions(inst.tasks[-1:])))
    rows = []
    for k, n in enumerate(N_VALUES):
        members = list(joint_reductions(inst.tasks[:n]))
        both = len(list(joint_reductions([*inst.tasks[:n], inst.tasks[-1]])))
        exact = {**base, "n_tasks": n, "gamma_n": len(members), "gamma_target": gamma_target}
        exact.update(gamma_n_and_target=both, subset=both == len(members), n_unseen=n_unseen(inst.tasks[:n]))
        fits = [("exact", config.sigma, "", exact_fits[k]), *(("sampled", "", e, sampled_fits[e][k]) for e in episodes)]
        for mode, sigma, e, fit in fits:
            rows.append({**exact, "mode": mode, "sigma": sigma, "episodes": e, **_outcome(inst, n, fit, members)})
    return rows


def _groups(rows: list[dict]) -> dict[tuple, list[dict]]:
    """The rows per (family, mode, episodes, N), in the tables' order."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r["family"], r["mode"], str(r["episodes"]), r["n_tasks"]), []).append(r)
    order = {f: i for i, f in enumerate(FAMILIES)}
    return dict(sorted(out.items(), key=lambda kv: (order[kv[0][0]], kv[0][1], kv[0][2].zfill(4), kv[0][3])))


def _label(key: tuple) -> dict:
    family, mode, episodes, n = key
    return {"family": family, "mode": mode if mode == "exact" else f"sampled ({episodes} ep)", "N": n}


def summary(rows: list[dict]) -> list[dict]:
    """Per (family, mode, episodes, N): instances, median |Γ(N)|, and the fractions of the table's booleans."""
    out = []
    for key, sel in _groups(rows).items():
        in_n = [r for r in sel if r["in_gamma_n"]]
        out.append(
            {
                **_label(key),
                "instances": len(sel),
                "median |Γ(N)|": float(np.median([r["gamma_n"] for r in sel])),
                "Γ(N) ⊆ Γ(target)": np.mean([r["subset"] for r in sel]),
                "learned in Γ(N)": np.mean([r["in_gamma_n"] for r in sel]),
                "learned on target": np.mean([r["on_target"] for r in sel]),
                "on target | in Γ(N)": np.mean([r["on_target"] for r in in_n]) if in_n else float("nan"),
                "planted": np.mean([r["planted"] for r in sel]),
            }
        )
    return out


def failures(rows: list[dict]) -> list[dict]:
    """Per (family, mode, episodes, N): the instances with states no objective can see, and the
    learned maps outside Γ(N), split by cause (unseen or seen states), into ties (kept loss below ``TIE_LOSS``)
    and local optima, and by the conditions ``check_reduction`` found violated."""
    out = []
    for key, sel in _groups(rows).items():
        bad = [r for r in sel if not r["in_gamma_n"]]
        kinds = [set(r["violated"].split()) for r in bad]
        out.append(
            {
                **_label(key),
                "with unseen states": sum(r["n_unseen"] > 0 for r in sel),
                "outside Γ(N)": len(bad),
                "cause unseen": sum(r["cause"] == "unseen" for r in bad),
                "cause seen": sum(r["cause"] == "seen" for r in bad),
                "ties": sum(float(r["loss"]) < TIE_LOSS for r in bad),
                "local optima": sum(float(r["loss"]) >= TIE_LOSS for r in bad),
                **{f"violate {c}": sum(c in k for k in kinds) for c in ("optimality", "surjectivity", "dynamics")},
            }
        )
    return out


def format_table(table: list[dict]) -> str:
    cols = list(table[0])
    cells = [
        [
            f"{v:.3f}"
            if isinstance(v, float) and c != "median |Γ(N)|"
            else f"{v:g}"
            if isinstance(v, float)
            else str(v)
            for c, v in r.items()
        ]
        for r in table
    ]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(cols, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def plot(table: list[dict], path: Path) -> None:
    """Left: median |Γ(N)| per family (exact; solid) and the fraction with Γ(N) ⊆ Γ(target) (dashed). Right: the
    fraction of learned maps in Γ(N) (solid) and on the target (dotted), per family and mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    exact = [r for r in table if r["mode"] == "exact"]
    ns = sorted({r["N"] for r in table})
    twin = left.twinx()
    for family in dict.fromkeys(r["family"] for r in exact):
        sel = [r for r in exact if r["family"] == family]
        line = left.plot([r["N"] for r in sel], [r["median |Γ(N)|"] for r in sel], "o-", label=family)
        twin.plot([r["N"] for r in sel], [r["Γ(N) ⊆ Γ(target)"] for r in sel], "s--", color=line[0].get_color())
    left.set(xscale="log", yscale="log", xlabel="alignment tasks N", ylabel="median |Γ(N)| (exact)", xticks=ns)
    twin.set_ylabel("fraction with Γ(N) ⊆ Γ(target) (dashed)")
    twin.set_ylim(0, 1.02)
    left.legend(fontsize=7, loc="upper right")
    left.set_title("exact: Γ shrinks, alignments generalise")
    for key in dict.fromkeys((r["family"], r["mode"]) for r in table):
        sel = [r for r in table if (r["family"], r["mode"]) == key]
        line = right.plot([r["N"] for r in sel], [r["learned in Γ(N)"] for r in sel], "o-", label=", ".join(key))
        right.plot([r["N"] for r in sel], [r["learned on target"] for r in sel], "x:", color=line[0].get_color())
    right.set(xscale="log", xlabel="alignment tasks N", ylabel="fraction of instances", ylim=(0, 1.02), xticks=ns)
    for ax in (left, right):
        ax.set_xticklabels(ns)
        ax.minorticks_off()  # a log axis labels its minor ticks ("3x10^0") otherwise
    medians = sorted({r["median |Γ(N)|"] for r in exact})
    left.set_yticks(medians, [f"{m:g}" for m in medians])
    right.set_title("learned maps: in Γ(N) (solid), on target (dotted)")
    right.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _name(r: Reduction, mx: FiniteMDP, my: FiniteMDP) -> str:
    phi = "".join(my.state_label(t) for t in r.phi)
    return f"{phi} / " + ",".join(my.action_label(a) for a in r.psi)


def teaching(out_dir: Path, config: FiniteConfig) -> None:
    """The docs' example: Figure 2's two tasks and a lift of them; every Γ listed, the learned maps placed
    in them, figures ``finite-regions.png`` and ``finite-maps.png`` under ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from alignability import joint_reductions
    from alignability.generators import figure2, figure2_wait

    mx, my, _ = figure2()
    wx, wy = figure2_wait()
    lifted = [lift(m, np.random.default_rng(LIFT_SEED), 2, 1)[0] for m in (my, wy)]
    families = {"Figure 2": [(mx, my), (wx, wy)], "Figure 2's expert, lifted": list(zip(lifted, (my, wy)))}
    fig, axes = plt.subplots(1, 2, figsize=(11, 6))
    maps = None
    for ax, (title, (task_a, task_b)) in zip(axes, families.items()):
        sets = {"Γ(A)": [task_a], "Γ(B)": [task_b], "Γ(A, B)": [task_a, task_b]}
        members = {k: set(joint_reductions(v)) for k, v in sets.items()}
        learned = {k: align_exact(v, config, seed=0) for k, v in sets.items()}
        rows = sorted(members["Γ(A)"] | members["Γ(B)"])
        print(f"\n{title}: " + ", ".join(f"|{k}| = {len(v)}" for k, v in members.items()))
        for k, v in members.items():
            print(f"  {k}: " + "; ".join(_name(r, *task_a) for r in sorted(v)))
        for k, fit in learned.items():
            r = fit.reduction
            where = [name for name, v in members.items() if r in v]
            print(f"  learned on {k[1:]}: {_name(r, *task_a)} (loss {fit.loss:.2g}), in {', '.join(where) or 'none'}")
            if r not in members[k]:
                for task, c in zip(k[2:-1].split(", "), fit.check(sets[k])):
                    for v in c.violations[:3]:
                        print(f"    task {task}: {v}")
        grid = np.array([[r in members[k] for k in sets] for r in rows], dtype=float)
        ax.imshow(grid, cmap="Blues", vmin=0, vmax=1.6, aspect="auto")
        for j, k in enumerate(sets):
            if learned[k].reduction in rows:
                ax.plot(j, rows.index(learned[k].reduction), "r*", ms=12)
        ax.set_xticks(range(3), [f"{k}\n{len(v)} maps" for k, v in members.items()])
        ax.set_yticks(range(len(rows)), [_name(r, *task_a) for r in rows], fontsize=6 if len(rows) > 20 else 8)
        ax.set_title(f"{title}: Γ per task (blue), learned maps (red stars)", fontsize=9)
        maps = maps or learned["Γ(A, B)"]
    fig.tight_layout()
    fig.savefig(out_dir / "finite-regions.png", dpi=110)
    plt.close(fig)
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.2))
    for ax, mat, rows_, cols, name in (
        (
            left,
            maps.f,
            [mx.state_label(s) for s in range(mx.n_states)],
            [my.state_label(s) for s in range(my.n_states)],
            "f",
        ),
        (
            right,
            maps.g,
            [my.action_label(a) for a in range(my.n_actions)],
            [mx.action_label(a) for a in range(mx.n_actions)],
            "g",
        ),
    ):
        ax.imshow(mat, cmap="Greys", vmin=0, vmax=1)
        for (i, j), v in np.ndenumerate(mat):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", color="tab:red", fontsize=8)
        ax.set_xticks(range(len(cols)), cols)
        ax.set_yticks(range(len(rows_)), rows_)
        ax.set_title(f"learned soft {name} (Figure 2, both tasks)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "finite-maps.png", dpi=110)
    plt.close(fig)


def _parsed(row: dict) -> dict:
    """A row read back from the CSV, with the types :func:`run_instance` gives it."""
    out = {**row, **{c: int(row[c]) for c in INTS}, **{c: row[c] == "True" for c in BOOLS}}
    out["episodes"] = int(row["episodes"]) if row["episodes"] else ""
    return out


def _done(path: Path) -> list[dict]:
    """The rows an earlier run left in ``path`` (for ``--resume``); a ValueError if its columns are not these."""
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise ValueError(f"--resume: {path} has other columns than this benchmark writes; give another --out")
        return [_parsed(r) for r in reader]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.discrete_alignment", description=__doc__.split("\n")[0])
    parser.add_argument("--instances", type=int, default=100, help="seeded instances (default 100)")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + instances - 1")
    parser.add_argument(
        "--families",
        nargs="+",
        choices=FAMILIES,
        default=list(DEFAULT_FAMILIES),
        help="instance families; seed s runs families[s %% len(families)] (default: ring lift)",
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 5 instances, 20 steps, 2 restarts")
    parser.add_argument("--sigma", choices=SIGMAS, default="discounted", help="objective 2's distribution (exact mode)")
    parser.add_argument(
        "--episodes", type=int, nargs="+", default=[2, 8, 32], help="demonstrations per domain and task"
    )
    parser.add_argument("--steps", type=int, default=300, help="exact mode's training steps (default 300)")
    parser.add_argument(
        "--restarts",
        type=int,
        default=32,
        help="exact mode's restarts (default 32: the 95%% target at N >= 2 needs them; 8 gave 89%% at N = 2)",
    )
    parser.add_argument("--sampled-steps", type=int, default=100, help="sampled mode's steps (default 100)")
    parser.add_argument("--sampled-restarts", type=int, default=4, help="sampled mode's restarts (default 4)")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/discrete_alignment"), help="CSV/PNG path stem"
    )
    parser.add_argument("--plot", type=Path, help="the plot's path (default <out>.png)")
    parser.add_argument(
        "--resume", action="store_true", help="append to <out>.csv, skipping the instances (seed, family) it holds"
    )
    parser.add_argument("--teaching", type=Path, help="instead: the docs' Figure 2 example, figures into this folder")
    args = parser.parse_args(argv)
    if args.teaching is not None:
        teaching(args.teaching, FiniteConfig(steps=300, restarts=8, sigma=args.sigma))
        return 0
    if args.quick:
        args.instances, args.steps, args.restarts = min(args.instances, 5), 20, 2
        args.sampled_steps, args.sampled_restarts = 20, 2
    for name in ("instances", "jobs", "steps", "restarts", "sampled_steps", "sampled_restarts"):
        if getattr(args, name) < 1:
            print(f"error: --{name.replace('_', '-')} must be >= 1 (got {getattr(args, name)})", file=sys.stderr)
            return 2
    if min(args.episodes) < 1:
        print(f"error: --episodes must be >= 1 (got {min(args.episodes)})", file=sys.stderr)
        return 2
    csv_path = args.out.with_suffix(".csv")
    try:
        earlier = _done(csv_path) if args.resume else []
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    config = FiniteConfig(steps=args.steps, restarts=args.restarts, sigma=args.sigma)
    sampled = FiniteConfig(steps=args.sampled_steps, restarts=args.sampled_restarts)
    seeds = range(args.first_seed, args.first_seed + args.instances)
    units = [(s, args.families[s % len(args.families)]) for s in seeds]
    rows = [r for r in earlier if (r["seed"], r["family"]) in set(units)]
    held = {(r["seed"], r["family"]) for r in earlier}
    work = [(s, family, config, sampled, tuple(args.episodes)) for s, family in units if (s, family) not in held]
    start = time.perf_counter()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(csv_path, "a" if earlier else "w", newline="") as fh, _pool(args.jobs) as pool:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        if not earlier:
            writer.writeheader()
        progress = tqdm(total=len(work), desc="instances", file=sys.stderr, disable=not sys.stderr.isatty())
        for found in pool.imap(run_instance, work):
            rows.extend(found)
            writer.writerows(found)
            fh.flush()
            progress.update()
        progress.close()
    wall = time.perf_counter() - start
    table = summary(rows)
    plot(table, args.plot or args.out.with_suffix(".png"))
    print(format_table(table))
    print()
    print(format_table(failures(rows)))
    print(
        f"{len(units)} instances ({len(work)} run now), exact {args.steps} steps x {args.restarts} restarts "
        f"(sigma={args.sigma}), sampled {args.sampled_steps} x {args.sampled_restarts}, "
        f"{args.jobs} job(s): wall time {wall:.0f} s; wrote {csv_path} and {args.plot or args.out.with_suffix('.png')}"
    )
    return 0


def _quiet_worker() -> None:
    """Pool workers: one torch thread each (the pool is the parallelism) and no SIGINT of their own, so
    an interrupt reaches the parent, which ends the pool, instead of killing workers mid-write."""
    import torch

    torch.set_num_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool(jobs: int):
    """``jobs`` spawned workers (torch is not fork-safe), or this process for ``--jobs 1``.

    A SIGTERM to the parent becomes ``SystemExit``, so leaving the ``with`` block terminates the workers:
    a parent killed outright leaves them running, and each then dies of a broken pipe when it sends its
    result (the broken-pipe errors of a run whose parent was killed)."""
    if jobs == 1:
        return _Serial()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    return mp.get_context("spawn").Pool(jobs, initializer=_quiet_worker)


class _Serial:
    """``Pool``'s ``imap`` in this process (``--jobs 1``)."""

    def __enter__(self) -> _Serial:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def imap(self, fn, items):
        return map(fn, items)


if __name__ == "__main__":
    raise SystemExit(main())
