"""One resumable experiment (``gama table1``, ``gama dail``): stages of independent jobs (:mod:`gama.jobs`) whose
results are kept in ``out/results.json``.

The results file holds the ``settings`` the experiment's numbers depend on, each pair's resolved
:class:`~gama.config.GamaConfig` where GAMA is fitted (``settings`` hold only the overrides, and a changed default
must not reuse stale GAMA numbers), and one store per stage: job key -> result. :func:`open_results` takes the
directory's lock (one process per output directory: the file is read once and rewritten), reads the file and
refuses one made with other settings; :meth:`Results.run_stage` runs a stage's unfinished jobs and saves the file
(atomically) after each, so an interrupted run resumes where it stopped and a rerun recomputes nothing finished.
Table 1 (:mod:`gama.table1`) and the DAIL curves (:mod:`gama.dail.curves`) are two specifications of it: their
jobs, keys and tables. :func:`task_set`, :func:`mean_std`, :func:`write_report` and :func:`save_figure` are the
pieces they share.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gama import datasets
from gama.config import GamaConfig
from gama.demos import TaskSet
from gama.errors import UsageError
from gama.jobs import Backend, Job, run_jobs
from gama.rundir import atomic_write, differing_keys, run_lock

__all__ = ["RESULTS", "Results", "open_results", "task_set", "mean_std", "write_report", "save_figure"]

RESULTS = "results.json"


class Results:
    """An experiment's open results file: ``data`` (the parsed JSON), saved to ``path`` by :meth:`save`."""

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path, self.data = path, data

    def save(self) -> None:
        atomic_write(self.path, lambda tmp: tmp.write_text(json.dumps(self.data, indent=1)))

    def record_gama_config(self, pair: str, overrides: Mapping[str, Any], fitted: bool) -> None:
        """Record ``pair``'s resolved :class:`GamaConfig` under ``"gama_config"``, or, where GAMA results are
        ``fitted`` for the pair already, refuse them if they were fitted under another one (a saved config must
        match field for field: version 0.1 keeps no compatibility with results saved before a field existed)."""
        now = GamaConfig.for_pair(pair, **overrides).to_dict()
        recorded = self.data.setdefault("gama_config", {})
        saved = recorded.get(pair)
        if saved is None and not fitted:
            recorded[pair] = now
            return
        if saved != now:
            what = "no GamaConfig recorded" if saved is None else differing_keys(saved, now)
            raise UsageError(
                f"{self.path} holds GAMA results for {pair} fitted with another GamaConfig ({what}); choose another "
                f"--out, or delete the {pair!r} GAMA entries to refit them"
            )

    def run_stage(
        self,
        store: str,
        jobs: Sequence[Job],
        backend: Backend | None,
        progress: bool,
        desc: str,
        fills: Mapping[str, Sequence[str]] | None = None,
    ) -> None:
        """Run the jobs of ``jobs`` whose key ``store`` lacks, on ``backend``, and record each result under its key
        (and under every key ``fills[job.key]`` lists: one job whose result several entries share), saving the file
        after each."""

        def record(job: Job, result: Any) -> None:
            for key in (fills or {}).get(job.key, [job.key]):
                self.data[store][key] = result
            self.save()

        todo = [job for job in jobs if job.key not in self.data[store]]
        self.save()  # what was recorded before the first job (the GamaConfig, the data), kept if it fails
        run_jobs(todo, record, backend, progress=progress, desc=desc)


@contextlib.contextmanager
def open_results(out: Path, settings: dict[str, Any], stores: Sequence[str]) -> Iterator[Results]:
    """Hold ``out``'s lock and its results file: read (or started with ``settings`` and empty ``stores``), refused
    in one line if it is not such a file or was made with other settings."""
    with run_lock(out):
        path = out / RESULTS
        if not path.exists():
            results = Results(path, {"settings": settings, **{store: {} for store in stores}})
            results.save()
            yield results
            return
        remedy = "choose another --out or delete it"
        if not path.is_file():
            raise UsageError(f"{path} is not a regular file (a directory, FIFO or device); {remedy}")
        try:
            data = json.loads(path.read_bytes())
        except (ValueError, UnicodeDecodeError) as err:
            raise UsageError(f"{path} is not JSON ({' '.join(str(err).split())}); {remedy}") from None
        if not isinstance(data, dict) or not isinstance(data.get("settings"), dict):
            raise UsageError(f"{path} is not a results file (no 'settings' table); {remedy}")
        if data["settings"] != settings:
            what = differing_keys(data["settings"], settings)
            raise UsageError(f"{path} holds results made with other settings ({what}); {remedy}")
        missing = [key for key in (*stores, "gama_config") if not isinstance(data.setdefault(key, {}), dict)]
        if missing:
            raise UsageError(
                f"{path} is not a results file of this experiment ({missing[0]!r} is not a table); {remedy}"
            )
        yield Results(path, data)


def task_set(
    pair: str, root: str | None, episodes: int | None, progress: bool, who: str, target_episodes: int | None = None
) -> TaskSet:
    """The pair's task set under ``root``, generated first if there is none: ``episodes`` per task and side (None:
    about 1e5 transitions per domain), ``target_episodes`` per target task (None: the generator's default)."""
    if datasets.task_set_dir(pair, root).exists():
        return datasets.load_task_set(pair, root)
    n = episodes if episodes is not None else datasets.episodes_for_transitions(pair)
    targets = "" if target_episodes is None else f", {target_episodes} per target"
    print(f"{who}: generating the {pair} task set ({n} episodes per task and side{targets})")
    return datasets.make_task_set(pair, episodes=n, target_episodes=target_episodes, root=root, progress=progress)


def mean_std(values: Sequence[float], drop_nan: bool = True) -> tuple[float, float]:
    """Mean and sample standard deviation of the values (0 for one value, NaN for none), of those that are not NaN
    if ``drop_nan`` (a score not computable yet), else NaN where one is (an error that must show)."""
    values = [v for v in values if not (drop_nan and math.isnan(v))]
    if not values:
        return float("nan"), float("nan")
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def write_report(out: Path, stem: str, rows: Sequence[dict[str, Any]], markdown: str) -> None:
    """``out/STEM.csv`` (the rows, one column per key of the first; empty without rows) and ``out/STEM.md``
    (``markdown``)."""

    def write_csv(tmp: Path) -> None:
        with tmp.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if rows else [])
            writer.writeheader()
            writer.writerows(rows)

    atomic_write(out / f"{stem}.csv", write_csv)
    atomic_write(out / f"{stem}.md", lambda tmp: tmp.write_text(markdown + "\n"))


def save_figure(fig: Any, path: Path) -> Path:
    """Save a matplotlib figure as a PNG at ``path`` (atomically) and close it."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path
