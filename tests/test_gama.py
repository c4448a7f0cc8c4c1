"""GAMA (gama.run, gama.stages, gama.checkpoint, gama.restarts, gama.adapt, gama.evaluate): API and shapes,
learning, checkpoints and resume, errors."""

import csv
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest
import torch

from gama.adapt import adapt_demonstrations, adapt_policy, behavioral_cloning
from gama.alignment import Alignment
from gama.cli import main
from gama.config import GamaConfig
from gama.datasets import load_task_set, make_task_set
from gama.demos import Episode, transitions
from gama.domains import get_domain
from gama.metrics import expert_states, state_map_error
from gama.rollouts import mean_return, rollout
from gama.run import NonFiniteLossError, align
from gama.rundir import CheckpointError, content_sha256, run_lock
from gama.stages import Run
from gama.training import window_starts

SMALL = dict(map_hidden=(32, 32), dynamics_hidden=(32, 32), discriminator_hidden=(32, 32), policy_hidden=(32, 32))
TINY = GamaConfig(
    **SMALL,
    batch_size=64,
    model_steps=40,
    pretrain_steps=20,
    align_steps=40,
    inverse_steps=20,
    eval_every=10,
    eval_size=128,
    checkpoint_every=30,
    log_every=10,
)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("pen-pen", n_tasks=2, episodes=3, target_episodes=2, root=root, progress=False)
    return root


@pytest.fixture(scope="module")
def task_set(data_root):
    return load_task_set("pen-pen", root=data_root)


def _params(alignment: Alignment) -> dict[str, torch.Tensor]:
    return alignment.modules.state_dict()


def _same(a: Alignment, b: Alignment) -> bool:
    pa, pb = _params(a), _params(b)
    return pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)


