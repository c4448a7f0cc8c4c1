"""The transfer baselines' RL step (:mod:`gama.dail.proxy`, :mod:`gama.dail.rl`): the proxy reward on hand-made
trajectories and through every baseline's state map, the multi-task env's seeded draws, a few hundred SAC steps
killed and resumed (bit-identical to an uninterrupted run), checkpoints holding code, forged or damaged (fuzzed)
refused or loaded without unpickling anything, and one RL method and the sanity row through the ``gama dail`` grid
on a tiny task set, and the sanity-curve benchmark on a problem it is given (plumbing, not numbers:
docs/experiments/dail-baselines-results.md has the measured ones)."""

from __future__ import annotations

import copy
import hashlib
import io
import json
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from payloads import Payload, live_payload

from benchmarks import dail_proxy_returns, dail_sac
from gama import cli
from gama.baselines import BASELINES, fitter
from gama.dail import curves, report, rl, sac_checkpoints
from gama.dail.methods import METHODS
from gama.dail.problems import PROBLEMS, get_problem, sanity_problem
from gama.dail.proxy import ComparisonSpace, MultiTaskEnv, ProxyReward
from gama.datasets import load_task_set, make_task_set
from gama.domains import get_domain
from gama.errors import UsageError
from gama.rundir import CheckpointError

TINY_SAC = rl.SACSettings(steps=180, hidden=(16,), learning_starts=30, batch_size=16)
TINY_FITS = {
    "cca": {"max_iter": 50},
    "uma": {"n_trajectories": 4},
    "if": {"rounds": 1, "steps_per_round": 30, "hidden": (16,), "feature_dim": 8},
    "ifo": {"steps": 30, "hidden": (16,)},
    "gw": {"n_points": 48, "restarts": 1},
}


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
@pytest.mark.parametrize("baseline", sorted(b for b in BASELINES if f"{b}-rl" in METHODS))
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
        MultiTaskEnv(
            {
                "reach2": get_domain("reach2").make("corner-0.20-ne"),
                "reach3": get_domain("reach3").make("corner-0.20-ne"),
            }
        )


def parameters(policy: rl.SACPolicy) -> dict[str, torch.Tensor]:
    return policy.model.policy.state_dict()


def test_a_killed_sac_run_resumes_from_its_checkpoint_bit_identically(tmp_path, monkeypatch):
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # where SB3's default logger would make folders
    whole = rl.train_sac(corners(), tmp_path / "whole", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert whole.model.num_timesteps == TINY_SAC.steps
    saved, save = [], sac_checkpoints.save

    def killed_after_the_second(out, identity, model, recorder, hook=None):
        save(out, identity, model, recorder, hook)
        saved.append(model.num_timesteps)
        if len(saved) == 2:
            raise KeyboardInterrupt  # as a kill right after a checkpoint: whatever came later is lost either way

    monkeypatch.setattr(sac_checkpoints, "save", killed_after_the_second)
    with pytest.raises(KeyboardInterrupt):
        rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert saved == [60, 120]  # episode boundaries (60-step episodes), past learning_starts: updates happened
    assert json.loads((tmp_path / "killed" / sac_checkpoints.CHECKPOINT).read_text())["steps"] == 120
    monkeypatch.setattr(sac_checkpoints, "save", save)
    resumed = rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert resumed.model.num_timesteps == TINY_SAC.steps and resumed.model._n_updates == whole.model._n_updates
    assert all(torch.equal(parameters(whole)[k], v) for k, v in parameters(resumed).items())
    assert np.array_equal(whole.model.replay_buffer.observations, resumed.model.replay_buffer.observations)

    # a finished run is loaded, not trained again; the policy acts deterministically in the env's action box
    again = rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    assert all(torch.equal(parameters(whole)[k], v) for k, v in parameters(again).items())
    obs, _ = corners().reset(seed=0)
    assert np.array_equal(again.act(obs), whole.act(obs)) and np.all(np.abs(again.act(obs)) <= 0.5)
    finished = json.loads((tmp_path / "killed" / sac_checkpoints.CHECKPOINT).read_text())
    assert finished["finished"] and "replay" not in finished
    with pytest.raises(CheckpointError, match="another run"):
        rl.train_sac(corners(), tmp_path / "killed", TINY_SAC, seed=4, progress=False)
    assert not list(
        (tmp_path / "tmp").glob("SB3-*")
    )  # three trainings (one killed, one resumed), a load: no logger folders


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory) -> Path:
    """A run directory as a run killed after its first checkpoint (60 of TINY_SAC's 180 steps) left it."""
    out = tmp_path_factory.mktemp("checkpointed")
    save = sac_checkpoints.save

    def killed(*args):
        save(*args)
        raise KeyboardInterrupt

    with pytest.MonkeyPatch.context() as patch, pytest.raises(KeyboardInterrupt):
        patch.setattr(sac_checkpoints, "save", killed)
        rl.train_sac(corners(), out, TINY_SAC, seed=3, checkpoint_every=60, progress=False)
    return out


