"""The experiment runner (gama.experiment) that Table 1 and the DAIL grid share: the results file started, resumed
and refused, a stage's jobs run once and recorded under their keys (and the keys they fill), the reports."""

from __future__ import annotations

import csv
import json
import os

import pytest

from gama import experiment
from gama.errors import UsageError
from gama.jobs import Job

SETTINGS = {"episodes": 3, "gama": {"align_steps": 10}}


def square(x: int) -> int:
    return x * x


def test_a_stage_runs_each_unfinished_job_once_and_records_it_at_once(tmp_path):
    calls = []

    def counted(x: int) -> int:
        calls.append(x)
        return square(x)

    jobs = [Job(f"x={x}", counted, (x,)) for x in range(3)]
    with experiment.open_results(tmp_path, SETTINGS, ("fits",)) as results:
        assert json.loads((tmp_path / "results.json").read_text()) == {"settings": SETTINGS, "fits": {}}
        results.run_stage("fits", jobs[:2], None, False, "test")
    assert json.loads((tmp_path / "results.json").read_text())["fits"] == {"x=0": 0, "x=1": 1}
    with experiment.open_results(tmp_path, SETTINGS, ("fits",)) as results:  # resumed: only x=2 is left
        results.run_stage("fits", jobs, None, False, "test")
        assert results.data["fits"] == {"x=0": 0, "x=1": 1, "x=2": 4}
    assert calls == [0, 1, 2]
    assert not (tmp_path / "run.lock").exists()  # the lock is released


def test_one_job_fills_every_key_that_shares_it(tmp_path):
    with experiment.open_results(tmp_path, SETTINGS, ("scores",)) as results:
        results.run_stage("scores", [Job("a", square, (3,))], None, False, "test", {"a": ["a", "b"]})
        assert results.data["scores"] == {"a": 9, "b": 9}


def test_a_results_file_of_other_settings_or_no_results_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "results.json"
    cases = {
        "not JSON": (b"{not json", "is not JSON"),
        "a list": (b"[1, 2]", "is not a results file (no 'settings' table)"),
        "other settings": (json.dumps({"settings": {**SETTINGS, "episodes": 4}}).encode(), "differs in ['episodes']"),
        "settings lost": (json.dumps({"settings": {}}).encode(), "differs in ['episodes', 'gama']"),
        "a store not a table": (json.dumps({"settings": SETTINGS, "fits": [1]}).encode(), "'fits' is not a table"),
        "not UTF-8": (b"\xff\xfe{", "is not JSON"),
    }
    for name, (content, message) in cases.items():
        path.write_bytes(content)
        with pytest.raises(UsageError) as refused, experiment.open_results(tmp_path, SETTINGS, ("fits",)):
            pass
        assert message in str(refused.value) and "\n" not in str(refused.value), name
        assert "choose another --out or delete it" in str(refused.value), name
        assert path.read_bytes() == content, name  # a refused file is left as it was
    path.unlink()
    os.mkfifo(path)  # a FIFO would block the reader forever
    with pytest.raises(UsageError, match="not a regular file"), experiment.open_results(tmp_path, SETTINGS, ("fits",)):
        pass


def test_a_gama_config_is_recorded_then_held_to(tmp_path):
    with experiment.open_results(tmp_path, SETTINGS, ("fits",)) as results:
        results.record_gama_config("pen-pen", {"align_steps": 10}, fitted=False)
        saved = results.data["gama_config"]["pen-pen"]
        assert saved["align_steps"] == 10
        results.record_gama_config("pen-pen", {"align_steps": 10}, fitted=True)  # the same: accepted
        with pytest.raises(UsageError, match=r"another GamaConfig \(differs in \['align_steps'\]\)"):
            results.record_gama_config("pen-pen", {"align_steps": 11}, fitted=True)
        with pytest.raises(UsageError, match="no GamaConfig recorded"):
            results.record_gama_config("pen-cart", {}, fitted=True)  # results with no config to hold them to


def test_mean_std_and_the_report(tmp_path):
    assert experiment.mean_std([1.0, 3.0]) == (2.0, pytest.approx(2**0.5))
    assert experiment.mean_std([2.0]) == (2.0, 0.0)
    assert experiment.mean_std([float("nan"), 2.0]) == (2.0, 0.0)  # a score not computable yet is left out
    mean, std = experiment.mean_std([float("nan"), 2.0], drop_nan=False)  # an error must show
    assert mean != mean and std != std
    rows = [{"pair": "pen-pen", "mean": 0.5}, {"pair": "pen-cart", "mean": 1.5}]
    experiment.write_report(tmp_path, "t", rows, "| table |")
    assert list(csv.DictReader((tmp_path / "t.csv").open())) == [
        {"pair": "pen-pen", "mean": "0.5"},
        {"pair": "pen-cart", "mean": "1.5"},
    ]
    assert (tmp_path / "t.md").read_text() == "| table |\n"