def _log(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def tiny_run(task_set, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    return align(task_set, seed=3, config=TINY, out=out, progress=False), out


def test_maps_have_the_domains_shapes(tiny_run, task_set):
    alignment, _ = tiny_run
    obs_x, act_x, _ = transitions(task_set.alignment["swingup"][0])
    obs_y, act_y, _ = transitions(task_set.alignment["swingup"][1])
    assert alignment.map_states(obs_x).shape == (len(obs_x), obs_y.shape[1])
    assert alignment.map_actions(act_y).shape == (len(act_y), act_x.shape[1])
    assert alignment.inverse_map_states(obs_y).shape == (len(obs_y), obs_x.shape[1])
    assert alignment.map_states(obs_x[0]).shape == (3,)
    np.testing.assert_allclose(alignment.map_states(obs_x[:1])[0], alignment.map_states(obs_x[0]), rtol=1e-6)
    assert alignment.pair == "pen-pen" and alignment.info["complete"] and alignment.info["seed"] == 3
    with pytest.raises(ValueError, match=r"self observations must have shape \(N, 3\)"):
        alignment.map_states(np.zeros((4, 5)))


def test_run_directory_holds_log_checkpoint_and_alignment(tiny_run):
    alignment, out = tiny_run
    assert {"checkpoint.pt", "log.csv", "alignment.json", "alignment.pt"} <= {p.name for p in out.iterdir()}
    rows = _log(out / "log.csv")
    assert [int(r["step"]) for r in rows] == list(range(10, 121, 10))
    assert {r["stage"] for r in rows} == {"models", "pretrain", "align", "inverse"}
    first = TINY.model_steps + TINY.pretrain_steps + TINY.select_after * TINY.align_steps  # selection starts here
    gama_losses = [float(r["gama"]) for r in rows if r["gama"] and int(r["step"]) >= first]
    assert alignment.info["gama_loss"] == pytest.approx(min(gama_losses), rel=1e-6)


def test_training_lowers_the_losses(task_set, tmp_path):
    config = dataclasses.replace(
        TINY, model_steps=300, pretrain_steps=200, align_steps=1, inverse_steps=200, log_every=1, map_lr=1e-3
    )
    align(task_set, seed=0, config=config, out=tmp_path, progress=False)
    rows = _log(tmp_path / "log.csv")

    def series(stage, key):
        values = [float(r[key]) for r in rows if r["stage"] == stage]
        return np.mean(values[:3]), np.mean(values[-20:])

    for stage, key in (("models", "policy"), ("models", "dynamics"), ("pretrain", "bc"), ("inverse", "inverse")):
        first, last = series(stage, key)
        assert last < 0.85 * first, (stage, key, first, last)


@pytest.mark.parametrize(
    "options",
    [{}, {"grad_penalty": 1.0, "transition_features": True}, {"demo_discriminator": True, "discriminator_steps": 2}],
)
def test_adversarial_steps_train_the_discriminator(task_set, tmp_path, options):
    config = dataclasses.replace(
        TINY,
        model_steps=100,
        pretrain_steps=0,
        align_steps=300,
        inverse_steps=0,
        discriminator_lr=1e-3,
        adversarial_weight=1e-3,
        lr_decay=False,
        log_every=10,
        **options,
    )  # a weak generator, so the discriminator's progress shows
    align(task_set, seed=0, config=config, out=tmp_path, progress=False)
    d = [float(r["discriminator"]) for r in _log(tmp_path / "log.csv") if r["stage"] == "align"]
    assert np.mean(d[-5:]) < np.mean(d[:3]) - 0.05  # starts near 2 log 2 (chance) and learns


def test_align_patience_stops_the_stage_as_the_full_runs_log_says(task_set, tmp_path):
    """align_patience: the stopped run is the full run's prefix, cut at the first evaluation that comes
    align_patience evaluations after the lowest GAMA loss since selection started, as benchmarks.align_patience
    replays it from the full run's log; it keeps that lowest loss's maps, moves on to f^-1, and resumes to the
    same result."""
    from benchmarks.align_patience import evaluations, replay

    config = dataclasses.replace(TINY, align_steps=200, inverse_steps=20, log_every=10)
    align(task_set, seed=3, config=config, out=tmp_path / "full", progress=False)
    full = _log(tmp_path / "full" / "log.csv")
    patience, start = 3, config.model_steps + config.pretrain_steps + config.select_after * config.align_steps
    stop, best = replay(evaluations(tmp_path / "full" / "log.csv")[0], patience, start, config.eval_every)
    align_end = config.model_steps + config.pretrain_steps + config.align_steps
    assert stop < align_end - config.eval_every  # the rule fires well inside the stage

    stopped_config = dataclasses.replace(config, align_patience=patience)
    stopped = align(task_set, seed=3, config=stopped_config, out=tmp_path / "stopped", progress=False)
    rows = _log(tmp_path / "stopped" / "log.csv")
    assert rows[: len([r for r in full if int(r["step"]) <= stop])] == [r for r in full if int(r["step"]) <= stop]
    assert max(int(r["step"]) for r in rows if r["stage"] == "align") == stop
    assert [int(r["step"]) for r in rows if r["stage"] == "inverse"] == [align_end + 10, align_end + 20]
    assert (stopped.info["gama_loss"], stopped.info["best_step"]) == best[:2]
    assert stopped.info["complete"]

    align(task_set, seed=3, config=stopped_config, out=tmp_path / "resumed", progress=False, max_steps=stop - 5)
    assert _same(stopped, align(task_set, seed=3, config=stopped_config, out=tmp_path / "resumed", progress=False))
    with pytest.raises(ValueError, match="align_patience must be >= 0"):
        GamaConfig(align_patience=-1)


def test_selection_waits_and_the_result_is_the_averaged_map(task_set, tmp_path):
    """select_after: no map from the first part of the align stage is kept; map_average: the saved f is the
    moving average, not the last trained f."""
    config = dataclasses.replace(TINY, inverse_steps=0, map_average=0.9, select_after=0.5, lr_decay=True)
    alignment = align(task_set, seed=1, config=config, out=tmp_path, progress=False)
    start = config.model_steps + config.pretrain_steps
    assert alignment.info["best_step"] >= start + config.select_after * config.align_steps
    trained = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["modules"]["maps"]
    saved = alignment.modules.state_dict()
    assert any(not torch.equal(saved[k], trained[k]) for k in saved if k.startswith("f.net"))
    with pytest.raises(ValueError, match="map_average"):
        GamaConfig(map_average=1.0)


@pytest.mark.parametrize("decay", [True, False])
def test_models_stage_rate_follows_its_cosine(task_set, decay):
    """model_lr_decay: the fitted models' rate falls from model_lr to 0 over their stage (the fit ends at the
    minimum of a noisy regression, not wherever its last steps at the full rate left it); off, it stays."""
    config = dataclasses.replace(TINY, model_lr_decay=decay)
    run = Run(task_set, seed=0, config=config)
    rates = []
    for _ in range(config.model_steps):
        run.train_step()
        rates.append(run.optimizers["models"].param_groups[0]["lr"])
    n = config.model_steps
    expected = [config.model_lr * (0.5 * (1 + np.cos(np.pi * k / n)) if decay else 1.0) for k in range(n)]
    assert rates == pytest.approx(expected, rel=1e-12)
    assert (rates[-1] < 0.01 * config.model_lr) == decay


def test_same_seed_same_result_and_other_seed_differs(task_set, tiny_run):
    alignment, _ = tiny_run
    assert _same(alignment, align(task_set, seed=3, config=TINY, progress=False))
    assert not _same(alignment, align(task_set, seed=4, config=TINY, progress=False))


def test_multi_step_discriminator_sees_windows_inside_episodes(task_set, tmp_path):
    lengths = [3, 5]
    episodes = [types.SimpleNamespace(actions=np.zeros((n, 1))) for n in lengths]  # only their lengths count
    assert window_starts(episodes, 2, "expert").tolist() == [0, 1, 3, 4, 5, 6]
    with pytest.raises(ValueError, match="no expert episode has discriminator_steps = 6"):
        window_starts(episodes, 6, "expert")
    config = dataclasses.replace(TINY, discriminator_steps=3)
    align(task_set, seed=3, config=config, out=tmp_path, progress=False)
    discriminators = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["modules"]["discriminators"]
    assert discriminators["0.0.weight"].shape[1] == 4 * 3 + 3 * 1  # (s_0, a_0, s_1, a_1, s_2, a_2, s_3)


def test_demo_discriminator_sees_the_self_demonstrations_own_windows(task_set, tmp_path):
    """demo_discriminator: the fake input is f of k + 1 consecutive states of one self demonstration (no
    action, no fitted model), the real one k + 1 consecutive expert states."""
    config = dataclasses.replace(TINY, demo_discriminator=True, discriminator_steps=2)
    run = Run(task_set, seed=0, config=config)
    identity = {"f": lambda z: z, "g": lambda u: u}
    (s, _, s2), starts = run.x_data[0], run.x_starts[0]
    fake, _ = run.fake(0, starts, identity)
    assert torch.equal(fake, torch.cat([s[starts], s[starts + 1], s2[starts + 1]], dim=1))
    assert torch.equal(s2[starts], s[starts + 1])  # the windows stay inside episodes
    assert len(starts) == len(s) - len(task_set.alignment[run.tasks[0]][0])  # two-step windows: one fewer an episode
    steps = Run(task_set, seed=0, config=dataclasses.replace(config, transition_features=True))
    fake, _ = steps.fake(0, starts, identity)  # each later state enters as its scaled step
    scale = steps.step_scale
    expected = [s[starts], (s[starts + 1] - s[starts]) / scale, (s2[starts + 1] - s[starts + 1]) / scale]
    assert torch.allclose(fake, torch.cat(expected, dim=1))
    align(task_set, seed=3, config=config, out=tmp_path, progress=False, max_steps=75)  # stopped mid-alignment
    resumed = align(task_set, seed=3, config=config, out=tmp_path, progress=False)
    assert _same(resumed, align(task_set, seed=3, config=config, progress=False))
    modules = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["modules"]
    assert modules["discriminators"]["0.0.weight"].shape[1] == 3 * 3  # (s_0, s_1, s_2) of the permuted pendulum
    # nothing uses P_x, so it is not fitted: still its initial weights, and no dynamics loss logged
    initial = Run(task_set, seed=3, config=config).dynamics.state_dict()
    assert all(torch.equal(v, initial[k]) for k, v in modules["dynamics"].items())
    assert {r["dynamics"] for r in _log(tmp_path / "log.csv")} == {""}


def test_restarts_keep_the_lowest_gama_loss_and_resume(task_set, tiny_run, tmp_path):
    reference, _ = tiny_run
    config = dataclasses.replace(TINY, restarts=2)
    partial = align(task_set, seed=3, config=config, out=tmp_path, progress=False, max_steps=60)
    assert not partial.info["complete"] and partial.info["restart"] == 0
    assert not (tmp_path / "restart-1").exists() and not (tmp_path / "alignment.json").exists()
    kept = align(task_set, seed=3, config=config, out=tmp_path, progress=False)
    runs = [Alignment.load(tmp_path / f"restart-{r}") for r in range(2)]
    losses = [r.info["gama_loss"] for r in runs]
    assert losses[0] != losses[1] and kept.info["restart_gama_losses"] == losses
    assert _same(kept, runs[int(np.argmin(losses))]) and _same(Alignment.load(tmp_path), kept)
    # later restarts reuse restart 0's fitted models and skip their stage
    states = [torch.load(tmp_path / f"restart-{r}" / "checkpoint.pt", weights_only=True)["modules"] for r in range(2)]
    assert all(torch.equal(v, states[1]["policies"][k]) for k, v in states[0]["policies"].items())
    assert {r["stage"] for r in _log(tmp_path / "restart-1" / "log.csv")} == {"pretrain", "align", "inverse"}
    # restart 0 is the plain run of the seed (maps equal; only the config's restarts field differs)
    assert all(torch.equal(v, _params(reference)[k]) for k, v in _params(runs[0]).items())
    with pytest.raises(ValueError, match="restarts must be >= 1"):
        GamaConfig(restarts=0)


def test_restart_mean_averages_the_agreeing_restarts_and_refits_the_inverse(task_set, tmp_path):
    """average_restarts_within: the saved alignment maps states and actions to the mean of the agreeing
    restarts' maps, its f^-1 is refitted to that mean, and changing the field (or adding a restart) reuses the
    restarts already trained; a distance below the restarts' own keeps the lowest-loss one alone."""
    config = dataclasses.replace(TINY, restarts=2, average_restarts_within=100.0, inverse_steps=200)
    mean = align(task_set, seed=3, config=config, out=tmp_path, progress=False)
    runs = [Alignment.load(tmp_path / f"restart-{r}") for r in range(2)]
    obs_x, _, _ = transitions(task_set.alignment["swingup"][0])
    _, act_y, _ = transitions(task_set.alignment["swingup"][1])
    assert mean.info["averaged_restarts"] == [0, 1] and mean.info["restart"] == int(
        np.argmin(mean.info["restart_gama_losses"])
    )
    apart = mean.info["restarts_apart"]
    assert apart[mean.info["restart"]] == 0.0 and max(apart) > 0.0
    for method, inputs in (("map_states", obs_x), ("map_actions", act_y)):
        expected = (getattr(runs[0], method)(inputs) + getattr(runs[1], method)(inputs)) / 2
        np.testing.assert_allclose(getattr(mean, method)(inputs), expected, rtol=1e-5, atol=1e-6)
    loaded = Alignment.load(tmp_path)
    np.testing.assert_array_equal(loaded.map_states(obs_x), mean.map_states(obs_x))
    # the refitted f^-1 inverts the mean map better than the kept restart's own f^-1 does
    mapped = mean.map_states(obs_x)
    kept = runs[mean.info["restart"]]
    assert (
        np.abs(mean.inverse_map_states(mapped) - obs_x).mean() < np.abs(kept.inverse_map_states(mapped) - obs_x).mean()
    )
    # the restarts' checkpoints do not depend on how they are combined, nor on how many there are
    stamps = {r: (tmp_path / f"restart-{r}" / "checkpoint.pt").stat().st_mtime_ns for r in range(2)}
    alone = align(
        task_set, seed=3, config=dataclasses.replace(config, average_restarts_within=1e-9), out=tmp_path, progress=False
    )
    assert alone.info["averaged_restarts"] == [alone.info["restart"]] and _same(alone, kept)
    three = align(task_set, seed=3, config=dataclasses.replace(config, restarts=3), out=tmp_path, progress=False)
    assert {r: (tmp_path / f"restart-{r}" / "checkpoint.pt").stat().st_mtime_ns for r in range(2)} == stamps
    assert (
        len(three.info["restart_gama_losses"]) == 3
        and three.info["restart_gama_losses"][:2] == mean.info["restart_gama_losses"]
    )
    with pytest.raises(ValueError, match="average_restarts_within must be a finite number >= 0"):
        GamaConfig(average_restarts_within=-1)
    assert GamaConfig(grad_penalty=0).grad_penalty == 0.0  # an int where a number is asked for is accepted


def test_restarts_benchmark_compares_the_mean_map_with_the_kept_one(task_set, tiny_run, tmp_path, monkeypatch, capsys):
    """benchmarks.gama_restarts: each restart's error, the kept map's, and the mean map's with its ratio; a run
    without restarts is refused with the reason."""
    from benchmarks import gama_restarts

    kept = align(task_set, seed=3, config=dataclasses.replace(TINY, restarts=2), out=tmp_path, progress=False)
    monkeypatch.setattr(sys, "argv", ["bench", str(tmp_path)])
    gama_restarts.main()
    row = [c.strip() for c in capsys.readouterr().out.splitlines()[2].split("|")[1:-1]]
    obs = expert_states("pen-pen", kept.info["tasks"])
    maps = [Alignment.load(tmp_path / f"restart-{r}").map_states(obs) for r in range(2)]
    errors = [state_map_error(lambda _, m=m: m, "pen-pen", obs) for m in (*maps, kept.map_states(obs))]
    mean = state_map_error(lambda _: (maps[0] + maps[1]) / 2, "pen-pen", obs)
    assert row[1:5] == [
        f"{errors[0]:.4f}, {errors[1]:.4f}",
        f"{errors[2]:.4f}",
        f"{mean:.4f}",
        f"{mean / errors[2]:.3f}",
    ]
    monkeypatch.setattr(sys, "argv", ["bench", str(tiny_run[1])])
    with pytest.raises(SystemExit, match="restarts >= 2"):
        gama_restarts.main()


def test_interrupted_run_resumes_to_the_uninterrupted_result(task_set, tiny_run, tmp_path):
    reference, reference_dir = tiny_run
    partial = align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=75)  # mid "align"
    assert not partial.info["complete"] and partial.info["step"] == 75
    assert not (tmp_path / "alignment.json").exists()
    resumed = align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert _same(resumed, reference)
    assert _log(tmp_path / "log.csv") == _log(reference_dir / "log.csv")


def _resign(path, state: dict) -> None:
    """Write a checkpoint's ``state`` to ``path`` with its checksum recomputed (as a version that saved it would)."""
    state["sha256"] = content_sha256({k: v for k, v in state.items() if k != "sha256"})
    torch.save(state, path)


def test_a_checkpoint_config_must_match_field_for_field(task_set, tiny_run, tmp_path):
    """Version 0.1 keeps no compatibility with files saved before a field existed: a checkpoint whose config lacks a
    field (whatever its default) or holds an unknown one is another run's, refused in one line naming the config."""
    reference, out = tiny_run
    changes = {
        "transition_features": lambda c: c.pop("transition_features"),  # as saved by a version without the option
        "model_lr_decay": lambda c: c.pop("model_lr_decay"),  # an option whose default changed what a run does
        "option_from_the_future": lambda c: c.update(option_from_the_future=1),
    }
    for name, change in changes.items():
        directory = tmp_path / name
        directory.mkdir()
        state = torch.load(out / "checkpoint.pt", weights_only=True)
        change(state["fingerprint"]["config"])
        _resign(directory / "checkpoint.pt", state)
        with pytest.raises(CheckpointError, match="belongs to another run: its config does not match") as refused:
            align(task_set, seed=3, config=TINY, out=directory, progress=False)
        assert "\n" not in str(refused.value) and "the original settings to resume" in str(refused.value), name
        assert f"(differs in ['{name}'])" in str(refused.value)  # the field named, not two 2 kB dicts
    shutil.copy(out / "checkpoint.pt", tmp_path / "checkpoint.pt")  # the same config: the run resumes (finished)
    assert _same(align(task_set, seed=3, config=TINY, out=tmp_path, progress=False), reference)


def test_crash_after_the_last_checkpoint_replays_the_lost_steps(task_set, tiny_run, tmp_path):
    reference, reference_dir = tiny_run
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=30)  # checkpoint at 30
    saved = tmp_path / "saved.pt"
    shutil.copy(tmp_path / "checkpoint.pt", saved)
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=55)  # log rows up to 50
    shutil.copy(saved, tmp_path / "checkpoint.pt")  # as if the process died at step 55
    resumed = align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert _same(resumed, reference)
    assert _log(tmp_path / "log.csv") == _log(reference_dir / "log.csv")


