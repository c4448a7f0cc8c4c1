"""Grids of independent fits (Table 1's (pair, method, seed) jobs, and any grid of the kind), run in this
process, on a local process pool, or on Ray.

A job is a picklable function and its arguments, named by a key; each fit is deterministic under its own seed,
so a grid gives the same numbers on 1 worker or on 4. Every worker runs torch on one thread (so do the jobs run
here), which is also what keeps those numbers identical. The caller records each finished job as it arrives
(``on_done``, in this process) and passes only the unfinished ones, so a rerun recomputes nothing finished. A
worker that dies (killed, out of memory) takes only its job with it: the job is retried on a fresh worker, up to
``retries`` times; a job that raises stops the grid, since that is a bug or a user error, not a lost worker.

Backends: ``workers=1`` runs the jobs here, in order; more workers use Ray when it is installed (``pip install
-e '.[cluster]'``; a local cluster started here, or the one at ``address``), else a local process pool.
"""

from __future__ import annotations

import concurrent.futures as futures
import multiprocessing
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from tqdm.auto import tqdm

__all__ = ["Job", "LostWorker", "run_grid"]


@dataclass(frozen=True)
class Job:
    """``fn(*args)``, named ``key`` (unique within a grid)."""

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = field(default=())


class LostWorker(RuntimeError):
    """A job whose worker died on every try."""


def _one_thread() -> None:
    try:
        import torch
    except ImportError:  # a grid of torch-free fits
        return
    torch.set_num_threads(1)


def _call(job: Job) -> Any:
    _one_thread()
    return job.fn(*job.args)


def run_grid(
    jobs: Sequence[Job],
    on_done: Callable[[Job, Any], None],
    workers: int = 1,
    address: str | None = None,
    retries: int = 2,
    progress: bool = True,
    desc: str = "grid",
) -> None:
    """Run every job of ``jobs`` and call ``on_done(job, result)`` here as each finishes (in any order when
    ``workers > 1``). ``address`` names a running Ray cluster (``ray start --head`` prints it)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if len({job.key for job in jobs}) != len(jobs):
        raise ValueError("every job of a grid needs its own key")
    with tqdm(total=len(jobs), desc=desc, disable=not progress) as bar:

        def done(job: Job, result: Any) -> None:
            on_done(job, result)
            bar.update(1)

        if address is None and (workers == 1 or len(jobs) <= 1):
            for job in jobs:
                bar.set_postfix_str(job.key)
                done(job, _call(job))
            return
        try:
            import ray
        except ImportError:
            if address is not None:
                raise ValueError("--address needs Ray: pip install -e '.[cluster]'") from None
            _pool(jobs, done, workers, retries)
        else:
            _ray(ray, jobs, done, workers, address, retries)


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


def _ray(ray: Any, jobs: Sequence[Job], done: Callable[[Job, Any], None], workers: int, address: str | None,
         retries: int) -> None:  # fmt: skip
    """Ray retries a task whose worker died (``max_retries``); a task that raised fails the grid."""
    started = not ray.is_initialized()
    if started:
        local = {} if address else {"num_cpus": workers, "_node_ip_address": "127.0.0.1"}  # this machine only
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False, **local)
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
