"""Grids of independent fits (Table 1's (pair, method, seed) jobs, and any grid of the kind), run in this
process, on a local process pool, or on Ray.

A job is a picklable function and its arguments, named by a key; each fit is deterministic under its own seed,
so a grid gives the same numbers on 1 worker or on 4. Every worker runs torch on one thread (so do the jobs run
here), which is also what keeps those numbers identical. The caller records each finished job as it arrives
(``on_done``, in this process) and passes only the unfinished ones, so a rerun recomputes nothing finished. A
worker that dies (killed, out of memory) takes only its job with it: the job is retried on a fresh worker, up to
``retries`` times; a job that raises stops the grid, since that is a bug or a user error, not a lost worker.

Where the jobs run is a :class:`Backend`: ``workers=1`` runs them here, in order; more workers use a local process
pool (``engine="pool"``, the default) or Ray (``engine="ray"``, ``pip install -e '.[cluster]'``: a local cluster
started here, or the running one at ``address``, which implies Ray). :meth:`Backend.check` refuses a backend that
cannot work (Ray missing, nothing or no Ray cluster answering at the address) in one line, within
``connect_timeout`` seconds, before any work is done.
"""

from __future__ import annotations

import concurrent.futures as futures
import multiprocessing
import socket
import subprocess
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from tqdm.auto import tqdm

from gama.errors import UsageError

__all__ = ["ENGINES", "Backend", "Job", "LostWorker", "in_this_process", "run_jobs"]

ENGINES = ("pool", "ray")


@dataclass(frozen=True)
class Job:
    """``fn(*args)``, named ``key`` (unique within a grid)."""

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = field(default=())


class LostWorker(RuntimeError):
    """A job whose worker died on every try."""


@dataclass(frozen=True)
class Backend:
    """Where a grid's jobs run: ``workers`` at a time, on ``engine`` ("pool" or "ray"; ``None``: Ray when an
    ``address`` is given, else the pool), the Ray cluster at ``address`` (``HOST:PORT``, as ``ray start --head``
    prints it) or a local one; ``connect_timeout`` bounds the wait for that cluster, in seconds."""

    workers: int = 1
    engine: str | None = None
    address: str | None = None
    connect_timeout: float = 30.0

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise UsageError(f"workers must be >= 1, got {self.workers}")
        if self.engine not in (None, *ENGINES):
            raise UsageError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.address is not None and self.engine == "pool":
            raise UsageError("--address names a Ray cluster: use it with --engine ray (or leave --engine out)")
        if self.address is not None:
            _host_port(self.address)
        if not self.connect_timeout > 0:
            raise UsageError(f"connect timeout must be > 0 seconds, got {self.connect_timeout}")

    @property
    def ray(self) -> bool:
        """Whether the jobs run on Ray."""
        return self.engine == "ray" or (self.engine is None and self.address is not None)

    def check(self) -> None:
        """Refuse, in one line and within ``connect_timeout`` seconds, a backend that cannot run: Ray not
        installed, nothing listening at ``address``, or no Ray cluster answering there."""
        if not self.ray:
            return
        _import_ray()
        if self.address is None:
            return
        try:
            socket.create_connection(_host_port(self.address), timeout=self.connect_timeout).close()
        except OSError as err:
            raise UsageError(
                f"--address {self.address}: nothing answers there ({err.strerror or err}); start a "
                "cluster with `ray start --head` and pass the address it prints"
            ) from None
        _probe(self.address, self.connect_timeout)


def in_this_process(backend: Backend | None) -> bool:
    """Whether ``backend`` (``None``: the default) runs its jobs here, one at a time: only then may each job show its
    own progress bar (several workers' bars would overwrite each other)."""
    return backend is None or (backend.workers == 1 and not backend.ray)


def _host_port(address: str) -> tuple[str, int]:
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(f"--address takes HOST:PORT (as `ray start --head` prints it), got {address!r}")
    return host, int(port)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise UsageError("--engine ray and --address need Ray: pip install -e '.[cluster]'") from None
    return ray


_PROBE = """
import sys
import ray
ray.init(address=sys.argv[1], include_dashboard=False, log_to_driver=False, configure_logging=False)
ray.shutdown()
"""


def _probe(address: str, timeout: float) -> None:
    """Connect to the Ray cluster at ``address`` from a child process, refused in one line if that fails or does
    not finish within ``timeout`` seconds (``ray.init`` retries for minutes at an address that is not a Ray
    cluster's, and its own logs would fill the terminal): the child is killed and its output kept from the user."""
    where = f"the Ray cluster at {address}"
    try:
        argv = [sys.executable, "-c", _PROBE, address]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise UsageError(
            f"{where} did not answer within {timeout:g} s: is it a Ray cluster's address (`ray status` on its head "
            "node)? --connect-timeout waits longer"
        ) from None
    if done.returncode != 0:
        lines = [line.strip() for line in done.stderr.splitlines() if line.strip()]
        raise UsageError(f"cannot connect to {where}: {lines[-1] if lines else f'exit {done.returncode}'}")