def _tensorboard_scalars(directory) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(directory)).Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


def test_tensorboard_scalars_are_the_log_and_a_crash_replays_them_once(task_set, tiny_run, tmp_path):
    _, reference_dir = tiny_run
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=30, tensorboard=True)
    saved = tmp_path / "saved.pt"
    shutil.copy(tmp_path / "checkpoint.pt", saved)
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=55, tensorboard=True)
    shutil.copy(saved, tmp_path / "checkpoint.pt")  # the process died at step 55: events 40 and 50 are orphans
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, tensorboard=True)
    scalars = _tensorboard_scalars(tmp_path / "tensorboard")
    rows = _log(reference_dir / "log.csv")
    for column, group in (
        ("policy", "train"),
        ("bc", "train"),
        ("generator", "train"),
        ("gama", "eval"),
        ("truth_error", "eval"),
        ("inverse", "train"),
    ):
        logged = [(int(r["step"]), float(r[column])) for r in rows if r[column]]
        assert logged, column
        steps, values = zip(*scalars[f"{group}/{column}"])
        assert list(steps) == [step for step, _ in logged], column  # each step once, the orphans replaced
        assert np.allclose(values, [value for _, value in logged], rtol=1e-6), column


def test_tensorboard_needs_a_run_directory_and_the_package(task_set, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="out directory"):
        align(task_set, seed=3, config=TINY, progress=False, tensorboard=True)
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # as if tensorboard were not installed
    with pytest.raises(ImportError, match="pip install tensorboard"):
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, tensorboard=True)
    assert not (tmp_path / "checkpoint.pt").exists()  # refused before any training


