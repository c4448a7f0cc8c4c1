"""Run directories: atomic writes, the one-process lock, and the training log (CSV, optionally TensorBoard).

Everything a long run writes goes through :func:`atomic_write`, so an interrupted write (Ctrl-C, a killed
job) leaves the previous file in place, never half of a new one.
"""

from __future__ import annotations

import contextlib
import csv
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["LOG_COLUMNS", "CheckpointError", "RunLog", "atomic_write", "check_tensorboard", "run_lock"]

LOG_COLUMNS = ("step", "stage", "policy", "dynamics", "bc", "discriminator", "generator", "gama", "inverse",
               "truth_error", "seconds")  # fmt: skip


class CheckpointError(ValueError):
    """A run directory or saved alignment that cannot be used: corrupt, truncated, or from another run."""


def atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path`` (atomic on POSIX).
    The temporary name carries the process id, so two processes writing the same file do not collide."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def run_lock(out: Path | None):
    """Hold ``out/run.lock`` (the holder's process id) while a run trains there: a second process in the same
    directory would interleave its checkpoints and log with the first's. A lock whose process is gone (a
    crash, a killed job) is taken over."""
    if out is None:
        yield
        return
    out.mkdir(parents=True, exist_ok=True)
    lock, mine = out / "run.lock", out / f"run.lock.{os.getpid()}"
    mine.write_text(str(os.getpid()))
    try:
        while True:
            try:
                os.link(mine, lock)  # atomic: fails if the lock exists, never leaves it half written
                break
            except FileExistsError:
                try:
                    holder = int(lock.read_text())
                except (OSError, ValueError):  # removed meanwhile, or not a lock of ours: try again / take over
                    holder = 0
                if holder and _process_alive(holder):
                    raise CheckpointError(
                        f"{out} is in use by another GAMA run (process {holder}); wait for it to finish or choose "
                        f"another output directory (if no such run exists, delete {lock})"
                    ) from None
                lock.unlink(missing_ok=True)
    finally:
        mine.unlink(missing_ok=True)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def check_tensorboard(out: Path | None) -> None:
    """Refuse ``tensorboard=True`` before any training when its events would have nowhere to go."""
    if out is None:
        raise ValueError("tensorboard=True writes to the run directory: give align() an out directory too")
    try:
        import torch.utils.tensorboard  # noqa: F401
    except ImportError:
        raise ImportError(
            "tensorboard=True needs the tensorboard package: pip install tensorboard "
            "(or this project's extra: pip install -e '.[tensorboard]')"
        ) from None


class RunLog:
    """``log.csv`` rows (one per ``log_every`` steps), and with ``tensorboard`` the same numbers as TensorBoard
    scalars in ``tensorboard/`` beside it (``train/<loss>``, ``eval/gama``, ``eval/truth_error``). On resume,
    rows past the checkpoint are dropped from both (TensorBoard's ``purge_step``) and written again."""

    def __init__(self, path: Path | None, resume_step: int, tensorboard: bool = False):
        self.path, self.tensorboard = path, None
        if path is None:
            return
        rows = []
        if resume_step > 0 and path.is_file():
            with path.open(newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if r.get("step", "").isdigit() and int(r["step"]) <= resume_step]
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, LOG_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # checked importable by align()

            # the rows up to resume_step were written before the checkpoint; later ones are hidden
            purge = resume_step + 1 if resume_step > 0 else None
            self.tensorboard = SummaryWriter(str(path.parent / "tensorboard"), purge_step=purge)

    def write(self, row: dict[str, Any]) -> None:
        if self.path is None:
            return
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, LOG_COLUMNS, extrasaction="ignore").writerow(row)
        if self.tensorboard is not None:
            for name in LOG_COLUMNS[2:-1]:  # the numbers between (step, stage) and seconds
                if isinstance(row.get(name), float):
                    group = "eval" if name in ("gama", "truth_error") else "train"
                    self.tensorboard.add_scalar(f"{group}/{name}", row[name], row["step"])

    def close(self) -> None:
        if self.tensorboard is not None:
            self.tensorboard.close()
