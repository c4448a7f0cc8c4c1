"""Experiment: GAMA's learned maps held against the exact Γ on finite MDPs, for N = 1, 2, 4, 8 alignment tasks.

Each seeded instance is a family of 9 tasks on shared dynamics (uniform start, gamma = 9/10) and a self
domain built once from the expert domain, the same for every task. Even seeds: the expert walks a
6-state ring (forward, back, stay; a symmetric domain, so one task leaves several alignments), each task
rewards 2 random pairs, and the self domain is a relabelled copy. Odd seeds: a random 3-state, 2-action
expert domain with random 0/1 rewards, lifted to 2 copies of every state and 1 or 2 of every action;
both as :func:`alignability.generators.relabel` / :func:`~alignability.generators.lift`
(the constructions behind ``alignability.strategies``). Tasks 1..N are the alignment tasks, task 9 the
held-out target. Per instance and N the table records, exactly:

- ``gamma_n`` = |Γ(tasks 1..N)| and ``gamma_target`` = |Γ(target)| (:func:`count_joint_reductions`);
  ``subset``: Γ(N) ⊆ Γ(target), i.e. |Γ(N ∪ target)| = |Γ(N)| (every joint alignment generalises);
- for the maps learned by :func:`gama.finite.align_exact` (``mode = exact``) and by
  :func:`gama.finite.align_sampled` from ``episodes`` demonstrations per domain and task
  (``mode = sampled``): ``in_gamma_n`` (a reduction for every alignment task, by
  :func:`check_reduction`), ``on_target`` (a reduction for the held-out task), ``planted`` (equal to
  the planted map), the conditions violated and the first violation ``check_reduction`` lists.

A learned map outside Γ(N) is counted a *tie* when its kept loss is below ``TIE_LOSS`` (both objectives
about zero at a map that is not a reduction: the objectives cannot tell it from one), and a *local
optimum* otherwise (every restart stopped at a positive loss).

    python -m benchmarks.discrete_alignment [--instances 100] [--first-seed 0] [--jobs 2] [--quick]
        [--sigma discounted] [--episodes 2 8 32] [--out benchmarks/results/discrete_alignment] [--plot PNG]

writes ``<out>.csv`` (one row per instance, N, mode and demonstration count, appended as each instance
finishes, so an interrupted run keeps what it finished) and the plot (``<out>.png`` unless ``--plot``),
and prints the summary table, the failures table and the wall time.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import signal
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from tqdm import tqdm

from alignability import FiniteMDP, Reduction, check_reduction, count_joint_reductions, covering_policy
from alignability.generators import lift, relabel
from gama.finite import (
    SIGMAS,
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
COLUMNS = (
    "seed",
    "family",
    "n_states_x",
    "n_actions_x",
    "n_states_y",
    "n_actions_y",
    "n_tasks",
    "gamma_n",
    "gamma_target",
    "gamma_n_and_target",
    "subset",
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
)
TIE_LOSS = 0.01  # a failure whose kept loss is below this is a tie the objectives cannot break


@dataclass(frozen=True)
class Instance:
    seed: int
    family: str
    tasks: list[tuple[FiniteMDP, FiniteMDP]]  # N_VALUES[-1] alignment tasks, then the target
    planted: Reduction


def instance(seed: int) -> Instance:
    """Nine tasks (8 alignment, 1 target) on one pair of domains with a planted reduction."""
    rng = np.random.default_rng(seed)
    family = ("ring", "lift")[seed % 2]
    initial = [Fraction(1, RING)] * RING if family == "ring" else None
    if family == "ring":  # a 6-ring (forward, back, stay), 2 rewarded pairs per task, relabelled
        transitions = [[(s + 1) % RING, (s - 1) % RING, s] for s in range(RING)]
        rewards = []
        for _ in range(N_VALUES[-1] + 1):
            table = np.zeros(RING * 3, dtype=int)
            table[rng.choice(RING * 3, 2, replace=False)] = 1
            rewards.append(table.reshape(RING, 3).tolist())
    else:  # a random 3-state, 2-action domain, 0/1 rewards, lifted
        transitions = rng.integers(3, size=(3, 2)).tolist()
        initial = [Fraction(1, 3)] * 3
        rewards = [(rng.random((3, 2)) < 0.3).astype(int).tolist() for _ in range(N_VALUES[-1] + 1)]
    experts = [FiniteMDP(transitions, r, initial, Fraction(9, 10)) for r in rewards]
    if family == "ring":
        sp, ap = rng.permutation(RING), rng.permutation(3)
        selves = [relabel(my, sp, ap) for my in experts]
        planted = Reduction(tuple(int(v) for v in np.argsort(sp)), tuple(int(v) for v in np.argsort(ap)))
    else:
        copies, lift_seed = int(rng.integers(1, 3)), int(rng.integers(2**32))
        lifted = [lift(my, np.random.default_rng(lift_seed), 2, copies) for my in experts]
        selves, planted = [m for m, _ in lifted], lifted[0][1]
    return Instance(seed, family, list(zip(selves, experts)), planted)


def _outcome(inst: Instance, n_tasks: int, learned) -> dict:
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
    }


def run_instance(args: tuple[int, FiniteConfig, FiniteConfig, tuple[int, ...]]) -> list[dict]:
    """Every row of one instance (exact counts, then the learned maps per N and mode)."""
    seed, config, sampled_config, episodes = args
    inst = instance(seed)
    mx, my = inst.tasks[0]
    base = {
        "seed": seed,
        "family": inst.family,
        "n_states_x": mx.n_states,
        "n_actions_x": mx.n_actions,
        "n_states_y": my.n_states,
        "n_actions_y": my.n_actions,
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
    gamma_target = count_joint_reductions(inst.tasks[-1:])
    rows = []
    for k, n in enumerate(N_VALUES):
        gamma_n = count_joint_reductions(inst.tasks[:n])
        both = count_joint_reductions([*inst.tasks[:n], inst.tasks[-1]])
        exact = {**base, "n_tasks": n, "gamma_n": gamma_n, "gamma_target": gamma_target}
        exact.update(gamma_n_and_target=both, subset=both == gamma_n)
        fit = exact_fits[k]
        rows.append({**exact, "mode": "exact", "sigma": config.sigma, "episodes": "", **_outcome(inst, n, fit)})
        for e in episodes:
            fit = sampled_fits[e][k]
            rows.append({**exact, "mode": "sampled", "sigma": "", "episodes": e, **_outcome(inst, n, fit)})
    return rows


def summary(rows: list[dict]) -> list[dict]:
    """Per (mode, episodes, N): instances, median |Γ(N)|, and the fractions of the table's booleans."""
    out = []
    keys = sorted(
        {(r["mode"], str(r["episodes"]), r["n_tasks"]) for r in rows}, key=lambda k: (k[0], k[1].zfill(4), k[2])
    )
    for mode, episodes, n in keys:
        sel = [r for r in rows if (r["mode"], str(r["episodes"]), r["n_tasks"]) == (mode, episodes, n)]
        in_n = [r for r in sel if r["in_gamma_n"]]
        out.append(
            {
                "mode": mode if mode == "exact" else f"sampled ({episodes} ep)",
                "N": n,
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
    """Per (mode, episodes, N): the learned maps outside Γ(N), split into ties (kept loss below
    ``TIE_LOSS``) and local optima, and by the conditions ``check_reduction`` found violated."""
    out = []
    for line in summary(rows):
        mode, _, episodes = line["mode"].partition(" (")
        episodes = episodes.removesuffix(" ep)")
        sel = [
            r
            for r in rows
            if r["mode"] == mode
            and str(r["episodes"]) == episodes
            and r["n_tasks"] == line["N"]
            and not r["in_gamma_n"]
        ]
        kinds = [set(r["violated"].split()) for r in sel]
        out.append(
            {
                "mode": line["mode"],
                "N": line["N"],
                "outside Γ(N)": len(sel),
                "ties": sum(float(r["loss"]) < TIE_LOSS for r in sel),
                "local optima": sum(float(r["loss"]) >= TIE_LOSS for r in sel),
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    exact = [r for r in table if r["mode"] == "exact"]
    ns = [r["N"] for r in exact]
    left.plot(ns, [r["median |Γ(N)|"] for r in exact], "o-k")
    left.set(xscale="log", yscale="log", xlabel="alignment tasks N", ylabel="median |Γ(N)| (exact)", xticks=ns)
    left.set_xticklabels(ns)
    twin = left.twinx()
    twin.plot(ns, [r["Γ(N) ⊆ Γ(target)"] for r in exact], "s--", color="tab:green")
    twin.set_ylabel("fraction with Γ(N) ⊆ Γ(target)", color="tab:green")
    twin.set_ylim(0, 1.02)
    left.set_title("exact: Γ shrinks, alignments generalise")
    for mode in dict.fromkeys(r["mode"] for r in table):
        sel = [r for r in table if r["mode"] == mode]
        line = right.plot([r["N"] for r in sel], [r["learned in Γ(N)"] for r in sel], "o-", label=f"{mode}: in Γ(N)")
        right.plot([r["N"] for r in sel], [r["learned on target"] for r in sel], "x:", color=line[0].get_color())
    right.set(xscale="log", xlabel="alignment tasks N", ylabel="fraction of instances", ylim=(0, 1.02), xticks=ns)
    right.set_xticklabels(ns)
    for ax in (left, right):
        ax.minorticks_off()  # a log axis labels its minor ticks ("3x10^0") otherwise
    medians = sorted({r["median |Γ(N)|"] for r in exact})
    left.set_yticks(medians, [f"{m:g}" for m in medians])
    right.set_title("learned maps: in Γ(N) (solid), on target (dotted)")
    right.legend(fontsize=7, loc="lower right")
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.discrete_alignment", description=__doc__.split("\n")[0])
    parser.add_argument("--instances", type=int, default=100, help="seeded instances (default 100)")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + instances - 1")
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
    config = FiniteConfig(steps=args.steps, restarts=args.restarts, sigma=args.sigma)
    sampled = FiniteConfig(steps=args.sampled_steps, restarts=args.sampled_restarts)
    seeds = range(args.first_seed, args.first_seed + args.instances)
    work = [(s, config, sampled, tuple(args.episodes)) for s in seeds]
    start = time.perf_counter()
    rows: list[dict] = []
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out.with_suffix(".csv"), "w", newline="") as fh, _pool(args.jobs) as pool:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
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
        f"{args.instances} instances, exact {args.steps} steps x {args.restarts} restarts (sigma={args.sigma}), "
        f"sampled {args.sampled_steps} x {args.sampled_restarts}, "
        f"{args.jobs} job(s): wall time {wall:.0f} s; wrote {args.out.with_suffix('.csv')} and "
        f"{args.plot or args.out.with_suffix('.png')}"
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