def test_objective_at_truth_benchmark_compares_the_terms(task_set, data_root, tmp_path, monkeypatch, capsys):
    from benchmarks import gama_objective_at_truth
    from gama.demos import held_out_split

    train, _ = held_out_split(task_set, np.random.default_rng([3, 0]))  # the split --table1 rebuilds
    align(train, seed=3, config=TINY, out=tmp_path, progress=False)
    monkeypatch.setattr(sys, "argv", ["bench", str(tmp_path), "--root", str(data_root), "--table1"])
    gama_objective_at_truth.main()
    printed = capsys.readouterr().out
    assert "held-out BC, ground truth |" in printed and printed.count("| swingup") == 2
    assert "held-out BC error is the higher in" in printed
    # --from-truth: the maps regressed onto the ground truth, then the alignment stage run from there
    monkeypatch.setattr(
        sys, "argv", ["bench", str(tmp_path), "--root", str(data_root), "--table1", "--from-truth", "--warmup", "10"]
    )
    gama_objective_at_truth.main()
    printed = capsys.readouterr().out
    assert "fitted to the ground truth" in printed and "selected step" in printed


def test_policy_fit_benchmark_rows(task_set, data_root, monkeypatch, capsys):
    """benchmarks.gama_policy_fit on the tiny set with short rows and TINY's sizes: one row per recipe, the
    first row's ratio 1, distillation on the expert's own decisions lowers the policies' error, and with
    ``--gama`` a row's map is the one ``align`` gives with that config."""
    from benchmarks import gama_policy_fit
    from gama.demos import held_out_split

    rows = {
        "constant": {"model_steps": 60, "model_lr_decay": False},
        "cosine": {"model_steps": 60},
        "cosine-40k": {"model_steps": 120},
        "distilled": {"model_steps": 120},
    }
    monkeypatch.setattr(gama_policy_fit, "ROWS", rows)
    monkeypatch.setattr(gama_policy_fit, "DISTILL_STEPS", 1000)
    tiny = types.SimpleNamespace(for_pair=lambda pair, **overrides: dataclasses.replace(TINY, **overrides))
    monkeypatch.setattr(gama_policy_fit, "GamaConfig", tiny)
    argv = ["bench", "--pair", "pen-pen", "--seed", "3", "--root", str(data_root)]
    monkeypatch.setattr(sys, "argv", [*argv, "--gama"])
    gama_policy_fit.main()
    table = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines()[2:]]
    assert [r[0].strip() for r in table] == list(rows) and float(table[0][2]) == 1.0
    errors = {r[0].strip(): float(r[1]) for r in table}
    assert errors["distilled"] < 0.5 * errors["cosine-40k"]
    train, _ = held_out_split(task_set, np.random.default_rng([3, 0]))
    config = dataclasses.replace(TINY, inverse_steps=0, restarts=1, **rows["cosine"])
    aligned = align(train, seed=3, config=config, progress=False)
    states = expert_states("pen-pen", list(train.alignment))
    assert float(table[1][3]) == round(state_map_error(aligned.map_states, "pen-pen", states), 3)


