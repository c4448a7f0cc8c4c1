"""Benchmark: the mean of a GAMA run's restarts' state maps against the restart its GAMA loss kept.

For each run directory (a ``gama align`` or ``gama table1`` run with ``restarts`` >= 2, holding
``restart-0``, ``restart-1``, ...), Table 1's error on the expert's rollouts of every restart, of the kept
map (the baseline: the lowest GAMA loss, what ``align`` returns without ``average_restarts_within``), and of
the mean of all restarts' maps, with the ratio mean / kept (below 1: the mean is the better map), and how far
apart the restarts' maps are.

    python -m benchmarks.gama_restarts RUN_DIR ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gama.alignment import Alignment
from gama.metrics import expert_states, state_map_error


def error(mapped: np.ndarray, pair: str, obs: np.ndarray) -> float:
    """Table 1's error of the already mapped states ``mapped`` of ``obs``."""
    return state_map_error(lambda _: mapped, pair, obs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="run directories with restart-K subdirectories")
    args = parser.parse_args()

    print("| run | restarts' errors | kept | mean of the maps | mean / kept | restarts apart |")
    print("|---|---|---|---|---|---|")
    states: dict[tuple, np.ndarray] = {}
    for run in args.runs:
        restarts = [Alignment.load(d) for d in sorted(Path(run).glob("restart-*"))]
        if len(restarts) < 2:
            raise SystemExit(f"{run}: no restart-K directories to compare (was it fitted with restarts >= 2?)")
        kept, pair, tasks = Alignment.load(run).info["restart"], restarts[0].pair, restarts[0].info["tasks"]
        if (pair, tuple(tasks)) not in states:
            states[pair, tuple(tasks)] = expert_states(pair, tasks)
        obs = states[pair, tuple(tasks)]
        maps = [r.map_states(obs) for r in restarts]
        errors = [error(m, pair, obs) for m in maps]
        kept_error, mean_error = errors[kept], error(np.mean(maps, axis=0), pair, obs)
        apart = np.mean([np.linalg.norm(a - b, axis=1).mean() for i, a in enumerate(maps) for b in maps[i + 1 :]])
        print(
            f"| {run} | {', '.join(f'{e:.4f}' for e in errors)} | {kept_error:.4f} | {mean_error:.4f} | "
            f"{mean_error / kept_error:.3f} | {apart:.4f} |"
        )


if __name__ == "__main__":
    main()
