"""Table 1's accuracy of GAMA's two training loops: the one-task loop (Algorithm 1 as written) and ``batched_tasks``,
per pair and seed, on Table 1's protocol (its split, scoring and ``GamaConfig.for_pair`` defaults, f^-1 not trained).

    python -m benchmarks.gama_batched_accuracy --root DIR --out OUT [--pairs pen-pen ...] [--seeds 2] [--workers 2]
        [--modes loop batched]

Each mode's fits go to ``OUT/<mode>/`` (a Table 1 results directory: resumable, and ``gama table1 --out`` reads it);
the table prints each seed's error on the expert's rollouts and on the held-out demonstrations, and the batched
mode's ratio to the loop where both ran.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gama import table1

MODES = {"loop": False, "batched": True}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", required=True, help="datasets root holding the pairs' full task sets")
    parser.add_argument("--out", type=Path, required=True, help="output directory (one Table 1 directory per mode)")
    parser.add_argument("--pairs", nargs="+", default=["pen-pen", "reach2-reach2tp2"])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--modes", nargs="+", choices=list(MODES), default=list(MODES))
    args = parser.parse_args(argv)
    found: dict[str, dict] = {}
    for mode in args.modes:
        config = table1.full_config(pairs=tuple(args.pairs), methods=("gama",), seeds=args.seeds,
                                    gama={"inverse_steps": 0, "batched_tasks": MODES[mode]})  # fmt: skip
        found[mode] = table1.run(config, args.out / mode, args.root, progress=False, workers=args.workers)
    print(f"{'pair':<18}{'mode':<9}{'seed':>5}{'expert rollouts':>17}{'held-out':>10}")
    for pair in args.pairs:
        for mode, results in found.items():
            for seed in range(args.seeds):
                main_row = results["errors"][pair]["gama"][str(seed)]
                held = results["errors_held_out"][pair]["gama"][str(seed)]
                print(f"{pair:<18}{mode:<9}{seed:>5}{main_row:>17.4f}{held:>10.4f}")
        if len(found) == 2:
            ratio = [found["batched"]["errors"][pair]["gama"][str(s)] / found["loop"]["errors"][pair]["gama"][str(s)]
                     for s in range(args.seeds)]  # fmt: skip
            print(f"{pair:<18}batched / loop on the expert's rollouts: {np.mean(ratio):.2f} (per seed {ratio})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