def test_matching_bound_benchmark_rows(tiny_run, task_set, data_root, tmp_path, monkeypatch, capsys):
    """benchmarks.matching_bound prints the ground truth's matching distance for the pair with its ratio to the
    floor and GAMA's held-out errors from a results file, and with --runs a saved map's distance beside the
    ground truth's on the same samples."""
    from benchmarks import matching_bound as bench
    from gama.metrics import matching_distance

    alignment, run = tiny_run
    results = tmp_path / "results.json"
    fits = {"pen-pen gama seed=0": 0.1, "pen-pen gama seed=1": 0.2, "pen-pen cca seed=0": 9}
    results.write_text(json.dumps({"fits": {key: {"error_held_out": error} for key, error in fits.items()}}))
    argv = ["bench", "--pairs", "pen-pen", "--root", str(data_root), "--samples", "50", "--results", str(results)]
    monkeypatch.setattr(sys, "argv", [*argv, "--runs", str(run)])
    bench.main()
    lines = capsys.readouterr().out.splitlines()
    row, run_row = (lines[i].split("|")[1:-1] for i in (2, 6))
    truth = matching_distance("pen-pen", task_set, samples=50, rng=np.random.default_rng(0))
    assert [c.strip() for c in row[:4]] == [
        "pen-pen",
        f"{truth.distance:.3f}",
        f"{truth.floor:.3f}",
        f"{truth.distance / truth.floor:.2f}",
    ]
    assert row[4].strip() == "0.150 ± 0.071 (2 seeds)" and row[5].strip() == "0.057 ± 0.017"
    learned = matching_distance("pen-pen", task_set, alignment.map_states, 50, np.random.default_rng(0))
    nearer = sum(learned.by_task[t][0] < truth.by_task[t][0] for t in truth.by_task)
    assert [c.strip() for c in run_row] == [
        str(run),
        f"{learned.distance:.3f}",
        f"{truth.distance:.3f}",
        f"{nearer} of 2",
    ]


def test_saved_alignment_round_trips(tiny_run, tmp_path, task_set):
    alignment, _ = tiny_run
    alignment.save(tmp_path / "a")
    loaded = Alignment.load(tmp_path / "a")
    assert _same(alignment, loaded) and loaded.spec == alignment.spec
    obs_y, act_y, _ = transitions(task_set.alignment["swingup"][1])
    np.testing.assert_array_equal(loaded.map_actions(act_y), alignment.map_actions(act_y))
    np.testing.assert_array_equal(loaded.inverse_map_states(obs_y), alignment.inverse_map_states(obs_y))
    # a training option a later version renamed or dropped does not stop an alignment from loading
    spec = json.loads((tmp_path / "a" / "alignment.json").read_text())
    spec["config"]["retired_option"] = True
    (tmp_path / "a" / "alignment.json").write_text(json.dumps(spec))
    assert _same(alignment, Alignment.load(tmp_path / "a"))


def test_a_run_directory_in_use_is_refused_and_a_stale_lock_taken_over(task_set, tmp_path):
    with run_lock(tmp_path), pytest.raises(CheckpointError, match=f"in use by another run \\(process {os.getpid()}"):
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert not (tmp_path / "checkpoint.pt").exists()
    finished = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / "run.lock").write_text(finished.stdout.strip())  # left by a process that has exited
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert (tmp_path / "alignment.json").exists() and not list(tmp_path.glob("run.lock*"))


def test_corrupt_or_truncated_checkpoint_is_a_clear_error(task_set, tiny_run, tmp_path):
    _, out = tiny_run
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    data = (out / "checkpoint.pt").read_bytes()
    (tmp_path / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    torch.save({"format": "something else"}, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="not a GAMA checkpoint"):
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)


def test_checkpoint_of_another_run_is_refused(task_set, data_root, tiny_run, tmp_path):
    _, out = tiny_run
    shutil.copy(out / "checkpoint.pt", tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="its seed does not match"):
        align(task_set, seed=4, config=TINY, out=tmp_path, progress=False)
    with pytest.raises(CheckpointError, match="its config does not match"):
        align(task_set, seed=3, config=dataclasses.replace(TINY, map_lr=1e-4), out=tmp_path, progress=False)
    other = dataclasses.replace(task_set, alignment={"swingup": task_set.alignment["swingup"]})
    with pytest.raises(CheckpointError, match="its data does not match"):
        align(other, seed=3, config=TINY, out=tmp_path, progress=False)


