"""gama.rundir: atomic_write keeps the previous file when a write fails (or is interrupted); run_lock is held by
exactly one process; content_sha256 tells apart what differs in one bit."""

import errno
import multiprocessing
import os
import subprocess
import sys
import time

import pytest
import torch

from gama.rundir import CheckpointError, RunLog, atomic_write, content_sha256, run_lock


def test_atomic_write_replaces_the_file(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("old")
    atomic_write(path, lambda tmp: tmp.write_text("new"))
    assert path.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError])
def test_an_interrupted_write_keeps_the_old_file(tmp_path, error):
    path = tmp_path / "checkpoint.pt"
    path.write_text("old")

    def half_written(tmp):
        tmp.write_text("ne")
        raise error

    with pytest.raises(error):
        atomic_write(path, half_written)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


def _exited_pid() -> str:
    return subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
    ).stdout.strip()


def test_a_held_lock_is_refused_naming_its_process_and_a_stale_file_is_free(tmp_path):
    with run_lock(tmp_path):
        assert (tmp_path / "run.lock").read_text() == str(os.getpid())
        with (
            pytest.raises(CheckpointError, match=f"in use by another run \\(process {os.getpid()}\\)"),
            run_lock(tmp_path),
        ):
            pass
    assert not (tmp_path / "run.lock").exists()
    for stale in (_exited_pid(), "not a process id"):  # left by a killed run, or anything else
        (tmp_path / "run.lock").write_text(stale)
        with run_lock(tmp_path):
            assert (tmp_path / "run.lock").read_text() == str(os.getpid())


def _contend(outs, barrier, records) -> None:
    """For each directory of ``outs``, enter run_lock with the other processes at once (the barrier); record when
    it was held (``time.monotonic`` is system-wide, so the processes' intervals compare) or that it was refused."""
    for out, record in zip(outs, records):
        barrier.wait()
        try:
            with run_lock(out):
                start = time.monotonic()
                time.sleep(0.02)
                record.write_text(f"{start} {time.monotonic()}")
        except CheckpointError:
            record.write_text("refused")


def test_concurrent_processes_never_hold_the_lock_together_even_with_a_stale_file(tmp_path):
    processes, trials = 8, 250
    outs = [tmp_path / str(trial) for trial in range(trials)]
    stale = _exited_pid()
    for out in outs:
        out.mkdir()
        (out / "run.lock").write_text(stale)  # a stale lock, as a killed run leaves
    fork = multiprocessing.get_context("fork")  # the children run only run_lock: nothing of torch's
    barrier = fork.Barrier(processes)
    records = [[out / f"{i}.txt" for out in outs] for i in range(processes)]
    children = [fork.Process(target=_contend, args=(outs, barrier, r)) for r in records]
    for child in children:
        child.start()
    for child in children:
        child.join(timeout=60)
        assert child.exitcode == 0
    contended = 0
    for trial, out in enumerate(outs):
        results = [(out / f"{i}.txt").read_text() for i in range(processes)]
        held = sorted(tuple(map(float, r.split())) for r in results if r != "refused")
        assert held, "someone holds a free lock"
        assert all(a[1] <= b[0] for a, b in zip(held, held[1:])), f"trial {trial}: held together: {held}"
        contended += "refused" in results
    assert contended >= trials // 2  # the processes did meet at the lock (else the test would prove nothing)


def test_content_sha256_changes_with_one_bit_dtype_shape_or_structure():
    weights = torch.arange(12, dtype=torch.float32).reshape(3, 4)
    state = {"modules": {"f": weights}, "step": 3, "rng": torch.zeros(5, dtype=torch.uint8), "best": None}
    digest = content_sha256(state)
    assert content_sha256({**state, "modules": {"f": weights.clone()}}) == digest  # content, not identity
    flipped = weights.clone()
    flipped.view(torch.int32)[1, 2] ^= 1 << 30
    others = [
        {**state, "modules": {"f": flipped}},
        {**state, "modules": {"f": weights.double()}},
        {**state, "modules": {"f": weights.reshape(4, 3)}},
        {**state, "step": 4},
        {**state, "best": []},
        {**state, "modules": [weights]},
    ]
    assert len({digest, *map(content_sha256, others)}) == 1 + len(others)


def _planted(tmp_path):
    """A file of the user's that a planted link in a run directory points at."""
    victim = tmp_path / "victim.txt"
    victim.write_text("the user's own file")
    run = tmp_path / "run"
    run.mkdir()
    return victim, run


def test_no_write_follows_a_link_planted_in_a_run_directory(tmp_path):
    victim, run = _planted(tmp_path)
    (run / "run.lock").symlink_to(victim)
    with pytest.raises(CheckpointError, match="run.lock is a symbolic link or a special file"), run_lock(run):
        pass
    (run / "log.csv").symlink_to(victim)
    with pytest.raises(CheckpointError, match="log.csv is a symbolic link or a special file"):
        RunLog(run / "log.csv", resume_step=0)
    (run / f".results.json.tmp-{os.getpid()}").symlink_to(victim)  # atomic_write's temporary name
    (run / "alignment.json").symlink_to(victim)
    for name in ("results.json", "alignment.json"):
        atomic_write(run / name, lambda tmp: tmp.write_text("new"))
        assert (run / name).read_text() == "new" and not (run / name).is_symlink()  # the link itself replaced
    assert victim.read_text() == "the user's own file"


def test_a_fifo_in_a_run_directory_is_refused_not_waited_on(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("run.lock", "log.csv"):
        os.mkfifo(run / name)
    started = time.monotonic()
    with pytest.raises(CheckpointError, match="run.lock is a symbolic link or a special file"), run_lock(run):
        pass
    with pytest.raises(CheckpointError, match="log.csv is a symbolic link or a special file"):
        RunLog(run / "log.csv", resume_step=0)
    assert time.monotonic() - started < 5


@pytest.mark.parametrize(
    "error",
    [
        OSError(errno.ENOSPC, "No space left on device"),
        RuntimeError(
            "[enforce fail at inline_container.cc:672] . PytorchStreamWriter failed writing file data/0: file write "
            "failed"
        ),
    ],
)
def test_a_full_disk_is_one_line_keeping_the_old_file(tmp_path, error):
    """A write that fails for want of space is a CheckpointError naming the file and the free space left."""
    path = tmp_path / "checkpoint.pt"
    path.write_text("old")

    def full(tmp):
        tmp.write_text("ne")
        raise error

    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: could not be written .* free on its file system") as e:
        atomic_write(path, full)
    assert "\n" not in str(e.value)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


@pytest.mark.parametrize(
    "error",
    [TypeError("a bug"), RuntimeError("a bug"), OSError(errno.EACCES, "Permission denied"), KeyboardInterrupt()],
)
def test_other_write_errors_propagate_unchanged(tmp_path, error):
    """Only a full disk is translated: a bug in the callback, or another OS error, keeps its own exception."""
    path = tmp_path / "checkpoint.pt"
    path.write_text("old")

    def broken(tmp):
        raise error

    with pytest.raises(type(error)) as e:
        atomic_write(path, broken)
    assert e.value is error
    assert path.read_text() == "old"