def test_no_file_of_a_checkpoint_is_unpickled(checkpointed, tmp_path):
    marker, run = tmp_path / "MARKER", tmp_path / "run"
    payload = live_payload(marker)
    record = json.loads((checkpointed / sac_checkpoints.CHECKPOINT).read_text())

    def refused(files: dict[str, bytes], match: str) -> str:
        shutil.rmtree(run, ignore_errors=True)
        shutil.copytree(checkpointed, run)
        for name, data in files.items():
            (run / name).write_bytes(data)
        with pytest.raises(CheckpointError, match=match) as err:
            rl.train_sac(corners(), run, TINY_SAC, seed=3, checkpoint_every=60, progress=False)
        assert not marker.exists()
        return str(err.value)

    old = refused({"checkpoint.pkl": payload}, "checkpoint.pkl is a checkpoint in an old, unsafe format")
    assert "\n" not in old and "delete it" in old
    (run / "checkpoint.pkl").unlink()
    (run / "checkpoint.pkl").symlink_to(tmp_path / "missing")  # refused by its name alone: never opened
    with pytest.raises(CheckpointError, match="old, unsafe format"):
        rl.train_sac(corners(), run, TINY_SAC, seed=3, progress=False)
    refused({sac_checkpoints.CHECKPOINT: payload}, "checkpoint.json is not a readable SAC checkpoint")
    refused(
        {sac_checkpoints.tensor_path(run, record["sha256"]).name: payload},
        "SHA-256 is not the one checkpoint.json recorded",
    )
    # with the record's hash forged to match, torch's weights-only loader refuses them
    for data in (payload, tensor_file(Payload(marker))):
        assert "could run code" in refused(forged(record, data), "holds more than tensors and plain values and is not")


def forged(record: dict, data: bytes) -> dict[str, bytes]:
    """The files of a checkpoint whose tensor file is ``data``, with the ``record``'s hash forged to match."""
    sha256 = hashlib.sha256(data).hexdigest()
    return {
        sac_checkpoints.CHECKPOINT: json.dumps(record | {"sha256": sha256}).encode(),
        f"checkpoint-{sha256[:16]}.pt": data,
    }


def test_a_forged_checkpoint_whose_tensors_do_not_fit_is_refused(checkpointed, tmp_path):
    record = json.loads((checkpointed / sac_checkpoints.CHECKPOINT).read_text())
    tensors = torch.load(sac_checkpoints.tensor_path(checkpointed, record["sha256"]), weights_only=True)

    def load(edit: Callable[[dict], Any]) -> Any:
        edited = copy.deepcopy(tensors)
        edit(edited)
        for name, data in forged(record, tensor_file(edited)).items():
            (tmp_path / name).write_bytes(data)
        return rl._resume(tmp_path, record["identity"], corners(), TINY_SAC, 3, None)

    assert load(lambda t: None)[0].num_timesteps == 60  # as saved: it loads
    for edit, match in [
        (lambda t: t["policy"].popitem(), "Missing key"),
        (lambda t: t["critic_optimiser"]["state"][0].update(exp_avg=torch.zeros(1)), "optimiser's state does not fit"),
        (lambda t: t["critic_optimiser"]["state"].update({0: []}), "optimiser's state is list"),
        (lambda t: t["actor_optimiser"]["param_groups"][0].update(betas=(0.5, 0.5)), "hyper-parameters"),
        (lambda t: t.update(log_ent_coef=torch.zeros(())), "log_ent_coef has shape"),
        (lambda t: t["replay"].update(rewards=t["replay"]["rewards"].double()), "replay rewards is float64"),
        (lambda t: t["replay"].pop("dones"), "KeyError"),
        (lambda t: t.update(torch_random=torch.zeros(3, dtype=torch.uint8)), "RuntimeError"),
    ]:
        with pytest.raises(CheckpointError, match=f"checkpoint.json does not fit this run .*{match}"):
            load(edit)


