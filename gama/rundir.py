"""Run directories: atomic writes, the one-process lock, and the training log (CSV, optionally TensorBoard).

Everything a long run writes goes through :func:`atomic_write`, so an interrupted write (Ctrl-C, a killed
job) leaves the previous file in place, never half of a new one. A run directory may come from someone else, so
no file in it is opened for writing through a symbolic link or as a special file (:func:`open_for_writing`): a
link planted as ``run.lock`` or ``log.csv`` would otherwise have its target overwritten, a FIFO would block.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import hashlib
import math
import os
import shutil
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "LOG_COLUMNS",
    "CheckpointError",
    "RunLog",
    "atomic_write",
    "check_sha256",
    "check_tensorboard",
    "content_sha256",
    "differing_keys",
    "load_optimiser",
    "open_for_writing",
    "run_lock",
]

LOG_COLUMNS = (
    "step",
    "stage",
    "policy",
    "dynamics",
    "bc",
    "discriminator",
    "generator",
    "gama",
    "inverse",
    "truth_error",
    "seconds",
)


class CheckpointError(ValueError):
    """A run directory or saved alignment that cannot be used: corrupt, truncated, or from another run."""


def open_for_writing(path: Path, flags: int = os.O_WRONLY | os.O_CREAT | os.O_TRUNC) -> int:
    """``os.open(path, flags)`` for writing, refused (:class:`CheckpointError`) where ``path`` is a symbolic link
    or not a regular file: ``O_NOFOLLOW`` keeps a link from being followed, ``O_NONBLOCK`` a FIFO from blocking the
    open, and the open file is checked to be regular before anything is written. Returns a blocking descriptor."""
    refusal = f"{path} is a symbolic link or a special file, not a run's file: nothing is written through it; remove it"
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as err:
        if err.errno in (errno.ELOOP, errno.ENXIO, errno.EISDIR):  # a link; a FIFO without a reader; a directory
            raise CheckpointError(refusal) from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise CheckpointError(refusal)
    os.set_blocking(fd, True)
    return fd


def atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path`` (atomic on POSIX).
    The temporary name carries the process id, so two processes writing the same file do not collide. The
    temporary file is made new (``O_EXCL``; a leftover of that name, a planted link included, is removed first),
    and the rename replaces ``path`` itself, never a link's target. A write that fails for want of space
    (``ENOSPC``, ``EDQUOT``, or torch's own report of a failed write) is a :class:`CheckpointError` naming the path
    and the space left, the previous file kept; any other error is raised as it is (a bug keeps its traceback)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.unlink(missing_ok=True)  # unlinks a link itself, not what it points to
        os.close(open_for_writing(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL))
        write(tmp)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as err:
        if isinstance(err, OSError):
            full = err.errno in (errno.ENOSPC, errno.EDQUOT)
        else:
            # torch.save (2.13) reports a failed write from its zip writer as a RuntimeError such as
            # "[enforce fail at inline_container.cc:672] . PytorchStreamWriter failed writing file data/0: file
            # write failed" (or "unexpected pos N vs M"); it carries no errno, so only that text is taken to mean
            # the disk. A full file system could not be tried here, hence the narrow match.
            text = str(err)
            full = "inline_container.cc" in text and ("file write failed" in text or "unexpected pos" in text)
        if not full:
            raise
        try:
            left = f"{shutil.disk_usage(path.parent).free:,} bytes"
        except OSError:
            left = "unknown space"
        reason = err.strerror if isinstance(err, OSError) and err.strerror else "the write failed"
        raise CheckpointError(
            f"{path}: could not be written ({reason}; {left} free on its file system); the previous file is kept: "
            "free some space (or choose another output directory) and run again"
        ) from None
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def run_lock(out: Path | None):
    """Hold ``out/run.lock`` while a run trains there: a second process in the same directory would interleave
    its checkpoints and log with the first's. The lock is the operating system's (``fcntl.flock``), so exactly
    one of several processes holds it, and it is released when its process ends however it ends (a crash, a
    killed job): a lock file left behind is free. The file holds the holder's process id, for the message."""
    if out is None:
        yield
        return
    if out.exists() and not out.is_dir():
        raise CheckpointError(f"{out} is a file, not a run directory: choose another output directory")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "run.lock"
    while True:
        fd = open_for_writing(path, os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise CheckpointError(
                f"{out} is in use by another run (process {holder or 'unknown'}); wait for it to finish or "
                "choose another output directory"
            ) from None
        # a holder that released meanwhile removed the file we opened: a lock on it would lock nothing
        with contextlib.suppress(FileNotFoundError):
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        yield
    finally:
        path.unlink(missing_ok=True)  # while still held, so no other process can be holding this file
        os.close(fd)


def content_sha256(obj: Any) -> str:
    """The SHA-256 of a saved structure (dicts, lists, tensors, plain values): a checkpoint's or an alignment's
    content, recorded at save time and checked on load (:func:`check_sha256`), so that a flipped bit in a
    weight is refused instead of trained on or evaluated."""
    import torch  # here, so that the task-set tools (which write through this module) do not load torch

    digest = hashlib.sha256()

    def feed(value: Any) -> None:
        if isinstance(value, torch.Tensor):
            t = value.detach().cpu().contiguous().reshape(-1)
            digest.update(f"tensor {t.dtype} {tuple(value.shape)}\n".encode())
            digest.update(t.view(torch.uint8).numpy().tobytes())
        elif isinstance(value, dict):
            digest.update(f"dict {len(value)}\n".encode())
            for key, item in value.items():
                feed(key)
                feed(item)
        elif isinstance(value, (list, tuple)):
            digest.update(f"{type(value).__name__} {len(value)}\n".encode())
            for item in value:
                feed(item)
        else:
            digest.update(f"{type(value).__name__} {value!r}\n".encode())

    feed(obj)
    return digest.hexdigest()


def differing_keys(saved: Any, now: dict[str, Any]) -> str:
    """What a saved settings dict (``saved``, from a file) and the current one differ in, for a refusal's message:
    ``"differs in [...]"`` naming the keys, or what ``saved`` is where it is not a dict."""
    if not isinstance(saved, dict):
        return "none recorded" if saved is None else f"a {type(saved).__name__}, not a table"
    return f"differs in {sorted(k for k in {*now, *saved} if saved.get(k) != now.get(k))}"


def check_sha256(obj: Any, recorded: Any, path: Path, remedy: str) -> None:
    """Refuse ``obj`` loaded from ``path`` unless its :func:`content_sha256` is the one ``recorded`` at save time.
    A missing record (``recorded`` not a string) is refused too: deleting it must not be a way to load edited
    content unverified."""
    if not isinstance(recorded, str):
        raise CheckpointError(f"{path}: its checksum record is missing, so the file cannot be verified; {remedy}")
    if recorded != content_sha256(obj):
        raise CheckpointError(
            f"{path} is damaged: its content does not match the checksum recorded when it was saved; {remedy}"
        )


def load_optimiser(optimiser: Any, state: Any) -> None:
    """Load an Adam ``state`` into ``optimiser``, refused (ValueError) unless its hyper-parameters are the
    optimiser's own (the learning rate, which a schedule moves, need only be finite and >= 0) and each parameter's
    state is none or Adam's (a scalar step, moments of the parameter's shape), all finite: torch loads others that
    fail only at the next step, or train on from a NaN. GAMA's, SAC's and TPIL's and SAIL's optimisers load through
    it."""
    import torch

    def settings() -> list[dict[str, Any]]:  # the learning rate is a schedule's current value: checked apart
        return [{k: v for k, v in group.items() if k != "lr"} for group in optimiser.state_dict()["param_groups"]]

    groups = settings()
    optimiser.load_state_dict(state)
    if settings() != groups:
        raise ValueError("an optimiser's hyper-parameters are not this run's")
    rates = [group["lr"] for group in optimiser.param_groups]
    if not all(isinstance(lr, float) and math.isfinite(lr) and lr >= 0 for lr in rates):
        raise ValueError(f"an optimiser's learning rate is {str(rates)[:40]}")
    for param in (p for group in optimiser.param_groups for p in group["params"]):
        adam = optimiser.state.get(param, {})
        if not isinstance(adam, dict):
            raise ValueError(f"an optimiser's state is {type(adam).__name__}, not a dict")
        stepped = (
            set(adam) == {"step", "exp_avg", "exp_avg_sq"}
            and all(isinstance(value, torch.Tensor) for value in adam.values())
            and adam["step"].shape == ()
            and adam["exp_avg"].shape == adam["exp_avg_sq"].shape == param.shape
        )
        if adam and not stepped:  # {}: no step yet
            raise ValueError(f"an optimiser's state does not fit a parameter of shape {tuple(param.shape)}")
        if not all(bool(value.isfinite().all()) for value in adam.values()):
            raise ValueError("an optimiser's state holds NaN or infinite values")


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
        with os.fdopen(open_for_writing(path), "w", newline="") as fh:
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
        with os.fdopen(open_for_writing(self.path, os.O_WRONLY | os.O_APPEND), "a", newline="") as fh:
            csv.DictWriter(fh, LOG_COLUMNS, extrasaction="ignore").writerow(row)
        if self.tensorboard is not None:
            for name in LOG_COLUMNS[2:-1]:  # the numbers between (step, stage) and seconds
                if isinstance(row.get(name), float):
                    group = "eval" if name in ("gama", "truth_error") else "train"
                    self.tensorboard.add_scalar(f"{group}/{name}", row[name], row["step"])

    def close(self) -> None:
        if self.tensorboard is not None:
            self.tensorboard.close()
