"""Grids of fits (gama.jobs): the same results on 1 worker or several, a killed worker's job retried, a job's own
error not retried, Table 1 on two workers equal to Table 1 in one process, the pool unless Ray is asked for, and
every backend that cannot work (Ray missing, a wrong --address) refused in one line before any work."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gama import jobs
from gama.errors import UsageError
from gama.jobs import Backend, Job, LostWorker, run_jobs


def fit(seed: int, marker: str | None = None) -> float:
    """A deterministic 'fit'; with ``marker``, the first try kills its own worker (as a lost machine would)."""
    if marker is not None and not os.path.exists(marker):
        Path(marker).write_text("killed once")
        os._exit(9)
    return float(np.random.default_rng(seed).normal())


def always_dies(_seed: int) -> float:
    os._exit(9)


def fails(_seed: int) -> float:
    raise ValueError("a bad setting")


def _collect(jobs, **kwargs) -> dict[str, float]:
    found: dict[str, float] = {}
    run_jobs(jobs, lambda job, result: found.__setitem__(job.key, result), progress=False, **kwargs)
    return found


def test_two_workers_one_killed_equal_the_sequential_run(tmp_path):
    sequential = _collect([Job(f"seed {s}", fit, (s,)) for s in range(6)])
    marker = str(tmp_path / "killed")
    jobs = [Job(f"seed {s}", fit, (s, marker if s == 2 else None)) for s in range(6)]
    assert _collect(jobs, backend=Backend(2)) == sequential
    assert Path(marker).read_text() == "killed once"  # the kill did happen


def test_a_job_that_always_kills_its_worker_gives_up():
    with pytest.raises(LostWorker, match="job doomed: its worker died 2 times"):
        _collect([Job("doomed", always_dies, (0,)), Job("fine", fit, (1,))], backend=Backend(2), retries=1)


def test_a_job_that_raises_stops_the_grid():
    with pytest.raises(ValueError, match="a bad setting"):
        _collect([Job("bad", fails, (0,)), Job("fine", fit, (1,))], backend=Backend(2))
    with pytest.raises(ValueError, match="a bad setting"):
        _collect([Job("bad", fails, (0,))])


def test_ray_backend_when_installed(tmp_path):
    ray = pytest.importorskip("ray")
    # a local cluster on the loopback address whose workers can import this test module
    ray.init(
        num_cpus=2,
        _node_ip_address="127.0.0.1",
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(sys.path)}},
    )
    sequential = _collect([Job(f"seed {s}", fit, (s,)) for s in range(4)])
    marker = str(tmp_path / "killed")
    jobs = [Job(f"seed {s}", fit, (s, marker if s == 1 else None)) for s in range(4)]
    try:
        assert _collect(jobs, backend=Backend(2, "ray")) == sequential
    finally:
        ray.shutdown()
    assert Path(marker).exists()


def test_table1_on_two_workers_equals_one_process(tmp_path):
    from gama import table1
    from gama.datasets import make_task_set

    root = tmp_path / "datasets"
    make_task_set("pen-pen", n_tasks=2, episodes=3, target_episodes=1, root=root, progress=False)
    config = table1.quick_config(pairs=("pen-pen",), methods=("cca", "random"), seeds=2)
    one = table1.run(config, tmp_path / "one", str(root), progress=False)
    two = table1.run(config, tmp_path / "two", str(root), progress=False, backend=Backend(2))
    assert len(one["fits"]) == 4 and one["fits"] == two["fits"]
    assert json.loads((tmp_path / "two" / "results.json").read_text())["fits"] == one["fits"]
    again = table1.run(config, tmp_path / "two", str(root), progress=False, backend=Backend(2))  # nothing left to fit
    assert again["fits"] == one["fits"]


def test_the_pool_is_the_default_engine_and_ray_needs_asking_for(monkeypatch):
    def no_ray(*_args):
        raise AssertionError("Ray was used without --engine ray or --address")

    monkeypatch.setattr(jobs, "_ray", no_ray)
    assert _collect([Job(f"seed {s}", fit, (s,)) for s in range(3)], backend=Backend(2)) == {
        f"seed {s}": fit(s) for s in range(3)
    }
    assert not Backend(2).ray and Backend(2, "ray").ray and Backend(address="127.0.0.1:6379").ray


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"engine": "pool", "address": "127.0.0.1:6379"}, "use it with --engine ray"),
        ({"address": "6379"}, "--address takes HOST:PORT"),
        ({"address": "host:port"}, "--address takes HOST:PORT"),
        ({"engine": "dask"}, "engine must be one of pool, ray"),
        ({"workers": 0}, "workers must be >= 1"),
        ({"connect_timeout": 0}, "connect timeout must be > 0"),
    ],
)
def test_a_backend_that_cannot_work_is_refused_at_once(kwargs, message):
    with pytest.raises(UsageError, match=message):
        Backend(**kwargs)


def test_ray_asked_for_without_ray_installed_is_refused(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    for backend in (Backend(2, "ray"), Backend(address="127.0.0.1:6379")):
        with pytest.raises(UsageError, match=r"need Ray: pip install -e '\.\[cluster\]'"):
            backend.check()
    Backend(2).check()  # the pool needs nothing


def _table1(tmp_path: Path, *flags: str, hide_ray: bool = False) -> tuple[int, str, float]:
    """``gama table1`` on a tiny grid in a fresh directory, as a user runs it: exit status, stderr, seconds."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    if hide_ray:  # a `ray` package first on the path that fails to import, as on a machine without Ray
        (tmp_path / "hidden" / "ray").mkdir(parents=True)
        (tmp_path / "hidden" / "ray" / "__init__.py").write_text("raise ImportError('no ray here')\n")
        env["PYTHONPATH"] = os.pathsep.join([str(tmp_path / "hidden"), env.get("PYTHONPATH", "")])
    argv = [sys.executable, "-m", "gama", "table1", "--quick", "--pairs", "pen-pen", "--methods", "random", *flags]
    started = time.monotonic()
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=False)
    return done.returncode, done.stderr, time.monotonic() - started


def _refused_in_one_line(result: tuple[int, str, float], needle: str, tmp_path: Path) -> None:
    status, err, seconds = result
    assert status == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert seconds < 30, seconds
    assert not (tmp_path / "datasets").exists()  # refused before any work: no task set was made


def test_address_without_ray_is_one_line_before_any_work(tmp_path):
    result = _table1(tmp_path, "--workers", "2", "--address", "127.0.0.1:1", hide_ray=True)
    _refused_in_one_line(result, "need Ray: pip install -e '.[cluster]'", tmp_path)


def test_engine_pool_with_an_address_is_refused(tmp_path):
    result = _table1(tmp_path, "--engine", "pool", "--address", "127.0.0.1:6379")
    _refused_in_one_line(result, "use it with --engine ray", tmp_path)


def test_an_address_nothing_listens_at_is_one_line(tmp_path):
    pytest.importorskip("ray")
    with socket.socket() as probe:  # a port that was free a moment ago
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    result = _table1(tmp_path, "--address", f"127.0.0.1:{port}")
    _refused_in_one_line(result, f"--address 127.0.0.1:{port}: nothing answers there", tmp_path)


def test_an_address_that_is_no_ray_cluster_is_one_line_within_the_timeout(tmp_path):
    pytest.importorskip("ray")
    with socket.socket() as silent:  # accepts connections (the kernel's backlog) and never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        port = silent.getsockname()[1]
        result = _table1(tmp_path, "--address", f"127.0.0.1:{port}", "--connect-timeout", "5")
    _refused_in_one_line(result, f"Ray cluster at 127.0.0.1:{port}", tmp_path)