def _connect(ray: Any, backend: Backend) -> None:
    local = {} if backend.address else {"num_cpus": backend.workers, "_node_ip_address": "127.0.0.1"}  # this machine
    ray.init(address=backend.address, include_dashboard=False, log_to_driver=False, configure_logging=False, **local)


def _one_thread() -> None:
    try:
        import torch
    except ImportError:  # a grid of torch-free fits
        return
    torch.set_num_threads(1)


def _call(job: Job) -> Any:
    _one_thread()
    return job.fn(*job.args)


def run_jobs(
    jobs: Sequence[Job],
    on_done: Callable[[Job, Any], None],
    backend: Backend | None = None,
    retries: int = 2,
    progress: bool = True,
    desc: str = "grid",
) -> None:
    """Run every job of ``jobs`` on ``backend`` (default: here, in order) and call ``on_done(job, result)`` here
    as each finishes (in any order when ``backend.workers > 1``)."""
    backend = backend or Backend()
    if len({job.key for job in jobs}) != len(jobs):
        raise ValueError("every job of a grid needs its own key")
    with tqdm(total=len(jobs), desc=desc, disable=not progress) as bar:

        def done(job: Job, result: Any) -> None:
            on_done(job, result)
            bar.update(1)

        if backend.ray:
            _ray(_import_ray(), jobs, done, backend, retries)
        elif backend.workers == 1 or len(jobs) <= 1:
            for job in jobs:
                bar.set_postfix_str(job.key)
                done(job, _call(job))
        else:
            _pool(jobs, done, backend.workers, retries)


def _pool(jobs: Sequence[Job], done: Callable[[Job, Any], None], workers: int, retries: int) -> None:
    """A process pool that keeps one job per worker in flight. A dead worker breaks the pool under every job in
    flight; those are retried on a fresh pool. The pool cannot say whose worker died, so a job is charged the
    death only when it was in flight alone: the jobs caught in a break together run alone until each has finished
    or died, so the job that kills its worker is the one named, and the jobs beside it are never blamed."""
    queue, deaths = list(reversed(jobs)), {job.key: 0 for job in jobs}
    suspects: set[str] = set()  # caught in a break with other jobs: run alone next time
    context = multiprocessing.get_context("spawn")
    while queue:
        lost: list[Job] = []
        with futures.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_one_thread) as pool:
            running: dict[futures.Future, Job] = {}
            while (queue or running) and not lost:
                while queue and len(running) < workers and not _waits(queue[-1], running.values(), suspects):
                    job = queue.pop()
                    running[pool.submit(_call, job)] = job
                finished, _ = futures.wait(running, return_when=futures.FIRST_COMPLETED)
                for future in finished:
                    job = running.pop(future)
                    try:
                        result = future.result()
                    except futures.process.BrokenProcessPool:
                        lost.append(job)
                        continue
                    suspects.discard(job.key)
                    done(job, result)
            for future, job in running.items():  # the pool broke under these too
                lost.append(job)
                future.cancel()
        if len(lost) == 1:
            deaths[lost[0].key] += 1
            if deaths[lost[0].key] > retries:
                raise LostWorker(f"job {lost[0].key}: its worker died {deaths[lost[0].key]} times; giving up")
        else:
            suspects.update(job.key for job in lost)
        queue.extend(lost)


def _waits(job: Job, running: Iterable[Job], suspects: set[str]) -> bool:
    """Whether ``job`` must wait for the ``running`` ones: a suspect runs alone, and nothing joins a running one."""
    running = list(running)
    return bool(running) and (job.key in suspects or any(other.key in suspects for other in running))


def _ray(ray: Any, jobs: Sequence[Job], done: Callable[[Job, Any], None], backend: Backend, retries: int) -> None:
    """Ray retries a task whose worker died (``max_retries``); a task that raised fails the grid."""
    started = not ray.is_initialized()
    if started:
        _connect(ray, backend)
    try:
        remote = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_call)
        pending = {remote.remote(job): job for job in jobs}
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1)
            for ref in finished:
                job = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.WorkerCrashedError as err:
                    raise LostWorker(f"job {job.key}: its worker died {retries + 1} times; giving up") from err
                except ray.exceptions.RayTaskError as err:
                    raise err.as_instanceof_cause() from None
                done(job, result)
    finally:
        if started:
            ray.shutdown()
