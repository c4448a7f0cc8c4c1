"""The transfer baselines' RL step (:mod:`gama.dail.proxy`, :mod:`gama.dail.rl`): the proxy reward on hand-made
trajectories and through every baseline's state map, the multi-task env's seeded draws, a few hundred SAC steps
killed and resumed (bit-identical to an uninterrupted run), and one RL method and the sanity row through the
``gama dail`` grid on a tiny task set, and the sanity-curve benchmark on a problem it is given (plumbing, not
numbers: docs/experiments/dail-baselines-results.md has the measured ones)."""

from __future__ import annotations

import json
import pickle
import tempfile
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch

from benchmarks import dail_proxy_returns, dail_sac
from gama import cli
from gama.baselines import fitter
from gama.dail import grid, rl
from gama.dail.methods import PROXY, RL_METHODS
from gama.dail.problems import PROBLEMS, get_problem, sanity_problem
from gama.dail.proxy import ComparisonSpace, MultiTaskEnv, ProxyReward
from gama.datasets import load_task_set, make_task_set
from gama.domains import get_domain
from gama.errors import UsageError
from gama.rundir import CheckpointError

TINY_SAC = rl.SACSettings(steps=180, hidden=(16,), learning_starts=30, batch_size=16)
TINY_FITS = {"cca": {"max_iter": 50}, "uma": {"n_trajectories": 4}, "if": {"rounds": 1, "steps_per_round": 30, "hidden": (16,), "feature_dim": 8},
             "ifo": {"steps": 30, "hidden": (16,)}, "gw": {"n_points": 48, "restarts": 1}}  # fmt: skip


