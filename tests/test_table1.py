"""The ``gama table1`` machinery on a tiny pen-pen task set: fitting, scoring, resuming, tables, figure, CLI.

The run here is deliberately tiny (one task, a few episodes, a few GAMA steps): it checks the plumbing,
not the numbers (docs/table1.md has the measured table).
"""

from __future__ import annotations

import csv
import inspect
import json
import os

import numpy as np
import pytest

from gama import table1
from gama.baselines import fitter
from gama.cli import main
from gama.datasets import load_task_set, make_task_set
from gama.rundir import CheckpointError, run_lock

TINY_GAMA = {
    "model_steps": 20,
    "pretrain_steps": 10,
    "align_steps": 20,
    "inverse_steps": 0,
    "eval_every": 10,
    "eval_size": 64,
    "batch_size": 32,
}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("pen-pen", n_tasks=1, episodes=3, target_episodes=0, root=root, progress=False)
    return root


def tiny(**overrides) -> table1.Table1Config:
    return table1.Table1Config(
        **{"pairs": ("pen-pen",), "seeds": 2, "methods": ("gama", "cca", "random"), "gama": TINY_GAMA, **overrides}
    )


def by_seed(results, method: str, key: str = "error") -> dict[int, float]:
    """One method's pen-pen errors of one kind, by seed, from a results dict."""
    fits = results["fits"]
    return {s: fits[k][key] for s in range(5) if (k := table1.fit_key("pen-pen", method, s)) in fits}


def test_held_out_split_keeps_the_held_out_self_episodes_out_of_training(root):
    task_set = load_task_set("pen-pen", root)
    train, held = table1.held_out_split(task_set, np.random.default_rng(0))
    (self_all, expert_all), (self_train, expert_train) = task_set.alignment["swingup"], train.alignment["swingup"]
    assert len(self_train) == 2 and expert_train is expert_all
    held_rows = {row.tobytes() for row in held}
    assert not any(row.tobytes() in held_rows for ep in self_train for row in ep.observations)
    assert len(held) == sum(len(ep.observations) for ep in self_all) - sum(len(ep.observations) for ep in self_train)
    single = type(task_set)("pen-pen", {"swingup": (self_all[:1], expert_all)}, {}, {})
    with pytest.raises(ValueError, match="at least 2 per task"):
        table1.held_out_split(single, np.random.default_rng(0))


def test_run_scores_every_method_and_seed_then_resumes_without_refitting(root, tmp_path, monkeypatch):
    out = tmp_path / "out"
    results = table1.run(tiny(), out, root=str(root), progress=False)
    errors = {method: by_seed(results, method) for method in ("gama", "cca", "random")}
    assert len(results["fits"]) == 6 and all(set(seeds) == {0, 1} for seeds in errors.values())
    assert all(np.isfinite(e) and e > 0 for seeds in errors.values() for e in seeds.values())
    assert json.loads((out / "results.json").read_text())["fits"] == results["fits"]
    # the main row scores on the expert's own rollouts, the other on the held-out demonstrations
    from gama.metrics import expert_states, state_map_error

    train, held = table1.held_out_split(load_task_set("pen-pen", root), np.random.default_rng([1, 0]))
    cca = fitter("cca")(train, np.random.default_rng([1, 1]))
    on_expert = state_map_error(cca.map_states, "pen-pen", expert_states("pen-pen", ["swingup"], 5))
    assert errors["cca"][1] == pytest.approx(on_expert)
    on_held_out = state_map_error(cca.map_states, "pen-pen", held)
    assert by_seed(results, "cca", "error_held_out")[1] == pytest.approx(on_held_out)
    assert (out / "gama" / "pen-pen-seed0" / "alignment.json").is_file()  # GAMA's own run directory

    fits = []
    real = table1._fitter
    monkeypatch.setattr(table1, "_fitter", lambda *a: fits.append(a[0]) or real(*a))
    again = table1.run(tiny(), out, root=str(root), progress=False)
    assert fits == [] and again["fits"] == results["fits"]
    table1.run(tiny(seeds=3, methods=("cca",)), out, root=str(root), progress=False)
    assert fits == ["cca"]  # only the new seed is fitted
    with pytest.raises(ValueError, match="other settings"):
        table1.run(tiny(hyper={"if": {"rounds": 1}}), out, root=str(root), progress=False)
    # GAMA results remember the resolved GamaConfig, so a changed default cannot reuse them; a config saved before a
    # field existed is another config (version 0.1 keeps no compatibility with such files)
    saved = json.loads((out / "results.json").read_text())
    assert saved["gama_config"]["pen-pen"]["align_steps"] == TINY_GAMA["align_steps"]
    for change, field in (
        (lambda c: c.pop("align_patience"), "align_patience"),
        (lambda c: c.update(map_lr=1.0), "map_lr"),
        (lambda c: c.update(retired_option=1), "retired_option"),
    ):
        edited = json.loads(json.dumps(saved))
        change(edited["gama_config"]["pen-pen"])
        (out / "results.json").write_text(json.dumps(edited))
        with pytest.raises(ValueError, match=rf"another GamaConfig \(differs in \['{field}'\]"):
            table1.run(tiny(), out, root=str(root), progress=False)
    del edited["gama_config"]
    (out / "results.json").write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="no GamaConfig recorded"):
        table1.run(tiny(), out, root=str(root), progress=False)