def test_damaged_saved_alignment_is_a_clear_error(tiny_run, tmp_path):
    with pytest.raises(CheckpointError, match="is missing"):
        Alignment.load(tmp_path)
    alignment, _ = tiny_run
    alignment.save(tmp_path)
    (tmp_path / "alignment.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="cannot load the alignment"):
        Alignment.load(tmp_path)


def test_config_and_task_set_errors(task_set):
    with pytest.raises(ValueError, match="map_lr"):
        GamaConfig(map_lr=-1.0)
    with pytest.raises(ValueError, match="align_steps"):
        GamaConfig(align_steps=-5)
    with pytest.raises(ValueError, match="map_hidden"):
        GamaConfig(map_hidden=())
    with pytest.raises(ValueError, match="unknown GamaConfig fields"):
        GamaConfig.from_dict({"learning_rate": 1.0})
    assert GamaConfig.from_dict(TINY.to_dict()) == TINY
    empty = dataclasses.replace(task_set, alignment={"swingup": ([], task_set.alignment["swingup"][1])})
    with pytest.raises(ValueError, match="alignment task 'swingup' \\(self\\)"):
        align(empty, config=TINY, progress=False)


def test_policy_and_demonstration_adaptation(tiny_run, task_set):
    alignment, _ = tiny_run
    pen = get_domain("pen")
    obs_y, act_y, _ = transitions(task_set.target["swingup+0.3"][1])
    expert_policy = behavioral_cloning(obs_y, act_y, steps=50, hidden=(32, 32))
    env = pen.make("swingup+0.3")
    episode = rollout(env, adapt_policy(alignment, expert_policy), seed=1)
    assert episode["observations"].shape == (201, 3) and episode["actions"].shape == (200, 1)
    assert np.all(np.abs(episode["actions"]) <= 2.0 + 1e-5)  # g is squashed into the self action range
    assert np.isfinite(mean_return(env, pen.expert("swingup+0.3"), seeds=[1, 2]))
    obs_x, act_x = adapt_demonstrations(alignment, obs_y, act_y)
    assert obs_x.shape == obs_y.shape and act_x.shape == act_y.shape


def test_behavioral_cloning_fits_a_known_policy():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2000, 3)).astype(np.float32)
    act = np.tanh(obs @ np.array([[0.5], [-1.0], [0.3]], dtype=np.float32))
    policy = behavioral_cloning(obs, act, steps=600, hidden=(64, 64))
    error = np.mean([(policy.act(o) - a) ** 2 for o, a in zip(obs[:200], act[:200])])
    assert error < 0.01 * act.var()
    with pytest.raises(ValueError, match="matching non-empty"):
        behavioral_cloning(obs, act[:10])