class Replay(gym.Env):
    """Plays back ``trajectory`` (T + 1, d) whatever the actions: the agent whose states these are."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self, trajectory: np.ndarray):
        self.trajectory, self.t = np.asarray(trajectory, dtype=np.float64), 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.trajectory[0], {}

    def step(self, action):
        self.t += 1
        return self.trajectory[self.t], 0.0, False, self.t == len(self.trajectory) - 1, {}


def proxy_return(env: gym.Env) -> tuple[float, list[float]]:
    env.reset(seed=0)
    rewards, done = [], False
    while not done:
        _, reward, terminated, truncated, _ = env.step(np.zeros(1))
        rewards.append(reward)
        done = terminated or truncated
    return float(np.sum(rewards)), rewards


def test_the_proxy_reward_is_best_along_a_demonstration_and_worse_shifted():
    t = np.linspace(0.0, 1.0, 11)
    demo = np.stack([t, t**2], axis=1)
    other = np.stack([t, -t], axis=1)
    space = ComparisonSpace.fit(lambda obs: obs, [demo, other], dims=(0, 1))
    demos = [space.expert(demo), space.expert(other)]
    same, rewards = proxy_return(ProxyReward(Replay(demo), space.embed, demos))
    assert same == 0.0 and rewards == [0.0] * 10  # the nearest demonstration counts: following either is exact
    assert proxy_return(ProxyReward(Replay(other), space.embed, demos))[0] == 0.0
    late = np.concatenate([demo[:1], demo[:-1]])  # one step behind
    offset = demo + np.array([0.0, 0.1])
    for worse in (late, offset):
        assert proxy_return(ProxyReward(Replay(worse), space.embed, demos))[0] < same
    # past the end of a short demonstration its last state is the target: resting there costs nothing
    rest = np.concatenate([demo, np.repeat(demo[-1:], 5, axis=0)])
    assert proxy_return(ProxyReward(Replay(rest), space.embed, [space.expert(demo)]))[0] == 0.0
    # each dim is measured in units of its spread over the demonstrations
    wide = ComparisonSpace.fit(lambda obs: obs, [demo * np.array([1.0, 100.0])], dims=(0, 1))
    assert np.allclose(wide.expert(demo * np.array([1.0, 100.0])).std(axis=0), 1.0)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("reach2-dyn", episodes=2, target_episodes=1, root=root, progress=False)
    return root


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")  # CCA's few iterations, on purpose
@pytest.mark.parametrize("baseline", sorted(PROXY.values()))
def test_each_baselines_proxy_reward_is_best_along_the_mapped_demonstration(root, baseline):
    task_set = load_task_set("reach2-dyn", root)
    task_set = replace(task_set, alignment={t: task_set.alignment[t] for t in list(task_set.alignment)[:1]})
    state_map = fitter(baseline)(task_set, np.random.default_rng([0, 1]), **TINY_FITS[baseline])
    agent = task_set.target["corner-0.20-ne"][0][0].observations  # a self-domain trajectory ...
    demo = state_map.map_states(agent)  # ... and an expert demonstration it matches exactly under this map
    space = ComparisonSpace.fit(state_map.map_states, [demo], get_domain(get_problem("D-R2R").expert_domain).agent_dims)

    def replay(trajectory):
        return ProxyReward(Replay(trajectory), space.embed, [space.expert(demo)])

    same = proxy_return(replay(agent))[0]
    assert same == pytest.approx(0.0, abs=1e-3)  # float32 maps: one state at a time against the whole trajectory
    assert proxy_return(replay(np.concatenate([agent[:3], agent[:-3]])))[0] < same - 0.1  # three steps behind


def corners() -> MultiTaskEnv:
    x = get_domain("reach2")
    return MultiTaskEnv({t: x.make(t) for t in get_problem("D-R2R").targets[:4]})


def test_the_multi_task_env_draws_its_tasks_from_the_reset_seed():
    def draws(seed: int) -> tuple[list[str], list[np.ndarray]]:
        env = corners()
        tasks, firsts = [], []
        for i in range(12):
            obs, info = env.reset(seed=seed if i == 0 else None)
            tasks.append(info["task"])
            firsts.append(obs)
            assert env.task == info["task"]
            assert np.allclose(obs[-2:], get_domain("reach2").target_tasks[env.task]["goal"])
        return tasks, firsts

    tasks, firsts = draws(7)
    again, firsts_again = draws(7)
    assert tasks == again and all(np.array_equal(a, b) for a, b in zip(firsts, firsts_again))
    assert draws(8)[0] != tasks and len(set(tasks)) > 1
    with pytest.raises(gym.error.ResetNeeded):
        corners().step(np.zeros(2))
    with pytest.raises(ValueError, match="spaces differ"):
        MultiTaskEnv({"reach2": get_domain("reach2").make("corner-0.20-ne"),
                      "reach3": get_domain("reach3").make("corner-0.20-ne")})  # fmt: skip


def parameters(policy: rl.SACPolicy) -> dict[str, torch.Tensor]:
    return policy.model.policy.state_dict()


def test_a_killed_sac_run_resumes_from_its_checkpoint_bit_identically(tmp_path, monkeypatch):
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # where SB3's default logger would make folders
    whole = rl.train_sac(corners(), tmp_path / "whole", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert whole.model.num_timesteps == TINY_SAC.steps
    saved, save = [], rl._save

    def killed_after_the_second(out, identity, model, recorder, hook=None):
        save(out, identity, model, recorder, hook)
        saved.append(model.num_timesteps)
        if len(saved) == 2:
            raise KeyboardInterrupt  # as a kill right after a checkpoint: whatever came later is lost either way

    monkeypatch.setattr(rl, "_save", killed_after_the_second)
    with pytest.raises(KeyboardInterrupt):
        rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert saved == [60, 120]  # episode boundaries (60-step episodes), past learning_starts: updates happened
    assert pickle.loads((tmp_path / "killed" / rl.CHECKPOINT).read_bytes())["steps"] == 120
    monkeypatch.setattr(rl, "_save", save)
    resumed = rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert resumed.model.num_timesteps == TINY_SAC.steps and resumed.model._n_updates == whole.model._n_updates
    assert all(torch.equal(parameters(whole)[k], v) for k, v in parameters(resumed).items())
    assert np.array_equal(whole.model.replay_buffer.observations, resumed.model.replay_buffer.observations)

    # a finished run is loaded, not trained again; the policy acts deterministically in the env's action box
    again = rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert all(torch.equal(parameters(whole)[k], v) for k, v in parameters(again).items())
    obs, _ = corners().reset(seed=0)
    assert np.array_equal(again.act(obs), whole.act(obs)) and np.all(np.abs(again.act(obs)) <= 0.5)
    finished = pickle.loads((tmp_path / "killed" / rl.CHECKPOINT).read_bytes())
    assert finished["finished"] and "replay" not in finished
    with pytest.raises(CheckpointError, match="another run"):
        rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=4, progress=False)
    assert not list((tmp_path / "tmp").glob("SB3-*"))  # three trainings (one killed, one resumed), a load: no logger folders


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_the_grid_scores_a_transfer_baseline_and_the_sanity_row_and_resumes(root, tmp_path, capsys):
    config = grid.DailConfig(problems=("D-R2R",), methods=("cca-rl", "truth-rl", "sac-true"), seeds=1,
                             alignment_ns=(1,), adaptation_ks=(1,), rollouts=1, rl=replace(TINY_SAC, steps=60),
                             baselines=TINY_FITS)  # fmt: skip
    out = tmp_path / "out"
    results = grid.run(config, out, root, progress=False)
    assert set(results["scores"]) == {"D-R2R random-policy N=0 K=0 seed=0", "D-R2R self-expert N=0 K=0 seed=0",
                                      "D-R2R cca-rl N=1 K=1 seed=0", "D-R2R truth-rl N=1 K=1 seed=0",
                                      "D-R2R sac-true N=0 K=0 seed=0"}  # fmt: skip
    rows = {r["method"]: r for r in grid.summarise(results, config)}
    assert (rows["cca-rl"]["curve"], rows["truth-rl"]["curve"], rows["sac-true"]["curve"]) == (
        "adaptation", "adaptation", "reference")  # fmt: skip
    for run in ("D-R2R-cca-rl-n1-k1-seed0", "D-R2R-truth-rl-n1-k1-seed0", "D-R2R-sac-true-n0-k0-seed0"):
        assert pickle.loads((out / "rl" / run / rl.CHECKPOINT).read_bytes())["finished"]
    tables = grid.write_tables(results, config, out)
    assert "| D-R2R | CCA + SAC |" in tables and "| D-R2R | Exact map + SAC |" in tables
    checkpoints = {p: p.read_bytes() for p in (out / "rl").glob("*/" + rl.CHECKPOINT)}
    assert dail_proxy_returns.main(["--results", str(out), "--root", str(root)]) == 0  # the runs' proxy returns ...
    printed = [line.split(" | ") for line in capsys.readouterr().out.splitlines() if line.startswith("| D-R2R |")]
    assert [(row[1], row[5]) for row in printed] == [  # ... of both proxy rows, their SAC's own task scores beside
        (m, f"{results['scores'][f'D-R2R {m} N=1 K=1 seed=0']['score']:.3f}") for m in ("cca-rl", "truth-rl")]
    assert all(float(row[8]) > 0 and float(row[9].rstrip(" |")) == float(row[8]) for row in printed)  # 60-step
    # episodes: both ratios of two negative returns agree
    assert {p: p.read_bytes() for p in (out / "rl").glob("*/" + rl.CHECKPOINT)} == checkpoints  # loaded, not trained
    assert grid.run(config, out, root, progress=False) == json.loads((out / "results.json").read_text()) == results
    with pytest.raises(UsageError, match="other settings"):  # another budget is another grid
        grid.run(replace(config, rl=TINY_SAC), out, root, progress=False)
    (out / "rl" / "D-R2R-truth-rl-n1-k1-seed0" / rl.CHECKPOINT).unlink()  # the benchmark refuses, not retrains
    with pytest.raises(SystemExit) as refused:
        dail_proxy_returns.main(["--results", str(out), "--root", str(root)])
    assert refused.value.code == 2 and "holds no SAC checkpoint" in capsys.readouterr().err


def test_the_sanity_row_is_one_run_for_the_problems_that_share_it(root, tmp_path):
    assert [sanity_problem(p) for p in PROBLEMS] == ["D-R2R", "D-R2P", "D-R2R", "D-R2P", "D-R2R", "V-R2W"]
    config = grid.DailConfig(problems=("V-R2R", "D-R2R"), methods=("sac-true",), seeds=1, alignment_ns=(1,),
                             adaptation_ks=(1,), episodes=2, rollouts=1, rl=replace(TINY_SAC, steps=60))  # fmt: skip
    out = tmp_path / "out"
    scores = grid.run(config, out, root, progress=False)["scores"]
    assert scores["V-R2R sac-true N=0 K=0 seed=0"] == scores["D-R2R sac-true N=0 K=0 seed=0"]
    assert [p.name for p in (out / "rl").iterdir()] == ["D-R2R-sac-true-n0-k0-seed0"]  # one SAC run, under D-R2R


def test_the_exact_map_row_is_refused_where_a_pair_has_no_ground_truth():
    grid.DailConfig(problems=("D-R2R", "V-R2W"), methods=("truth-rl",))
    with pytest.raises(UsageError, match="truth-rl needs a pair with an exact ground truth; E-R2R's pair reach2-reach3"):
        grid.DailConfig(problems=("D-R2R", "E-R2R"), methods=("truth-rl",))


def test_the_rl_methods_are_opt_in_and_named_in_the_help(capsys):
    assert not set(grid.DailConfig().methods) & set(RL_METHODS)
    with pytest.raises(SystemExit):
        cli.main(["dail", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(m in text for m in RL_METHODS) and "--rl-steps" in text


def test_the_sanity_curve_benchmark_scores_the_problem_it_is_given(capsys):
    dail_sac.main(["--problem", "V-R2W", "--steps", "40", "--every", "20", "--rollouts", "1", "--hidden", "8"])
    rows = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines() if line.startswith("| ")][1:]
    assert [int(r[0]) for r in rows] == [20, 40] and all(0 <= float(r[1]) <= 1 for r in rows)
    # write's return (-1 a step off the vertices over 500 steps), not the default D-R2R's 60-step reach return
    assert all(float(r[2]) < -100 for r in rows)
    with pytest.raises(SystemExit) as refused:
        dail_sac.main(["--problem", "V-R2X"])
    assert refused.value.code == 2 and "invalid choice: 'V-R2X'" in capsys.readouterr().err
