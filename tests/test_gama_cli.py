"""The ``gama`` command line as a user meets it: every mistake one line on stderr with exit status 2 (never a
traceback), Ctrl-C one line with 130, ``--json`` valid JSON on every command that prints a table, and ``import
gama`` enough for ``gymnasium.make``."""

from __future__ import annotations

import contextlib
import fcntl
import importlib
import json
import os
import pty
import shutil
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest
from cli_fixtures import TINY_ALIGN

from gama import cli


@pytest.fixture
def root(pen_pen_root: Path) -> Path:
    return pen_pen_root


@pytest.fixture
def run(pen_pen_run: Path) -> Path:
    return pen_pen_run


def _refused(capsys, argv: list[str], *needles: str) -> str:
    """Run ``gama argv``; it must exit 2 with exactly one line on stderr that names every needle."""
    try:
        status = cli.main(argv)
    except SystemExit as stop:  # argparse's own refusals
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2, (argv, status, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith("gama ") and ": error: " in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["data", "make", "nopair"], ["unknown pair 'nopair'", "pen-pen"]),
        (["align", "nopair", "--out", "x"], ["unknown pair 'nopair'"]),
        (["table1", "--pairs", "nopair"], ["unknown pair 'nopair'"]),
        (["envs", "--domains", "nodomain"], ["unknown domain(s) nodomain", "reach2"]),
        (["table1", "--methods", "nomethod"], ["--methods", "invalid choice: 'nomethod'"]),
        (["data", "make", "pen-pen", "--transitions", "-5"], ["--transitions", ">= 1"]),
        (["data", "make", "pen-pen", "--transitions", "0"], ["--transitions", ">= 1"]),
        (["data", "make", "pen-pen", "--episodes", "x"], ["--episodes", "expected an integer"]),
        (["align", "pen-pen", "--out", "x", "--max-steps", "-1"], ["--max-steps", ">= 0"]),
        (["align", "pen-pen", "--out", "x", "--align-steps", "-3"], ["align_steps", ">= 1"]),
        (["align", "pen-pen", "--out", "x", "--map-hidden", "0,4"], ["--map-hidden", ">= 1"]),
        (["evaluate", "x", "--rollouts", "0"], ["--rollouts", ">= 1"]),
        (["evaluate", "x", "--bc-steps", "-5"], ["--bc-steps", ">= 1"]),
        (["table1", "--seeds", "0"], ["--seeds", ">= 1"]),
        (["evaluate", "no/such/run"], ["no/such/run", "alignment"]),
        (["dail", "--gama", "align_patience=x"], ["--gama", "align_patience takes int values"]),
        (["table1", "--gama", "no_such_field=1"], ["--gama", "FIELD=VALUE", "align_patience"]),
        (["table1", "--gama", "lr_decay=maybe"], ["--gama", "lr_decay takes bool values"]),
        (["dail", "--gama", "align_patience=-1"], ["--gama", "align_patience must be >= 0"]),
    ],
)
def test_a_mistake_is_one_line_and_exit_2(capsys, argv, needles):
    _refused(capsys, argv, *needles)


def test_missing_and_damaged_data_and_runs(capsys, root: Path, run: Path, tmp_path: Path):
    empty = tmp_path / "empty"
    _refused(
        capsys,
        ["align", "pen-pen", "--out", str(tmp_path / "a"), "--root", str(empty)],
        "pen-pen",
        "gama data make pen-pen",
    )
    _refused(capsys, ["data", "info", "pen-pen", "--root", str(empty)], "gama data make pen-pen")
    damaged = tmp_path / "damaged"
    (damaged / "dail" / "pen-pen").mkdir(parents=True)
    (damaged / "dail" / "pen-pen" / "namespace_metadata.json").write_text("{not json")
    _refused(capsys, ["data", "info", "pen-pen", "--root", str(damaged)], "pen-pen")
    broken = tmp_path / "broken-run"
    broken.mkdir()
    shutil.copy(run / "alignment.pt", broken / "alignment.pt")
    (broken / "alignment.json").write_text((run / "alignment.json").read_text()[:40])
    _refused(capsys, ["evaluate", str(broken), "--root", str(root)], "broken-run")


def test_a_checkpoint_or_alignment_without_its_checksum_is_refused(capsys, root: Path, run: Path, tmp_path: Path):
    """Deleting the recorded checksum (or replacing it with a non-string) is no way to load edited content: the
    file cannot be verified, so it is refused in one line naming it and the remedy."""
    import torch

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    spec = json.loads((copy / "alignment.json").read_text())
    for recorded in ({}, {"weights_sha256": None}, {"weights_sha256": 7}):
        spec.pop("weights_sha256", None)
        (copy / "alignment.json").write_text(json.dumps({**spec, **recorded}))
        _refused(
            capsys,
            ["evaluate", str(copy), "--root", str(root)],
            "alignment.pt: its checksum record is missing",
            "cannot be verified",
            "rerun the `gama align` command",
        )
    checkpoint = copy / "restart-1" / "checkpoint.pt"  # pen-pen's default of two restarts keeps one each
    state = torch.load(checkpoint, weights_only=True)
    del state["sha256"]
    torch.save(state, checkpoint)
    _refused(
        capsys,
        ["align", "pen-pen", "--out", str(copy), "--root", str(root), *TINY_ALIGN],
        "checkpoint.pt: its checksum record is missing",
        "cannot be verified",
        "delete it",
    )