def test_a_random_state_past_its_key_is_refused_before_it_crashes_the_process(checkpointed, tmp_path):
    """numpy's set_state takes a legacy state whose position lies past its key, and the next draw then reads past
    the key's memory (a segmentation fault, found by the fuzz test below on numpy 1.26): refused."""
    record = json.loads((checkpointed / sac_checkpoints.CHECKPOINT).read_text())
    data = sac_checkpoints.tensor_path(checkpointed, record["sha256"]).read_bytes()
    for field, value in [(2, 10**6), (2, -1), (1, [0] * 10), (0, "PCG64")]:
        edited = copy.deepcopy(record)
        edited["random"]["numpy"][field] = value
        for name, content in forged(edited, data).items():
            (tmp_path / name).write_bytes(content)
        with pytest.raises(CheckpointError, match="numpy's random state is not an MT19937 state"):
            rl._resume(tmp_path, record["identity"], corners(), TINY_SAC, 3, None)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.sampled_from([-1, 2**64]) | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


def edit(draw, tree: dict, value: Callable[[Any], st.SearchStrategy], most: int = 3) -> dict:
    """A copy of ``tree`` with one to ``most`` entries at any depth (of its dicts and lists; mostly deep, where the
    numbers are) deleted or replaced by a draw of ``value`` (given the entry it replaces)."""
    tree = copy.deepcopy(tree)
    for _ in range(draw(st.integers(1, most))):
        parent, key, node = None, None, tree
        while isinstance(node, (dict, list)) and node and (parent is None or draw(st.integers(0, 3)) > 0):
            parent, key = node, draw(st.sampled_from(list(node) if isinstance(node, dict) else range(len(node))))
            node = parent[key]
        if isinstance(parent, dict) and draw(st.booleans()):
            del parent[key]
        elif parent is not None:
            parent[key] = draw(value(node))
    return tree


def other_tensors(node: Any) -> st.SearchStrategy:
    """In the place of ``node``: a tensor of another shape, plain JSON, or if ``node`` is a tensor its zeros or itself
    as another dtype."""
    others = st.lists(st.integers(0, 3), max_size=3).map(torch.zeros) | JSON
    alike = st.sampled_from([torch.zeros_like(node), node.double()]) if isinstance(node, torch.Tensor) else JSON
    return alike | others


def tensor_file(tensors: Any) -> bytes:
    """``tensors`` as ``torch.save`` writes them."""
    data = io.BytesIO()
    torch.save(tensors, data)
    return data.getvalue()


@st.composite
def damaged(draw, record: dict, tensors: bytes) -> tuple[bytes, bytes, bool]:
    """A checkpoint's record and tensor file, one of them damaged: the record as random bytes, cut short, with some of
    its fields deleted or replaced by random JSON, or some numbers of its random states replaced by others; the
    tensor file cut short, with bytes flipped, random bytes, or its tensors edited (some deleted or replaced by others
    or by plain values) and saved again, and then maybe with the record's hash forged to match (whether it was is the
    third item)."""
    kinds = ["record bytes", "record cut", "record edits", "tensor bytes", *["random states", "tensor edits"] * 3]
    kind, text = draw(st.sampled_from(kinds)), json.dumps(record)  # thrice the two that can load
    if kind == "record bytes":
        return draw(st.binary(max_size=64)), tensors, False
    if kind == "record cut":
        return text[: draw(st.integers(0, len(text) - 1))].encode(), tensors, False
    if kind == "record edits":
        return json.dumps(edit(draw, record, lambda _: JSON)).encode(), tensors, False
    if kind == "random states":
        states = edit(draw, record["random"], lambda _: st.integers(0, 2**32 - 1))
        return json.dumps(record | {"random": states}).encode(), tensors, False
    if kind == "tensor edits":
        data = tensor_file(edit(draw, torch.load(io.BytesIO(tensors), weights_only=True), other_tensors, most=1))
    elif draw(st.booleans()):
        data = tensors[: draw(st.integers(0, len(tensors) - 1))] if draw(st.booleans()) else draw(st.binary())
    else:
        data = bytearray(tensors)
        for _ in range(draw(st.integers(1, 3))):
            data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
        data = bytes(data)
    forge = kind == "tensor edits" or draw(st.booleans())
    return (json.dumps(record | {"sha256": hashlib.sha256(data).hexdigest()}) if forge else text).encode(), data, forge