def test_a_table_refuses_an_output_directory_that_another_run_holds(root, tmp_path):
    with run_lock(tmp_path), pytest.raises(CheckpointError, match=f"in use by another run \\(process {os.getpid()}"):
        table1.run(tiny(methods=("random",)), tmp_path, root=str(root), progress=False)
    assert not (tmp_path / "results.json").exists()


def test_tables_and_figure_are_written_from_the_results(root, tmp_path):
    out = tmp_path / "out"
    config = tiny()
    results = table1.run(config, out, root=str(root), progress=False)
    markdown = table1.write_tables(results, config, out)
    assert "| pen-pen | expert rollouts (2 seeds) |" in markdown and "0.72 ± 0.25" in markdown  # the paper's CCA entry
    rows = list(csv.DictReader((out / "table1.csv").open()))
    assert [r["method"] for r in rows] == ["gama", "cca", "random"]
    cca = by_seed(results, "cca")
    assert float(rows[1]["mean"]) == pytest.approx(np.mean(list(cca.values())))
    assert float(rows[1]["std"]) == pytest.approx(np.std(list(cca.values()), ddof=1))
    mirrored = by_seed(results, "cca", "error_up_to_symmetry")
    assert all(mirrored[s] <= cca[s] for s in cca)  # the nearest of the ground truth and its mirror
    assert float(rows[1]["mean_sym"]) == pytest.approx(np.mean(list(mirrored.values())))
    assert "| | up to the mirror |" in markdown and "| | held-out demonstrations |" in markdown
    held = by_seed(results, "cca", "error_held_out")
    assert float(rows[1]["mean_held"]) == pytest.approx(np.mean(list(held.values())))
    figure = table1.plot_learned_against_truth(out, config.pairs, out / "maps.png")
    assert figure.is_file() and figure.stat().st_size > 10_000
    assert sorted(p.name for p in (out / "maps").iterdir()) == ["pen-pen-cca.npz", "pen-pen-gama.npz"]


def test_quick_presets_are_valid_settings():
    from gama.config import GamaConfig

    quick = table1.quick_config()
    GamaConfig(**quick.gama)
    for name, hyper in quick.hyper.items():
        assert set(hyper) <= set(inspect.signature(fitter(name)).parameters), name
    assert quick.seeds == 2 and table1.full_config().seeds == 5
    assert set(table1.full_config().methods) == set(table1.ALIGNERS)


def test_cli_prints_the_table_and_writes_the_files(root, tmp_path, capsys):
    out = tmp_path / "cli"
    code = main(
        [
            "table1",
            "--pairs",
            "pen-pen",
            "--methods",
            "cca",
            "uma",
            "--seeds",
            "1",
            "--root",
            str(root),
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0
    assert "| pen-pen | expert rollouts (1 seed) |" in printed and "pen-pen: 1 alignment tasks" in printed
    assert {"results.json", "table1.csv", "table1.md", "table1-maps.png"} <= {p.name for p in out.iterdir()}
    with pytest.raises(SystemExit):
        main(["table1", "--methods", "tpil"])
