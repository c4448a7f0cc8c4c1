"""How long the README's commands take, against the times the README states: every command of its ``A tour``
block, in order, from a fresh directory with relative paths and the default datasets root (as a new user runs
them), then each other command the README gives a time for (``gama dail --quick``).

    python -m benchmarks.command_times [--full]

Prints one row per command: the README's claim, the measured wall seconds and their ratio, with the load
average before and after (the machine should be otherwise idle). ``--full`` also runs the commands whose claim is
for their full settings (``gama align`` without ``--quick``). The measured times are recorded in
docs/experiments/command-times.md, which ``tests/test_tour.py`` holds the README's claims to (within
20%).
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
_TIME = r"about (\d+(?:\.\d+)?) (s|min)\b"


def _tour_block(readme: str) -> list[str]:
    """The lines of the README's ``A tour`` code block."""
    section = readme.split("## A tour", 1)[1]
    return re.search(r"```bash\n(.*?)```", section, re.S).group(1).splitlines()


def tour_commands(readme: str) -> list[str]:
    """The commands of the README's ``A tour`` code block, comments removed."""
    return [line.split("#", 1)[0].strip() for line in _tour_block(readme) if line.split("#", 1)[0].strip()]


def _seconds(number: str, unit: str) -> float:
    return float(number) * (60 if unit == "min" else 1)


def claimed_seconds(readme: str) -> dict[str, float]:
    """Each command the README gives a time for, and that time in seconds: a tour line's comment ``about N min``
    (or ``N s``; ``without --quick about N min`` is the same command's full run), and a backticked command in the
    prose followed by a parenthesis holding ``about N min``."""
    claims: dict[str, float] = {}
    for line in _tour_block(readme):
        command, _, comment = (part.strip() for part in line.partition("#"))
        quick, _, full = comment.partition("without --quick")
        if found := re.search(_TIME, quick):
            claims[command] = _seconds(*found.groups())
        if found := re.search(_TIME, full):
            claims[" ".join(w for w in command.split() if w != "--quick")] = _seconds(*found.groups())
    for command, note in re.findall(r"`((?:gama|alignability) [^`]+)` \(([^)]*)\)", readme):
        if command not in claims and (found := re.search(_TIME, note)):
            claims[command] = _seconds(*found.groups())
    return claims


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--full", action="store_true", help="also run the commands timed at their full settings")
    args = parser.parse_args()
    readme = README.read_text()
    claims = claimed_seconds(readme)
    tour = tour_commands(readme)
    commands = tour + [c for c in claims if c not in tour and (args.full or "--quick" in c)]
    env = {k: v for k, v in os.environ.items() if k != "MINARI_DATASETS_PATH"}
    env["MUJOCO_GL"] = "egl"
    bindir = Path(sys.executable).parent
    print(f"load average before: {os.getloadavg()[0]:.2f}", flush=True)
    print("| command | README says (s) | measured (s) | measured / README |")
    print("|---|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as cwd:
        for command in commands:
            words = shlex.split(command)
            argv = [str(bindir / words[0]) if (bindir / words[0]).exists() else words[0], *words[1:]]
            started = time.perf_counter()
            done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=False)
            seconds = time.perf_counter() - started
            if done.returncode != 0:
                sys.exit(f"{command}: exit {done.returncode}\n{done.stderr[-2000:]}")
            claim = claims.get(command)
            ratio = f"{seconds / claim:.2f}" if claim else "-"
            print(f"| `{command}` | {claim if claim else '-'} | {seconds:.0f} | {ratio} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
