"""DAIL (:mod:`gama.dail`): the problems as data, the target tasks' scores, GAMA-PA and GAMA-DA under the exact
ground truth of the 180-degree viewpoint pair, and the resumable ``gama dail`` grid on a tiny run (plumbing,
not numbers: docs/experiments/dail-results.md has the measured tables)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from gama import cli
from gama.adapt import adapt_demonstrations, adapt_policy
from gama.alignment import TruthAlignment
from gama.cli import dail as cli_dail
from gama.dail import curves
from gama.dail.methods import BCSettings, score
from gama.dail.problems import PROBLEMS, WALL_ORDER, Problem, get_problem, normalised, task_score
from gama.datasets import make_task_set
from gama.domains import get_domain, get_pair
from gama.envs.reacher import wall_goals
from gama.errors import UnknownName, UsageError
from gama.rollouts import UniformPolicy, rollout
from gama.rundir import CheckpointError, run_lock

VIEW = "reach2-reach2tp2"
TINY = {
    "seeds": 1,
    "alignment_ns": (1, 2),
    "adaptation_ks": (1,),
    "episodes": 2,
    "rollouts": 1,
    "bc": BCSettings(steps=20, hidden=(16,)),
    "gama": {
        "model_steps": 20,
        "pretrain_steps": 10,
        "align_steps": 20,
        "inverse_steps": 10,
        "eval_every": 10,
        "eval_size": 64,
        "batch_size": 32,
        "restarts": 1,
    },
}


@pytest.mark.parametrize("pair", ["pen-pen", "reach2-dyn", "reach2-reach2tp1", VIEW])
def test_the_truth_alignment_inverts_itself_and_copies_the_goal(pair):
    x, _ = get_pair(pair).domains
    obs = np.random.default_rng(0).normal(size=(5, len(x.agent_dims) + len(x.goal_dims)))
    truth = TruthAlignment(pair)
    np.testing.assert_allclose(truth.inverse_map_states(truth.map_states(obs)), obs, atol=1e-12)
    np.testing.assert_array_equal(truth.map_states(obs)[:, list(x.goal_dims)], obs[:, list(x.goal_dims)])
    np.testing.assert_allclose(
        truth.map_states(obs)[:, : len(x.agent_dims)], get_pair(pair).ground_truth.state_map(obs)
    )
    with pytest.raises(ValueError, match="reach2-reach3 has no ground truth"):
        TruthAlignment("reach2-reach3")


def test_every_problem_round_trips_and_names_its_domains():
    assert list(PROBLEMS) == ["D-R2R", "D-R2P", "E-R2R", "E-R2P", "V-R2R", "V-R2W"]
    for problem in PROBLEMS.values():
        data = json.loads(json.dumps(problem.to_dict()))
        assert Problem.from_dict(data) == problem
        assert (data["self_domain"], data["expert_domain"]) == (
            get_pair(problem.pair).self_domain,
            get_pair(problem.pair).expert_domain,
        )
    assert get_problem("V-R2W").targets == ("write",) and get_problem("E-R2P").targets == ("push",)
    assert len(get_problem("D-R2R").targets) == 12 and get_problem("D-R2R").pair == get_problem("D-R2P").pair


def test_the_wall_order_is_nested_and_spreads_directions_and_radii():
    assert sorted(WALL_ORDER) == sorted(wall_goals())
    for start in (0, 4, 8):
        assert {t[-1] for t in WALL_ORDER[start : start + 4]} == set("enws")
    assert {t.split("-")[1] for t in WALL_ORDER[:4]} == {"0.15", "0.20", "0.25"}
    problem = get_problem("V-R2R")
    assert problem.alignment_tasks(4) == problem.alignment_tasks(8)[:4] == WALL_ORDER[:4]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"targets": ["corner-0.20-ne", "corner-0.20-ne"]}, "names a task twice"),
        ({"targets": ["nowhere"]}, "has no target task 'nowhere'"),
        ({"alignment_order": []}, "names no task"),
        ({"self_domain": "reach3"}, "self_domain is 'reach3'"),
        ({"colour": "red"}, "unknown problem fields"),
    ],
)
def test_a_bad_definition_is_refused_with_its_reason(change, message):
    data = {**get_problem("D-R2R").to_dict(), **change}
    with pytest.raises(UsageError, match=message):
        Problem.from_dict(data)
    with pytest.raises(UsageError, match="missing"):
        Problem.from_dict({"name": "x"})
    with pytest.raises(UnknownName, match="known problems"):
        get_problem("D-R2X")
    with pytest.raises(UsageError, match="N must be in 1..12"):
        get_problem("D-R2R").alignment_tasks(13)


def test_task_scores_on_hand_made_final_infos():
    assert task_score("corner-0.20-ne", {"is_success": True}) == 1.0
    assert task_score("corner-0.20-ne", {"is_success": False}) == 0.0
    assert task_score("push", {"is_success": True}) == 1.0 and task_score("push", {"is_success": False}) == 0.0
    assert task_score("write", {"waypoints_reached": 7}) == 1.0
    assert task_score("write", {"waypoints_reached": 3}) == pytest.approx(3 / 7)
    assert normalised(0.5, 0.0, 1.0) == 0.5 and normalised(0.1, 0.1, 1.1) == 0.0
    assert np.isnan(normalised(0.3, 0.2, 0.2))


class Still:
    def reset(self, seed=None):
        pass

    def act(self, observation):
        return np.zeros(2, dtype=np.float32)


@pytest.mark.parametrize("task", ["corner-0.20-ne", "push", "write"])
def test_the_self_expert_succeeds_and_a_motionless_arm_fails_on_each_target_kind(task):
    problem = Problem("probe", VIEW, WALL_ORDER, (task,))
    x = get_domain("reach2")
    assert score(problem, x.expert, [0])["score"] == 1.0
    assert score(problem, lambda t: Still(), [0])["score"] == 0.0
    random = score(problem, lambda t: UniformPolicy(x.make(task).action_space), [0, 1])
    assert random["score"] < 1.0


def test_gama_pa_with_the_exact_maps_reproduces_the_self_expert_on_write():
    x, y = get_domain("reach2"), get_domain("reach2-tp2")
    env = x.make("write")
    adapted = rollout(env, adapt_policy(TruthAlignment(VIEW), y.expert("write")), 5)
    own = rollout(env, x.expert("write"), 5)
    np.testing.assert_allclose(adapted["observations"], own["observations"], atol=1e-9)
    np.testing.assert_allclose(adapted["actions"], own["actions"], atol=1e-6)
    problem = get_problem("V-R2W")
    assert score(problem, lambda t: adapt_policy(TruthAlignment(VIEW), y.expert(t)), [5])["score"] == 1.0


def test_gama_da_with_the_exact_maps_turns_expert_demonstrations_into_the_self_ones():
    x, y = get_domain("reach2"), get_domain("reach2-tp2")
    expert = rollout(y.make("corner-0.25-sw"), y.expert("corner-0.25-sw"), 3)
    own = rollout(x.make("corner-0.25-sw"), x.expert("corner-0.25-sw"), 3)
    obs, act = adapt_demonstrations(TruthAlignment(VIEW), expert["observations"], expert["actions"])
    assert not np.allclose(expert["observations"], own["observations"])  # the views differ
    np.testing.assert_allclose(obs, own["observations"], atol=1e-9)
    np.testing.assert_allclose(act, own["actions"], atol=1e-6)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set(VIEW, episodes=2, target_episodes=1, root=root, progress=False)
    return root


def test_a_half_finished_quick_grid_resumes_without_recomputing_anything(root, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_dail, "quick_config", lambda **o: curves.quick_config(**{**TINY, **o}))
    argv = ["dail", "--quick", "V-R2W", "--root", str(root), "--out", str(tmp_path), "--no-progress"]
    calls: list[str] = []
    fit, align = curves.fit_and_score, curves.fit_alignment

    def interrupted(*args):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(curves.score_key(*args[3:]))
        return fit(*args)

    monkeypatch.setattr(curves, "fit_and_score", interrupted)
    assert cli.main(argv) == 130
    assert "rerun the same command to resume" in capsys.readouterr().err
    saved = json.loads((tmp_path / "results.json").read_text())
    assert sorted(saved["scores"]) == sorted(calls) and len(saved["alignments"]) == 2  # N = 1 and 2
    finished = dict(saved["scores"])

    aligned: list[tuple] = []
    monkeypatch.setattr(curves, "fit_alignment", lambda *a: aligned.append(a) or align(*a))
    monkeypatch.setattr(curves, "fit_and_score", lambda *a: calls.append(curves.score_key(*a[3:])) or fit(*a))
    assert cli.main(argv) == 0
    everything = {curves.score_key(*p) for p in curves.grid_points(cli_dail.quick_config(problems=("V-R2W",)))}
    assert not aligned and len(calls) == len(set(calls)) == len(everything)  # the rest, once each
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["scores"]) == everything
    assert all(results["scores"][key] == value for key, value in finished.items())
    assert (tmp_path / "dail.csv").exists() and (tmp_path / "dail-alignment.png").exists()
    assert "Alignment complexity" in capsys.readouterr().out

    calls.clear()
    assert cli.main([*argv, "--json"]) == 0 and not calls and not aligned

    def not_json(constant: str):
        raise AssertionError(f"--json printed {constant}, which is not JSON")

    rows = json.loads(capsys.readouterr().out, parse_constant=not_json)["rows"]
    assert {r["method"] for r in rows} >= {"gama-pa", "gama-da", "self-demo", "pretrain", "random-map", "self-expert"}


def test_the_grid_refuses_other_settings_in_the_same_directory(root, tmp_path):
    config = curves.quick_config(**{**TINY, "problems": ("V-R2W",), "methods": ("self-demo",)})
    curves.run(config, tmp_path, str(root), progress=False)
    with pytest.raises(UsageError, match="other settings"):
        curves.run(
            curves.quick_config(**{**TINY, "rollouts": 2, "problems": ("V-R2W",)}), tmp_path, str(root), progress=False
        )
    # alignments remember the resolved GamaConfig: one made under another default (here: another align_steps, as
    # when PAIR_DEFAULTS changed) is not mixed with new ones
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["gama_config"][VIEW]["align_steps"] == TINY["gama"]["align_steps"]
    saved["alignments"][f"{VIEW} N=1 seed=0"] = {"seconds": 1.0, "gama_loss": 0.5}
    for edit, message in (
        (lambda c: c.update(align_steps=20000), r"differs in \['align_steps'\]"),
        (lambda c: c.clear(), "no GamaConfig recorded"),
    ):
        edited = json.loads(json.dumps(saved))
        edit(edited["gama_config"][VIEW])
        if not edited["gama_config"][VIEW]:
            del edited["gama_config"]
        (tmp_path / "results.json").write_text(json.dumps(edited))
        with pytest.raises(UsageError, match=message):
            curves.run(config, tmp_path, str(root), progress=False)


def test_only_seeds_computes_those_seeds_alone_and_an_out_of_range_one_is_refused(root, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_dail, "quick_config", lambda **o: curves.quick_config(**{**TINY, **o}))
    calls: list[str] = []
    fit = curves.fit_and_score
    monkeypatch.setattr(curves, "fit_and_score", lambda *a: calls.append(curves.score_key(*a[3:])) or fit(*a))
    argv = [
        "dail",
        "--quick",
        "V-R2W",
        "--methods",
        "self-demo",
        "--seeds",
        "2",
        "--root",
        str(root),
        "--out",
        str(tmp_path),
        "--no-progress",
        "--json",
    ]
    assert cli.main([*argv, "--only-seeds", "1"]) == 0
    saved = json.loads((tmp_path / "results.json").read_text())["scores"]
    assert calls and sorted(calls) == sorted(saved) and all(key.endswith("seed=1") for key in calls)
    assert {r["seeds"] for r in json.loads(capsys.readouterr().out)["rows"]} == {1}
    calls.clear()
    assert cli.main(argv) == 0  # the rest of the grid: seed 0 alone, seed 1 kept
    assert calls and all(key.endswith("seed=0") for key in calls)
    assert {r["seeds"] for r in json.loads(capsys.readouterr().out)["rows"]} == {2}

    assert cli.main([*argv, "--only-seeds", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--only-seeds [2]" in err and "raise --seeds to 3" in err and "\n" not in err


def test_a_grid_refuses_an_output_directory_that_another_run_holds(root, tmp_path):
    config = curves.quick_config(**{**TINY, "problems": ("V-R2W",), "methods": ("self-demo",)})
    with run_lock(tmp_path), pytest.raises(CheckpointError, match=f"in use by another run \\(process {os.getpid()}"):
        curves.run(config, tmp_path, str(root), progress=False)
    assert not (tmp_path / "results.json").exists()


def test_every_dail_pair_has_measured_gama_settings():
    """A pair without PAIR_DEFAULTS runs the paper's plain settings, under which reach2-dyn's map diverged
    (docs/dail.md, "GAMA's settings for every pair")."""
    from gama.config import PAIR_DEFAULTS, GamaConfig

    for problem in PROBLEMS.values():
        assert problem.pair in PAIR_DEFAULTS, problem.name
        assert GamaConfig.for_pair(problem.pair).grad_penalty > 0, problem.name