@pytest.mark.filterwarnings("ignore::UserWarning")  # torch's, on some of the junk
def test_fuzzed_checkpoints_load_or_raise_checkpoint_error(checkpointed, tmp_path):
    record = json.loads((checkpointed / sac_checkpoints.CHECKPOINT).read_text())
    tensors = sac_checkpoints.tensor_path(checkpointed, record["sha256"]).read_bytes()
    seen = Counter()

    @settings(max_examples=150, derandomize=True, deadline=None, database=None)
    @given(damaged(record, tensors))
    def check(case):
        text, data, forge = case
        for stale in tmp_path.glob("checkpoint*"):
            stale.unlink()
        (tmp_path / sac_checkpoints.CHECKPOINT).write_bytes(text)
        sac_checkpoints.tensor_path(
            tmp_path, hashlib.sha256(data).hexdigest() if forge else record["sha256"]
        ).write_bytes(data)
        start = time.process_time()
        try:
            model, _, finished = rl._resume(tmp_path, record["identity"], corners(), TINY_SAC, 3, None)
        except CheckpointError as err:
            message = str(err)
            assert message.startswith(str(tmp_path)) and message.endswith("to start over") and "\n" not in message
            fits = "does not fit this run" not in message
            seen["refused: the record"] += fits and message.startswith(str(tmp_path / sac_checkpoints.CHECKPOINT))
            seen["refused: the tensor file"] += message.startswith(str(tmp_path / "checkpoint-"))
            seen["refused: its state does not fit"] += not fits
        else:  # what loads can be used: it acts, and unless it finished it trains on
            assert rl.SACPolicy(model).act(corners().reset(seed=0)[0]).shape == (2,)
            if not finished:
                model.learn(2, reset_num_timesteps=False)
            seen["loaded"] += 1
            seen["loaded with a forged hash"] += forge
        assert time.process_time() - start < 2.0  # CPU time: a blow-up, not a loaded machine

    check()
    # about half the smallest counts over hypothesis 6.100-6.177 (docs/experiments/case-counts.md)
    require_cases(
        seen,
        {
            "loaded": 1,
            "loaded with a forged hash": 1,
            "refused: the record": 7,
            "refused: the tensor file": 1,
            "refused: its state does not fit": 42,
        },
    )


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_the_grid_scores_a_transfer_baseline_and_the_sanity_row_and_resumes(root, tmp_path, capsys):
    config = curves.DailConfig(
        problems=("D-R2R",),
        methods=("cca-rl", "truth-rl", "sac-true"),
        seeds=1,
        alignment_ns=(1,),
        adaptation_ks=(1,),
        rollouts=1,
        rl=replace(TINY_SAC, steps=60),
        baselines=TINY_FITS,
    )
    out = tmp_path / "out"
    results = curves.run(config, out, root, progress=False)
    assert set(results["scores"]) == {
        "D-R2R random-policy N=0 K=0 seed=0",
        "D-R2R self-expert N=0 K=0 seed=0",
        "D-R2R cca-rl N=1 K=1 seed=0",
        "D-R2R truth-rl N=1 K=1 seed=0",
        "D-R2R sac-true N=0 K=0 seed=0",
    }
    rows = {r["method"]: r for r in report.summarise(results, config)}
    assert (rows["cca-rl"]["curve"], rows["truth-rl"]["curve"], rows["sac-true"]["curve"]) == (
        "adaptation",
        "adaptation",
        "reference",
    )
    for run in ("D-R2R-cca-rl-n1-k1-seed0", "D-R2R-truth-rl-n1-k1-seed0", "D-R2R-sac-true-n0-k0-seed0"):
        assert json.loads((out / "rl" / run / sac_checkpoints.CHECKPOINT).read_text())["finished"]
    tables = report.write_tables(results, config, out)
    assert "| D-R2R | CCA + SAC |" in tables and "| D-R2R | Exact map + SAC |" in tables

    def checkpoints() -> dict:  # bytes and inode: a run trained again would write the same bytes to a new file
        return {p: (p.read_bytes(), p.stat().st_ino) for p in (out / "rl").glob("*/" + sac_checkpoints.CHECKPOINT)}

    saved = checkpoints()
    assert dail_proxy_returns.main(["--results", str(out), "--root", str(root)]) == 0  # the runs' proxy returns ...
    printed = [line.split(" | ") for line in capsys.readouterr().out.splitlines() if line.startswith("| D-R2R |")]
    assert [(row[1], row[5]) for row in printed] == [  # ... of both proxy rows, their SAC's own task scores beside
        (m, f"{results['scores'][f'D-R2R {m} N=1 K=1 seed=0']['score']:.3f}") for m in ("cca-rl", "truth-rl")
    ]
    assert all(float(row[8]) > 0 and float(row[9].rstrip(" |")) == float(row[8]) for row in printed)  # 60-step
    # episodes: both ratios of two negative returns agree
    assert checkpoints() == saved  # loaded, not trained
    assert curves.run(config, out, root, progress=False) == json.loads((out / "results.json").read_text()) == results
    with pytest.raises(UsageError, match="other settings"):  # another budget is another grid
        curves.run(replace(config, rl=TINY_SAC), out, root, progress=False)
    job = out / "rl" / "D-R2R-truth-rl-n1-k1-seed0"
    (job / sac_checkpoints.CHECKPOINT).unlink()  # the benchmark refuses, not retrains
    with pytest.raises(SystemExit) as refused:
        dail_proxy_returns.main(["--results", str(out), "--root", str(root)])
    assert refused.value.code == 2 and "holds no SAC checkpoint" in capsys.readouterr().err


