"""The README's tour, end to end, as a new user runs it: every command of its ``A tour`` block, in a fresh working
directory, with relative paths and the default datasets root (``./datasets``). Slow commands get extra flags
that make them small (:data:`SMALLER`); the README's own flags are kept, so a flag the README names that stops
working fails here. And the times the README states are those measured (docs/experiments/command-times.md)."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import benchmarks.command_times

README = Path(__file__).resolve().parents[1] / "README.md"
RECORD = README.parent / "docs" / "experiments" / "command-times.md"

# Flags appended to the README's commands so that the tour runs in a minute or two.
SMALLER: dict[str, list[str]] = {
    "alignability audit": ["--max-states", "1"],
    "gama data make": ["--no-progress"],
    "gama align": [
        "--model-steps",
        "200",
        "--pretrain-steps",
        "100",
        "--align-steps",
        "300",
        "--inverse-steps",
        "50",
        "--eval-every",
        "50",
        "--no-progress",
    ],
    "gama evaluate": ["--bc-steps", "100", "--rollouts", "1", "--state-episodes", "1", "--no-progress"],
    "gama table1": ["--pairs", "pen-pen", "--methods", "cca", "random", "--no-progress"],
}

# What each command must print (a regular expression searched in its standard output).
EXPECTED: dict[str, str] = {
    "alignability demo": r"reductions",
    "alignability solve": r"V\*",
    "alignability reductions": r"9 reductions",
    "alignability audit": r"theorem",
    "gama envs": r"pair pen-pen",
    "gama data make": r"wrote .*datasets/dail/pen-pen",
    "gama align": r"pen-pen seed 0: finished; best GAMA loss [0-9.e+-]+ at step \d+",
    "gama evaluate": r"state-map error .*: \d+\.\d{4}",
    "gama table1": r"wrote results/table1-quick/table1\.csv",
}


def tour_commands() -> list[str]:
    return benchmarks.command_times.tour_commands(README.read_text())


def _program(command: str) -> str:
    return next(p for p in sorted(SMALLER.keys() | EXPECTED.keys(), key=len, reverse=True) if command.startswith(p))


def test_every_tour_command_is_checked():
    commands = tour_commands()
    assert len(commands) >= 9
    assert {_program(c) for c in commands} == set(EXPECTED)


def test_readme_tour_runs_from_a_fresh_directory(tmp_path: Path):
    env = {k: v for k, v in os.environ.items() if k != "MINARI_DATASETS_PATH"}
    env.update(OMP_NUM_THREADS="1", MUJOCO_GL="egl")
    bindir = Path(sys.executable).parent
    for command in tour_commands():
        program = _program(command)
        words = shlex.split(command)
        argv = [str(bindir / words[0]) if (bindir / words[0]).exists() else words[0], *words[1:]]
        done = subprocess.run(
            argv + SMALLER.get(program, []),
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert done.returncode == 0, f"{command}: exit {done.returncode}\n{done.stderr[-3000:]}"
        assert "Traceback" not in done.stderr, f"{command}:\n{done.stderr[-3000:]}"
        assert re.search(EXPECTED[program], done.stdout), f"{command} printed:\n{done.stdout[-3000:]}"
    # What the tour made is where a user looks for it, relative to the working directory.
    saved = sorted(path.name for path in (tmp_path / "mdps").iterdir())
    assert saved == ["figure2_wait_x.json", "figure2_wait_y.json", "figure2_x.json", "figure2_y.json"]
    assert "--save also writes its four MDPs" in README.read_text()  # as the README's first tour line says
    assert (tmp_path / "datasets" / "dail" / "pen-pen" / "namespace_metadata.json").is_file()
    evaluation = json.loads((tmp_path / "runs" / "pen-pen" / "0" / "evaluation.json").read_text())
    assert set(evaluation["target"]) == {"swingup+0.3", "swingup-0.3"}
    rows = (tmp_path / "results" / "table1-quick" / "table1.csv").read_text().splitlines()
    assert [r.split(",")[:2] for r in rows[1:]] == [["pen-pen", "cca"], ["pen-pen", "random"]]


def test_readme_times_are_the_measured_ones():
    """Every time the README states is within 20% of the recorded measurement, and every tour command measured
    at 30 s or more has one."""
    claims = benchmarks.command_times.claimed_seconds(README.read_text())
    record = {c: float(s) for c, s in re.findall(r"^\| `([^`]+)` \| (\d+(?:\.\d+)?) \|", RECORD.read_text(), re.M)}
    assert len(claims) >= 5, claims
    for command, claim in claims.items():
        assert command in record, f"the README gives {command!r} a time that {RECORD.name} does not record"
        assert abs(claim - record[command]) <= 0.2 * record[command], (command, claim, record[command])
    slow = [c for c in tour_commands() if record.get(c, 0) >= 30 and c not in claims]
    assert not slow, f"the README gives no time for {slow}, measured at 30 s or more"
