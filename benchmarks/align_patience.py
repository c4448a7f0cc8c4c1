"""Benchmark: what ``GamaConfig.align_patience`` would have saved and cost on finished runs, replayed from their logs.

A run stopped by ``align_patience`` is the full run's prefix (the rates decay over all ``align_steps`` either way),
so its log is the full log cut at the stopping evaluation, and its kept maps are those of the lowest GAMA loss before
it. Replaying each restart's ``log.csv`` is therefore exact for what the option does: for each patience, the share of
the align stage run, the share of all the restarts' logged seconds saved, how many restarts keep the same maps, and the
logged ``truth_error`` (Table 1's metric on the evaluation states, never used to select) of the kept maps against the
full run's. Not replayed: how a seed combines its restarts (the mean of agreeing restarts needs their maps).

    python -m benchmarks.align_patience --runs DIR [DIR ...] [--patience 5 10 20 40]

DIR: anything holding GAMA run directories (``gama align`` outputs, a ``gama table1`` or ``gama dail`` output), searched
for every ``log.csv`` beside an ``alignment.json``.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def evaluations(log: Path) -> tuple[list[tuple[int, float, float, float]], float]:
    """The align stage's evaluations of one restart's log, (step, GAMA loss, truth error or nan, seconds since the
    restart began), and the restart's seconds in all, both summed over resumed processes."""
    rows, elapsed, last = [], 0.0, 0.0
    with open(log, newline="") as fh:
        for row in csv.DictReader(fh):
            seconds = float(row["seconds"])
            elapsed += seconds - last if seconds >= last else seconds  # a resumed process counts from 0 again
            last = seconds
            if row["stage"] == "align" and row["gama"]:
                truth = float(row["truth_error"]) if row["truth_error"] else math.nan
                rows.append((int(row["step"]), float(row["gama"]), truth, elapsed))
    return rows, elapsed


def replay(
    rows: Sequence[tuple[int, float, float, float]], patience: int, start: int, eval_every: int
) -> tuple[int, tuple[float, int, float]]:
    """Where ``align_patience = patience`` stops the stage (the step; the last evaluation if it never does) and
    the kept (GAMA loss, step, truth error); ``start`` is the global step from which selection counts."""
    best = (math.inf, -1, math.nan)
    for step, loss, truth, _ in rows:
        if step >= start and loss < best[0]:
            best = (loss, step, truth)
        elif patience and step >= start and step - best[1] >= patience * eval_every:
            return step, best
    return rows[-1][0], best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="directories holding GAMA runs")
    parser.add_argument("--patience", nargs="+", type=int, default=[5, 10, 20, 40], help="evaluations to wait")
    args = parser.parse_args(argv)
    by_pair: dict[str, list[tuple[list, float, dict]]] = {}
    found = {Path(p) for d in args.runs for p in glob.glob(str(d / "**" / "log.csv"), recursive=True)}  # links too
    if not found:
        parser.error(f"no log.csv under {' '.join(map(str, args.runs))}: --runs takes directories holding GAMA runs")
    for log in sorted(found):
        if not (log.parent / "alignment.json").exists():
            continue  # an unfinished run
        spec = json.loads((log.parent / "alignment.json").read_text())
        rows, total = evaluations(log)
        if rows:
            by_pair.setdefault(spec["pair"], []).append((rows, total, spec["config"]))
    print(
        "| pair | restarts | full run's kept maps at (min, median, max) | patience | align stage run | seconds saved | "
        "same maps kept | truth error: full -> stopped (mean) | worst truth change | worst GAMA-loss change |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for pair, runs in by_pair.items():
        for patience in args.patience:
            run_share, kept_at, saved, same, full_truth, truth, d_truth, d_loss = [], [], [], 0, [], [], [], []
            for evals, total, config in runs:
                begin = config["model_steps"] + config["pretrain_steps"]
                start = begin + math.ceil(config["select_after"] * config["align_steps"])
                stop, kept = replay(evals, patience, start, config["eval_every"])
                _, full = replay(evals, 0, start, config["eval_every"])
                run_share.append((stop - begin) / config["align_steps"])
                kept_at.append((full[1] - begin) / config["align_steps"])
                after = [r[3] for r in evals if r[0] >= stop]
                saved.append((after[-1] - after[0], total))
                same += kept[1] == full[1]
                full_truth.append(full[2])
                truth.append(kept[2])
                d_truth.append(kept[2] - full[2])
                d_loss.append(kept[0] - full[0])
            have_truth = not all(math.isnan(t) for t in truth)
            at = ", ".join(f"{q:.2f}" for q in np.quantile(kept_at, [0, 0.5, 1]))
            saved_share = sum(a for a, _ in saved) / sum(t for _, t in saved)
            print(
                f"| {pair} | {len(runs)} | {at} | {patience} | {np.mean(run_share):.2f} | {saved_share:.2f} | "
                f"{same}/{len(runs)} | "
                + (
                    f"{np.nanmean(full_truth):.4f} -> {np.nanmean(truth):.4f} | {np.nanmax(d_truth):+.4f}"
                    if have_truth
                    else "no ground truth | "
                )
                + f" | {max(d_loss):+.4f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
