"""Grids of fits (gama.grid): the same results on 1 worker or several, a killed worker's job retried, a job's own
error not retried, and Table 1 on two workers equal to Table 1 in one process."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from gama.grid import Job, LostWorker, run_grid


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
    run_grid(jobs, lambda job, result: found.__setitem__(job.key, result), progress=False, **kwargs)
    return found


def test_two_workers_one_killed_equal_the_sequential_run(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # the process pool (Ray is tested below)
    sequential = _collect([Job(f"seed {s}", fit, (s,)) for s in range(6)])
    marker = str(tmp_path / "killed")
    jobs = [Job(f"seed {s}", fit, (s, marker if s == 2 else None)) for s in range(6)]
    assert _collect(jobs, workers=2) == sequential
    assert Path(marker).read_text() == "killed once"  # the kill did happen


def test_a_job_that_always_kills_its_worker_gives_up(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(LostWorker, match="job doomed: its worker died 2 times"):
        _collect([Job("doomed", always_dies, (0,)), Job("fine", fit, (1,))], workers=2, retries=1)


def test_a_job_that_raises_stops_the_grid(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match="a bad setting"):
        _collect([Job("bad", fails, (0,)), Job("fine", fit, (1,))], workers=2)
    with pytest.raises(ValueError, match="a bad setting"):
        _collect([Job("bad", fails, (0,))])


def test_ray_backend_when_installed(tmp_path):
    ray = pytest.importorskip("ray")
    # a local cluster on the loopback address whose workers can import this test module
    ray.init(num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(sys.path)}})  # fmt: skip
    sequential = _collect([Job(f"seed {s}", fit, (s,)) for s in range(4)])
    marker = str(tmp_path / "killed")
    jobs = [Job(f"seed {s}", fit, (s, marker if s == 1 else None)) for s in range(4)]
    try:
        assert _collect(jobs, workers=2) == sequential
    finally:
        ray.shutdown()
    assert Path(marker).exists()


def test_table1_on_two_workers_equals_one_process(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    from gama import table1
    from gama.datasets import make_task_set

    root = tmp_path / "datasets"
    make_task_set("pen-pen", n_tasks=2, episodes=3, target_episodes=1, root=root, progress=False)
    config = table1.quick_config(pairs=("pen-pen",), methods=("cca", "random"), seeds=2)
    one = table1.run(config, tmp_path / "one", str(root), progress=False)
    two = table1.run(config, tmp_path / "two", str(root), progress=False, workers=2)
    assert one["errors"] == two["errors"] and one["errors_held_out"] == two["errors_held_out"]
    assert json.loads((tmp_path / "two" / "results.json").read_text())["errors"] == one["errors"]
    again = table1.run(config, tmp_path / "two", str(root), progress=False, workers=2)  # nothing left to fit
    assert again["errors"] == one["errors"]