def test_cli_align_then_evaluate(data_root, tmp_path, capsys):
    flags = [
        "--map-hidden",
        "32,32",
        "--dynamics-hidden",
        "32,32",
        "--discriminator-hidden",
        "32,32",
        "--policy-hidden",
        "32,32",
        "--batch-size",
        "64",
        "--model-steps",
        "30",
        "--pretrain-steps",
        "10",
        "--align-steps",
        "20",
        "--inverse-steps",
        "10",
        "--eval-every",
        "10",
        "--eval-size",
        "64",
    ]
    out = tmp_path / "run"
    assert (
        main(["align", "pen-pen", "--seed", "1", "--out", str(out), "--root", str(data_root), "--no-progress", *flags])
        == 0
    )
    assert "pen-pen seed 1: finished" in capsys.readouterr().out
    two = ["align", "pen-pen", "--seed", "1", "--out", str(tmp_path / "two"), "--root", str(data_root), "--no-progress"]
    two += ["--restarts", "2", "--average-restarts-within"]
    assert main([*two, "100", "--tensorboard", *flags]) == 0
    assert "(mean of restarts [0, 1] of 2; losses [" in capsys.readouterr().out
    assert main([*two, "0", *flags]) == 0
    printed = capsys.readouterr().out  # the same restarts, the lowest-loss one alone
    assert " of 2; losses [" in printed and "(restart " in printed and "mean of" not in printed
    for restart in (0, 1):  # each restart's run directory has its own TensorBoard run
        assert "eval/gama" in _tensorboard_scalars(tmp_path / "two" / f"restart-{restart}" / "tensorboard")
    args = [
        "evaluate",
        str(out),
        "--root",
        str(data_root),
        "--rollouts",
        "1",
        "--state-episodes",
        "1",
        "--bc-steps",
        "20",
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "state-map error (Table 1's metric" in printed and "swingup+0.3" in printed and "swingup-0.3" in printed
    assert "up to the domains' mirror" in printed
    saved = json.loads((out / "evaluation.json").read_text())
    assert saved["state_map_error_up_to_symmetry"] <= saved["state_map_error"]
    trained_on = Alignment.load(out).info["tasks"]  # two of the pendulum's five tasks: only theirs are scored
    assert len(trained_on) == 2
    states = expert_states("pen-pen", trained_on, episodes=1)
    assert saved["state_map_error"] == state_map_error(Alignment.load(out).map_states, "pen-pen", states)


def test_pair_defaults_apply_before_overrides():
    windows = GamaConfig(discriminator_steps=3, demo_discriminator=True)
    assert GamaConfig.for_pair("pen-cart") == GamaConfig.for_pair("pen-cart50") == windows
    steps = dataclasses.replace(windows, transition_features=True)
    half = dataclasses.replace(steps, align_steps=10000)
    assert GamaConfig.for_pair("pen-pen") == dataclasses.replace(half, restarts=2, average_restarts_within=0.25)
    assert GamaConfig.for_pair("pen-pen", restarts=1, average_restarts_within=0) == half
    reacher = GamaConfig.for_pair("reach2-reach2tp2")
    assert reacher.grad_penalty == 10.0 and reacher.discriminator_lr == 1e-3
    assert reacher.demo_discriminator and reacher.transition_features and reacher.discriminator_steps == 1
    assert reacher.align_steps == 10000 and reacher.batched_models
    assert GamaConfig.for_pair("reach2-reach2tp2", grad_penalty=0.0).grad_penalty == 0.0


def _flip_bit(path, tensor: torch.Tensor) -> None:
    """Flip one exponent bit of ``tensor``'s first entry where the file stores it (as a disk or copy error would)."""
    data = bytearray(path.read_bytes())
    at = data.find(tensor.numpy().tobytes())
    assert at >= 0, "the tensor's bytes are stored as they are"
    data[at + 3] ^= 0x40
    path.write_bytes(data)


def test_a_flipped_bit_in_a_checkpoint_or_saved_alignment_is_refused(task_set, tiny_run, tmp_path):
    alignment, _ = tiny_run
    align(task_set, seed=3, config=TINY, out=tmp_path / "run", progress=False, max_steps=75)
    checkpoint = tmp_path / "run" / "checkpoint.pt"
    _flip_bit(checkpoint, torch.load(checkpoint, weights_only=True)["modules"]["maps"]["f.net.0.weight"])
    with pytest.raises(CheckpointError, match="checkpoint.pt is damaged.*checksum.*delete it"):
        align(task_set, seed=3, config=TINY, out=tmp_path / "run", progress=False)
    alignment.save(tmp_path / "saved")
    _flip_bit(tmp_path / "saved" / "alignment.pt", alignment.modules["f"].net[0].weight.detach())
    with pytest.raises(CheckpointError, match="alignment.pt is damaged"):
        Alignment.load(tmp_path / "saved")


def test_a_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(task_set, tiny_run, tmp_path, monkeypatch):
    reference, _ = tiny_run
    assert math.isfinite(reference.info["gama_loss"]) and reference.info["best_step"] >= 0
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=60)  # checkpoints at 30 and 60
    good = (tmp_path / "checkpoint.pt").read_bytes()
    step = Run._align_step

    def diverging(self, k):  # the generator loss is NaN from the 71st step on
        return {**step(self, k), "generator": math.nan} if self.step >= 70 else step(self, k)

    monkeypatch.setattr(Run, "_align_step", diverging)
    with pytest.raises(
        NonFiniteLossError,
        match=r"generator loss is nan at step 71 \(align stage\).*checkpoint.pt "
        r"\(step 60\), was kept.*demonstrations were checked finite and "
        r"within 1e\+06 .*suspects are the settings",
    ) as err:
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert isinstance(err.value, FloatingPointError) and isinstance(err.value, ValueError)
    assert (tmp_path / "checkpoint.pt").read_bytes() == good and not (tmp_path / "alignment.json").exists()
    with pytest.raises(NonFiniteLossError, match="nothing was saved"):
        align(task_set, seed=3, config=TINY, progress=False)
    monkeypatch.undo()
    assert _same(align(task_set, seed=3, config=TINY, out=tmp_path, progress=False), reference)


@pytest.mark.parametrize(
    ("value", "problem"), [(math.nan, "hold NaN"), (1e7, r"hold 1e\+07, beyond the demonstrations' bound of 1e\+06")]
)
def test_a_task_set_built_in_python_with_a_nan_or_huge_value_is_refused_before_training(
    task_set, tmp_path, monkeypatch, value, problem
):
    """align() checks the demonstrations whatever built the task set (here Python, not the loader): the value is
    refused by where it is, before any step and before the run directory is made, not met later as a NaN loss."""
    self_eps, expert_eps = task_set.alignment["swingup"]
    observations = self_eps[1].observations.copy()
    observations[4, 0] = value
    edited = [self_eps[0], Episode(observations, self_eps[1].actions, self_eps[1].rewards), *self_eps[2:]]
    built = dataclasses.replace(task_set, alignment={**task_set.alignment, "swingup": (edited, expert_eps)})
    steps = _count_steps(monkeypatch)
    with pytest.raises(
        ValueError,
        match=rf"task set 'pen-pen', alignment task 'swingup', self episode 1: "
        rf"observations {problem}",
    ) as err:
        align(built, seed=3, config=TINY, out=tmp_path / "run", progress=False)
    assert "\n" not in str(err.value) and steps == [] and not (tmp_path / "run").exists()


def test_an_empty_run_is_refused():
    with pytest.raises(ValueError, match="align_steps must be >= 1, got 0"):
        GamaConfig(model_steps=0, pretrain_steps=0, align_steps=0, inverse_steps=0)


def _count_steps(monkeypatch) -> list[int]:
    steps, step = [], Run.train_step

    def counted(self):
        steps.append(self.step)
        return step(self)

    monkeypatch.setattr(Run, "train_step", counted)
    return steps


def test_raising_restarts_resumes_the_partial_run_and_lowering_them_keeps_restart_0(
    task_set, tiny_run, tmp_path, monkeypatch
):
    reference, _ = tiny_run
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=75)
    steps = _count_steps(monkeypatch)
    two = align(task_set, seed=3, config=dataclasses.replace(TINY, restarts=2), out=tmp_path, progress=False)
    total = TINY.model_steps + TINY.pretrain_steps + TINY.align_steps + TINY.inverse_steps
    assert len(steps) == (total - 75) + (total - TINY.model_steps)  # restart 0 resumed at 75, restart 1 whole
    assert not (tmp_path / "checkpoint.pt").exists() and _same(Alignment.load(tmp_path / "restart-0"), reference)
    assert _same(Alignment.load(tmp_path), two)
    steps.clear()
    one = align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)  # back to one: restart 0, no training
    assert steps == [] and _same(one, reference) and _same(Alignment.load(tmp_path), reference)


def test_changing_how_often_a_run_logs_or_checkpoints_resumes_it(task_set, tiny_run, tmp_path):
    reference, _ = tiny_run
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=75)
    config = dataclasses.replace(TINY, log_every=7, checkpoint_every=11)
    assert _same(align(task_set, seed=3, config=config, out=tmp_path, progress=False), reference)