def test_an_unwritable_output_is_one_line(capsys, root: Path, tmp_path: Path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _refused(
        capsys, ["align", "pen-pen", "--out", str(blocker / "run"), "--root", str(root), *TINY_ALIGN], str(blocker)
    )
    _refused(
        capsys, ["data", "make", "pen-pen", "--episodes", "2", "--root", str(blocker), "--no-progress"], str(blocker)
    )


def test_ctrl_c_says_what_was_kept(capsys, monkeypatch, root: Path, tmp_path: Path):
    module = importlib.import_module("gama.run")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, "align", interrupted)
    assert cli.main(["align", "pen-pen", "--out", str(tmp_path / "r"), "--root", str(root), *TINY_ALIGN]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err and "rerun the same command to resume" in err


def test_stopped_run_says_how_to_resume(capsys, root: Path, tmp_path: Path):
    out = tmp_path / "stopped"
    assert cli.main(["align", "pen-pen", "--out", str(out), "--root", str(root), "--max-steps", "3", *TINY_ALIGN]) == 0
    printed = capsys.readouterr().out
    message = printed.split(" from ")[0]  # the run directory's path may hold anything
    assert "stopped at step 3 of 30" in message and "None" not in message and "step -1" not in message
    assert cli.main(["align", "pen-pen", "--out", str(out), "--root", str(root), *TINY_ALIGN]) == 0
    assert "finished; best GAMA loss" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["envs", "--domains", "pen"],
        ["data", "info", "pen-pen"],
        ["data", "list", "--pairs"],
        ["evaluate", "RUN", "--rollouts", "1", "--state-episodes", "1", "--bc-steps", "5", "--no-progress"],
    ],
)
def test_json_is_valid(capsys, root: Path, run: Path, argv: list[str]):
    argv = [str(run) if a == "RUN" else a for a in argv]
    assert cli.main([*argv, "--root", str(root), "--json"] if argv[0] != "envs" else [*argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert isinstance(data, dict) and data


def test_table1_json_is_valid(capsys, root: Path, tmp_path: Path):
    argv = [
        "table1",
        "--quick",
        "--pairs",
        "pen-pen",
        "--methods",
        "random",
        "--seeds",
        "1",
        "--root",
        str(root),
        "--out",
        str(tmp_path / "t1"),
        "--no-progress",
        "--json",
    ]
    assert cli.main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert [(r["pair"], r["method"]) for r in data["rows"]] == [("pen-pen", "random")]


def test_import_gama_registers_the_environments_without_torch():
    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('gama:dail/Pendulum-v0'); env.reset(seed=0)\n"  # gymnasium's module:id form
        "assert 'gama' in sys.modules\n"
        "import gama\n"
        "for env_id in ('dail/Pendulum-v0', 'dail/Reacher2-v0', 'dail/Snake3-v0', 'dail/CartpoleSwingup50-v0'):\n"
        "    gym.make(env_id).reset(seed=0)\n"
        "assert 'torch' not in sys.modules, 'import gama pulled in torch'\n"
        "assert not any(m.startswith('gama.experts') for m in sys.modules), 'import gama pulled in the experts'\n"
        "from gama import align\n"
        "import gama.run\n"
        "assert align is gama.align is gama.run.align, align\n"
        "from gama import Alignment\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


def test_every_registered_environment_is_a_domain():
    from gama.domains import domains
    from gama.envs import ENVIRONMENTS

    assert {d.env_id for d in domains().values()} == set(ENVIRONMENTS)


def test_the_parser_imports_no_torch():
    """Every sub-command's parser is built for every command: none may pull in torch (1.5 s) at import."""
    code = "import sys; from gama.cli import build_parser; build_parser(); assert 'torch' not in sys.modules"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("module", ["gama", "gama.cli"])
def test_python_dash_m_runs_the_command(module):
    done = subprocess.run([sys.executable, "-m", module, "problems"], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and "D-R2R" in done.stdout, done.stderr


def test_gama_overrides_go_over_the_grids_own():
    """--gama FIELD=VALUE: read as the field's type, merged over the grid's GAMA overrides (--quick's included)."""
    from gama import table1
    from gama.cli.args import gama_override, with_gama_overrides
    from gama.config import QUICK_GAMA

    parsed = [gama_override(t) for t in ("align_patience=20", "map_hidden=64,64", "lr_decay=off", "map_lr=1e-4")]
    assert parsed == [("align_patience", 20), ("map_hidden", (64, 64)), ("lr_decay", False), ("map_lr", 1e-4)]
    config = with_gama_overrides(table1.quick_config(), parsed[:1], ["pen-pen"])
    assert config.gama == {**QUICK_GAMA, "inverse_steps": 0, "align_patience": 20}
    assert with_gama_overrides(table1.full_config(), [], ["pen-pen"]) == table1.full_config()


def test_evaluate_takes_a_saved_alignments_file(capsys, root: Path, run: Path, tmp_path: Path):
    """`gama evaluate DIR/alignment.json` (or alignment.pt), as --help says a saved Alignment is accepted."""
    saved = tmp_path / "saved"
    shutil.copytree(run, saved)
    for name in ("alignment.json", "alignment.pt"):
        (saved / "evaluation.json").unlink(missing_ok=True)
        flags = ["--rollouts", "1", "--state-episodes", "1", "--bc-steps", "5", "--no-progress", "--json"]
        argv = ["evaluate", str(saved / name), "--root", str(root), *flags]
        assert cli.main(argv) == 0
        assert json.loads(capsys.readouterr().out)["pair"] == "pen-pen"
        assert (saved / "evaluation.json").is_file()  # beside the alignment, not inside a file


def test_an_out_that_is_a_file_says_so(capsys, root: Path, tmp_path: Path):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    argv = ["align", "pen-pen", "--out", str(afile), "--root", str(root), *TINY_ALIGN]
    _refused(capsys, argv, f"{afile} is a file, not a run directory", "choose another output directory")
    assert afile.read_text() == "mine"


@pytest.mark.parametrize(
    "argv",
    [["table1", "--pairs", "nopair"], ["dail", "NOPE"], ["align", "nopair", "--out", "x"], ["data", "make", "nopair"]],
)
def test_an_unknown_name_is_refused_before_torch_is_imported(argv):
    """An unknown pair or problem costs what argparse's own refusals cost: torch (seconds to import) stays out."""
    code = (
        "import sys\n"
        "from gama import cli\n"
        f"assert cli.main({argv!r}) == 2\n"
        "assert 'torch' not in sys.modules, 'torch was imported to refuse a name'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "unknown" in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_progress_bars_only_on_a_terminal(tmp_path: Path):
    """`gama data make` draws its bar where stderr is a terminal, and none into a pipe or a log file."""
    argv = [sys.executable, "-m", "gama", "data", "make", "pen-pen", "--tasks", "1", "--episodes", "2"]
    piped = subprocess.run([*argv, "--root", str(tmp_path / "a")], capture_output=True, text=True, check=False)
    assert piped.returncode == 0, piped.stderr
    assert "demos pen-pen" not in piped.stderr and "it/s" not in piped.stderr, piped.stderr
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 columns wide
    argv = [*argv, "--root", str(tmp_path / "b")]
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=follower, check=False)
    os.close(follower)
    drawn = b""
    with contextlib.suppress(OSError):  # EIO once everything written is read
        while chunk := os.read(leader, 4096):
            drawn += chunk
    os.close(leader)
    assert done.returncode == 0
    assert b"demos pen-pen" in drawn, drawn  # on a terminal, the bar is there


def test_a_checkpoint_that_is_a_fifo_is_refused_not_waited_on(capsys, root: Path, tmp_path: Path):
    out = tmp_path / "run"
    (out / "restart-0").mkdir(parents=True)
    os.mkfifo(out / "restart-0" / "checkpoint.pt")  # a run of restarts keeps one checkpoint per restart
    argv = ["align", "pen-pen", "--out", str(out), "--root", str(root), *TINY_ALIGN]
    _refused(capsys, argv, "checkpoint.pt is not a regular file")


def test_the_python_example_of_docs_gama_md_gets_gama_align_quicks_settings(monkeypatch, root: Path, tmp_path: Path):
    """docs/gama.md's Python example builds its config as `gama align --quick` does."""
    from gama.config import QUICK_GAMA, GamaConfig

    page = (Path(__file__).resolve().parents[1] / "docs" / "gama.md").read_text()
    line = next(line for line in page.splitlines() if line.startswith("config = "))
    documented = eval(line.split("=", 1)[1].split("#")[0], {"GamaConfig": GamaConfig, "QUICK_GAMA": QUICK_GAMA})
    seen = []

    class Stop(Exception):
        pass

    def record(task_set, seed, config, **kwargs):
        seen.append(config)
        raise Stop

    monkeypatch.setattr(importlib.import_module("gama.run"), "align", record)
    with pytest.raises(Stop):
        cli.main(["align", "pen-pen", "--quick", "--out", str(tmp_path / "q"), "--root", str(root)])
    assert seen == [documented]