def test_the_sanity_row_is_one_run_for_the_problems_that_share_it(root, tmp_path):
    assert [sanity_problem(p) for p in PROBLEMS] == ["D-R2R", "D-R2P", "D-R2R", "D-R2P", "D-R2R", "V-R2W"]
    config = curves.DailConfig(
        problems=("V-R2R", "D-R2R"),
        methods=("sac-true",),
        seeds=1,
        alignment_ns=(1,),
        adaptation_ks=(1,),
        episodes=2,
        rollouts=1,
        rl=replace(TINY_SAC, steps=60),
    )
    out = tmp_path / "out"
    scores = curves.run(config, out, root, progress=False)["scores"]
    assert scores["V-R2R sac-true N=0 K=0 seed=0"] == scores["D-R2R sac-true N=0 K=0 seed=0"]
    assert [p.name for p in (out / "rl").iterdir()] == ["D-R2R-sac-true-n0-k0-seed0"]  # one SAC run, under D-R2R


def test_the_exact_map_row_is_refused_where_a_pair_has_no_ground_truth():
    curves.DailConfig(problems=("D-R2R", "V-R2W"), methods=("truth-rl",))
    with pytest.raises(
        UsageError, match="truth-rl needs a pair with an exact ground truth; E-R2R's pair reach2-reach3"
    ):
        curves.DailConfig(problems=("D-R2R", "E-R2R"), methods=("truth-rl",))


def test_the_rl_methods_are_opt_in_and_named_in_the_help(capsys):
    sac = [m.name for m in METHODS.values() if m.sac]
    assert len(sac) == 9 and not set(curves.DailConfig().methods) & set(sac)
    with pytest.raises(SystemExit):
        cli.main(["dail", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(m in text for m in sac) and "--rl-steps" in text


def test_the_sanity_curve_benchmark_scores_the_problem_it_is_given(capsys):
    dail_sac.main(["--problem", "V-R2W", "--steps", "40", "--every", "20", "--rollouts", "1", "--hidden", "8"])
    rows = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines() if line.startswith("| ")][1:]
    assert [int(r[0]) for r in rows] == [20, 40] and all(0 <= float(r[1]) <= 1 for r in rows)
    # write's return (-1 a step off the vertices over 500 steps), not the default D-R2R's 60-step reach return
    assert all(float(r[2]) < -100 for r in rows)
    with pytest.raises(SystemExit) as refused:
        dail_sac.main(["--problem", "V-R2X"])
    assert refused.value.code == 2 and "invalid choice: 'V-R2X'" in capsys.readouterr().err