@pytest.mark.parametrize("step", [10**9, -1])
def test_a_resigned_checkpoint_with_a_step_outside_the_run_is_refused(task_set, tmp_path, step):
    """A checkpoint re-signed (its checksum recomputed) with a step outside ``0..total steps`` is refused in one
    line naming the file and the fix, not resumed (a negative step) nor a traceback (a step past the end)."""
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=30)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    state["step"] = step
    _resign(tmp_path / "checkpoint.pt", state)
    with pytest.raises(CheckpointError, match=rf"checkpoint\.pt records step {step}, outside .*delete it") as e:
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("part", ["module", "optimiser moment", "optimiser NaN"])
def test_a_resigned_checkpoint_whose_tensors_do_not_fit_the_networks_is_refused(task_set, tmp_path, part):
    """Re-signed weights of another shape are a one-line refusal, not torch's traceback at load; an optimiser's
    moments of another shape (which torch loads and fails on at the next step) or holding NaN are refused too."""
    align(task_set, seed=3, config=TINY, out=tmp_path, progress=False, max_steps=30)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    if part == "module":
        weights = state["modules"]["policies"]
        name = next(iter(weights))
        weights[name] = torch.zeros(3, 3)
    else:
        moments = next(iter(state["optimizers"]["models"]["state"].values()))
        moments["exp_avg"] = torch.zeros(3, 3) if part == "optimiser moment" else moments["exp_avg"] * float("nan")
    _resign(tmp_path / "checkpoint.pt", state)
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt does not fit this run's networks .*delete it") as e:
        align(task_set, seed=3, config=TINY, out=tmp_path, progress=False)
    assert "\n" not in str(e.value)


def _resave(directory, weights: dict, spec: dict) -> None:
    """Write an alignment's weights and spec back, re-signed (the weights' checksum recomputed)."""
    torch.save(weights, directory / "alignment.pt")
    spec["weights_sha256"] = content_sha256(weights)
    (directory / "alignment.json").write_text(json.dumps(spec))


def test_a_resigned_alignment_with_nan_weights_or_bad_tasks_is_refused(tiny_run, tmp_path):
    """Non-finite weights (they crashed `gama evaluate` in the expert) and a malformed ``info.tasks`` are refused
    by ``Alignment.load`` in one line naming the file, even with a recomputed checksum."""
    alignment, _ = tiny_run
    alignment.save(tmp_path)
    spec = json.loads((tmp_path / "alignment.json").read_text())
    weights = torch.load(tmp_path / "alignment.pt", weights_only=True)
    assert spec["info"]["tasks"] == ["swingup"] or all(isinstance(t, str) for t in spec["info"]["tasks"])
    name = next(k for k, v in weights.items() if v.is_floating_point() and v.numel())
    bad = {**weights, name: weights[name].clone()}
    bad[name].view(-1)[0] = float("nan")
    _resave(tmp_path, bad, dict(spec))
    with pytest.raises(CheckpointError, match=r"alignment\.pt: .* holds NaN or infinite values") as e:
        Alignment.load(tmp_path)
    assert "\n" not in str(e.value)
    for tasks in ("swingup", [], [1], [""], ["swingup", "swingup"]):
        _resave(tmp_path, weights, {**spec, "info": {**spec["info"], "tasks": tasks}})
        with pytest.raises(CheckpointError, match=r"alignment\.json: info\.tasks is .* not a non-empty list"):
            Alignment.load(tmp_path)
    _resave(tmp_path, weights, dict(spec))
    assert _same(Alignment.load(tmp_path), alignment)


def test_a_checkpoint_or_alignment_holding_objects_is_refused_in_one_line(task_set, tiny_run, tmp_path):
    """torch's several-line weights_only refusal becomes one line saying why the file is not loaded."""
    align(task_set, seed=3, config=TINY, out=tmp_path / "run", progress=False, max_steps=30)
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    torch.save({**state, "best": types.SimpleNamespace()}, tmp_path / "run" / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="holds more than tensors and plain values and is not loaded") as e:
        align(task_set, seed=3, config=TINY, out=tmp_path / "run", progress=False)
    assert "\n" not in str(e.value)
    alignment, _ = tiny_run
    alignment.save(tmp_path / "saved")
    torch.save({"f": types.SimpleNamespace()}, tmp_path / "saved" / "alignment.pt")
    with pytest.raises(CheckpointError, match=r"alignment\.pt holds more than tensors") as e:
        Alignment.load(tmp_path / "saved")
    assert "\n" not in str(e.value)
    (tmp_path / "run" / "checkpoint.pt").write_bytes(b"not a checkpoint")  # damaged: torch says so in several lines
    with pytest.raises(CheckpointError, match=r"corrupt or truncated \(UnpicklingError: Unsupported operand") as e:
        align(task_set, seed=3, config=TINY, out=tmp_path / "run", progress=False)
    assert "\n" not in str(e.value)


def test_the_speed_benchmark_times_a_variant_beside_the_default(data_root, capsys):
    """benchmarks.gama_speed --variant: a named setting timed beside the default in the same run, its ratio printed;
    a field that is not GamaConfig's is refused in one line."""
    from benchmarks import gama_speed

    argv = ["--root", str(data_root), "--pairs", "pen-pen", "--steps-fraction", "0.001", "--repeats", "1"]
    gama_speed.main([*argv, "--variant", "disc64", "discriminator_hidden=64,64"])
    lines = capsys.readouterr().out.splitlines()
    assert "disc64: s a seed" in lines[1] and "before / disc64" in lines[1]
    row = [cell.strip() for cell in lines[3].split("|")[1:-1]]
    assert row[0] == "pen-pen" and len(row) == 4 + 3 * 2 and float(row[-1]) > 0
    with pytest.raises(SystemExit):
        gama_speed.main([*argv, "--variant", "bad", "no_such_field=1"])
    assert "--variant bad: expected FIELD=VALUE" in capsys.readouterr().err
