"""TPIL and SAIL (:mod:`gama.dail.adversarial`): the discriminator learns on a tiny fixed set, TPIL's gradient
reversal reverses and confuses its domain classifier, the relabelled reward is the current discriminator's, a
killed SAC run with the adversarial reward resumes bit-identically (discriminator included), and both methods run
through the ``gama dail`` grid on a tiny task set (plumbing, not numbers:
docs/experiments/dail-baselines-results.md)."""

from __future__ import annotations

import copy
import hashlib
import io
import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from gama.dail import adversarial as adv
from gama.dail import curves, report, rl, sac_checkpoints
from gama.dail.problems import PROBLEMS, get_problem
from gama.dail.proxy import MultiTaskEnv
from gama.datasets import make_task_set
from gama.domains import get_domain
from gama.errors import UsageError
from gama.rollouts import UniformPolicy, rollout
from gama.rundir import CheckpointError

TINY_SAC = rl.SACSettings(steps=180, hidden=(16,), learning_starts=30, batch_size=16)
TINY_ADV = rl.AdversarialSettings(hidden=(16, 16), batch_size=32, update_every=20, updates=3, failure_episodes=1)
TASKS = get_problem("D-R2R").targets[:2]


def episodes(domain: str, expert: bool, n: int = 2) -> list[np.ndarray]:
    """``n`` episodes per task of TASKS in ``domain``: its expert's, or uniform-random actions'."""
    d = get_domain(domain)
    out = []
    for task in TASKS:
        env = d.make(task)
        policy = d.expert(task) if expert else UniformPolicy(env.action_space)
        out += [rollout(env, policy, 100 + s)["observations"] for s in range(n)]
    return out


def test_every_problems_domains_declare_the_fingertip_and_the_goal_as_task_dims():
    for problem in map(get_problem, PROBLEMS):
        for name in (problem.self_domain, problem.expert_domain):
            d = get_domain(name)
            k = len(d.action_labels)
            assert [d.observation_labels[i] for i in d.task_dims] == [f"c{k}_x", f"c{k}_y", "goal_x", "goal_y"]


def classifier_loss(hook: adv.AdversarialImitation, agent: np.ndarray) -> float:
    with torch.no_grad():
        return float(hook.losses(hook.expert, agent, hook.negatives)["classifier"])


@pytest.mark.parametrize("method", ["tpil", "sail"])
def test_the_discriminator_learns_to_tell_the_demonstrations_from_the_agent(method):
    # E-R2R's domains for TPIL (reach2 padded to reach3's 11 entries), V-R2W's for SAIL (the viewed fingertip)
    x, y = get_domain("reach2"), get_domain("reach3" if method == "tpil" else "reach2-tp2")
    demos = episodes(y.name, expert=True)
    settings = replace(TINY_ADV, updates=200, learning_rate=3e-3)
    hook = adv.tpil(x, y, demos, TASKS, settings, 0) if method == "tpil" else adv.sail(x, y, demos, settings, 0)
    agent = hook.inputs(np.concatenate([e[1:] for e in episodes("reach2", expert=False)]))
    if method == "tpil":
        assert agent.shape[1] == hook.expert.shape[1] == 11
        assert np.array_equal(adv.pad(np.ones((1, 8)), 11), [[1.0] * 8 + [0.0] * 3])
        assert hook.negatives.shape == (len(TASKS) * 60, 11)  # one uniform-random reach3 episode per task
    else:
        assert agent.shape[1] == hook.expert.shape[1] == 4  # fingertip (x, y) and goal (x, y)
        theirs = np.concatenate([d[1:] for d in demos])[:, [2, 3, 6, 7]]
        assert np.allclose(hook.scale.inverse(hook.expert), theirs)  # the expert's entries, as its view gives them
    before = classifier_loss(hook, agent)
    hook.update(agent)
    after = classifier_loss(hook, agent)
    assert after < 0.5 * before, (before, after)  # from 2 log 2 (chance, both terms)
    # SAIL sees only where the fingertip is: the random arm's first states lie where the expert's do
    assert np.mean(hook.logits(hook.expert) > 0) > 0.8 and np.mean(hook.logits(agent) < 0) > 0.8
    # the reward is the logit log D - log(1 - D), clipped
    clip = replace(TINY_ADV, reward_clip=0.5)
    hook.settings = clip
    reward = hook.reward(np.concatenate([e[1:] for e in episodes("reach2", expert=False)]))
    assert reward.dtype == np.float32 and reward.min() == -0.5


def toy(domain_weight: float, seed: int = 0) -> tuple[adv.AdversarialImitation, np.ndarray]:
    """Entry 0 tells expert (+1) from non-expert (-1) states in either domain, entry 1 the expert domain (+1) from
    the self domain (-1): a domain classifier on raw inputs is exact, one on confused features is not."""
    rng = np.random.default_rng(0)

    def points(expertness: float, domain: float) -> np.ndarray:
        return np.array([expertness, domain]) + 0.3 * rng.standard_normal((128, 2))

    settings = replace(TINY_ADV, updates=40, domain_weight=domain_weight, learning_rate=1e-3)
    hook = adv.AdversarialImitation(
        lambda o: o, points(1, 1), settings, seed, negatives=points(-1, 1), domain_confusion=True
    )
    return hook, hook.inputs(points(-1, -1))


def test_tpils_domain_loss_reaches_the_features_reversed():
    hook, agent = toy(domain_weight=0.5)
    net = hook.network
    params = list(net.features.parameters())
    reversed_ = torch.autograd.grad(hook.losses(hook.expert, agent, hook.negatives)["domain"], params)
    # the same loss without the reversal layer
    batches = [torch.as_tensor(b) for b in (hook.expert, agent, hook.negatives)]
    logit = [net.domain(net.features(b)).squeeze(-1) for b in batches]
    theirs = torch.cat([logit[0], logit[2]])
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    plain = bce(theirs, torch.ones_like(theirs)) + bce(logit[1], torch.zeros_like(logit[1]))
    for r, p in zip(reversed_, torch.autograd.grad(plain, params, retain_graph=True)):
        assert torch.allclose(r, -0.5 * p) and p.abs().sum() > 0
    # the domain classifier itself descends its loss: its gradient is not reversed
    heads = list(net.domain.parameters())
    for r, p in zip(
        torch.autograd.grad(hook.losses(hook.expert, agent, hook.negatives)["domain"], heads),
        torch.autograd.grad(plain, heads),
    ):
        assert torch.allclose(r, p)


def test_tpils_domain_classifier_is_confused_while_the_classifier_learns():
    def accuracies(weight: float) -> tuple[float, float]:
        hook, agent = toy(weight)
        domain = []
        for _ in range(10):
            hook.update(agent)
            domain.append(hook.domain_accuracy(hook.negatives, agent))  # non-expert states of both domains
        domain = domain[4:]  # after a warm-up: the reversed game oscillates, so its mean over six snapshots
        non_expert = np.concatenate([hook.negatives, agent])
        expert = (np.mean(hook.logits(hook.expert) > 0) + np.mean(hook.logits(non_expert) < 0)) / 2
        return float(np.mean(domain)), float(expert)

    confused, learned = accuracies(1.0)
    plain, learned_plain = accuracies(0.0)  # no reversal: the features keep the domain, the classifier finds it
    assert learned > 0.95 and learned_plain > 0.95
    assert plain > 0.95 and confused < 0.8, (confused, plain)


def corners() -> MultiTaskEnv:
    x = get_domain("reach2")
    return MultiTaskEnv({t: x.make(t) for t in TASKS})


def sail_hook(settings: rl.AdversarialSettings = TINY_ADV) -> adv.AdversarialImitation:
    return adv.sail(get_domain("reach2"), get_domain("reach2-noisy"), DEMOS, settings, 3)


def tpil_hook(settings: rl.AdversarialSettings = TINY_ADV) -> adv.AdversarialImitation:
    return adv.tpil(get_domain("reach2"), get_domain("reach2-noisy"), DEMOS, TASKS, settings, 3)


DEMOS = episodes("reach2-noisy", expert=True, n=1)


def test_the_relabelled_reward_is_the_current_discriminators(tmp_path):
    hook = sail_hook()
    policy = rl.train_sac(corners(), tmp_path, replace(TINY_SAC, steps=90), seed=3, progress=False, hook=hook)
    buffer = policy.model.replay_buffer
    assert isinstance(buffer, adv.RelabelledReplayBuffer)
    batch = buffer.sample(64)  # as SAC samples it
    assert np.array_equal(batch.rewards.numpy()[:, 0], hook.reward(batch.next_observations.numpy()))
    rows = np.arange(0, buffer.size(), 3)
    first = buffer._get_samples(rows)
    assert np.array_equal(first.next_observations.numpy(), buffer.next_observations[rows, 0])
    assert not np.allclose(first.rewards.numpy()[:, 0], buffer.rewards[rows, 0])  # not the env's stored reward
    hook.update(hook.inputs(buffer.next_observations[: buffer.size(), 0]))  # the discriminator moves on ...
    again = buffer._get_samples(rows)
    assert not np.array_equal(again.rewards.numpy(), first.rewards.numpy())  # ... and so do the sampled rewards
    assert np.array_equal(again.rewards.numpy()[:, 0], hook.reward(buffer.next_observations[rows, 0]))


def test_a_killed_adversarial_run_resumes_bit_identically(tmp_path, monkeypatch):
    whole_hook = tpil_hook()
    initial = whole_hook.state_dict()["network"]
    whole = rl.train_sac(
        corners(), tmp_path / "whole", TINY_SAC, seed=3, checkpoint_every=60, progress=False, hook=whole_hook
    )
    assert any(not torch.equal(initial[k], v) for k, v in whole_hook.network.state_dict().items())  # it learned
    saved, save = [], sac_checkpoints.save

    def killed_after_the_second(out, identity, model, recorder, hook=None):
        save(out, identity, model, recorder, hook)
        saved.append(model.num_timesteps)
        if len(saved) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sac_checkpoints, "save", killed_after_the_second)
    with pytest.raises(KeyboardInterrupt):
        rl.train_sac(
            corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False, hook=tpil_hook()
        )
    assert saved == [60, 120]
    checkpoint = {p: p.read_bytes() for p in (tmp_path / "killed").glob("checkpoint*")}  # the record, the tensors
    record = json.loads((tmp_path / "killed" / sac_checkpoints.CHECKPOINT).read_text())
    tensors = torch.load(sac_checkpoints.tensor_path(tmp_path / "killed", record["sha256"]), weights_only=True)
    assert tensors["hook"]["network"].keys() == initial.keys()  # the discriminator is in the checkpoint
    monkeypatch.setattr(sac_checkpoints, "save", save)
    resumed_hook = tpil_hook()  # a fresh process's: the discriminator comes from the checkpoint
    resumed = rl.train_sac(
        corners(), tmp_path / "killed", TINY_SAC, seed=3, checkpoint_every=60, progress=False, hook=resumed_hook
    )
    assert resumed.model.num_timesteps == TINY_SAC.steps and resumed.model._n_updates == whole.model._n_updates
    mine, theirs = whole.model.policy.state_dict(), resumed.model.policy.state_dict()
    assert all(torch.equal(mine[k], v) for k, v in theirs.items())
    assert np.array_equal(whole.model.replay_buffer.observations, resumed.model.replay_buffer.observations)
    a, b = whole_hook.state_dict(), resumed_hook.state_dict()
    assert all(torch.equal(a["network"][k], v) for k, v in b["network"].items()) and a["rng"] == b["rng"]
    adam = [(s["exp_avg"], s["exp_avg_sq"]) for s in a["optimiser"]["state"].values()]
    adam_resumed = [(s["exp_avg"], s["exp_avg_sq"]) for s in b["optimiser"]["state"].values()]
    assert adam and all(torch.equal(x, y) for pair, other in zip(adam, adam_resumed) for x, y in zip(pair, other))
    for path, data in checkpoint.items():  # the unfinished one again
        path.write_bytes(data)
    with pytest.raises(CheckpointError, match="another run"):  # other discriminator settings: another run
        rl.train_sac(
            corners(),
            tmp_path / "killed",
            TINY_SAC,
            seed=3,
            progress=False,
            hook=tpil_hook(replace(TINY_ADV, updates=4)),
        )


def test_a_forged_discriminator_adam_state_of_another_shape_or_non_finite_is_refused(tmp_path, monkeypatch):
    """The discriminator's Adam state is checked against its parameters as SAC's is: a checkpoint forged to pass its
    hash whose ``exp_avg`` has another shape, or holds NaN, is refused in one line naming the checkpoint."""
    save = sac_checkpoints.save

    def killed(*args):
        save(*args)
        raise KeyboardInterrupt

    monkeypatch.setattr(sac_checkpoints, "save", killed)
    with pytest.raises(KeyboardInterrupt):  # after the first checkpoint, at step 60: the discriminator has stepped
        rl.train_sac(corners(), tmp_path, TINY_SAC, seed=3, checkpoint_every=60, progress=False, hook=sail_hook())
    monkeypatch.setattr(sac_checkpoints, "save", save)
    record = json.loads((tmp_path / sac_checkpoints.CHECKPOINT).read_text())
    tensors = torch.load(sac_checkpoints.tensor_path(tmp_path, record["sha256"]), weights_only=True)
    adam = tensors["hook"]["optimiser"]["state"][0]
    for moment, match in [
        (adam["exp_avg"][:1], "does not fit a parameter of shape"),
        (torch.full_like(adam["exp_avg"], torch.nan), "holds NaN or infinite values"),
    ]:
        edited = copy.deepcopy(tensors)
        edited["hook"]["optimiser"]["state"][0]["exp_avg"] = moment
        data = io.BytesIO()
        torch.save(edited, data)
        sha256 = hashlib.sha256(data.getvalue()).hexdigest()  # the record's hash forged to match
        sac_checkpoints.tensor_path(tmp_path, sha256).write_bytes(data.getvalue())
        (tmp_path / sac_checkpoints.CHECKPOINT).write_text(json.dumps(record | {"sha256": sha256}))
        with pytest.raises(
            CheckpointError, match=f"checkpoint.json does not fit this run .*optimiser's state {match}"
        ) as err:
            rl.train_sac(corners(), tmp_path, TINY_SAC, seed=3, checkpoint_every=60, progress=False, hook=sail_hook())
        assert "\n" not in str(err.value) and "delete it to start over" in str(err.value)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("reach2-dyn", episodes=2, target_episodes=1, root=root, progress=False)
    return root


def test_the_grid_scores_tpil_and_sail_without_an_alignment(root, tmp_path):
    config = curves.DailConfig(
        problems=("D-R2R",),
        methods=("tpil", "sail"),
        seeds=1,
        alignment_ns=(1,),
        adaptation_ks=(1,),
        rollouts=1,
        rl=replace(TINY_SAC, steps=60),
        adversarial=TINY_ADV,
    )
    out = tmp_path / "out"
    results = curves.run(config, out, root, progress=False)
    assert {"D-R2R tpil N=0 K=1 seed=0", "D-R2R sail N=0 K=1 seed=0"} <= set(results["scores"])
    assert not results["alignments"]  # neither needs GAMA's alignment
    assert results["settings"]["adversarial"]["update_every"] == TINY_ADV.update_every
    for run in ("D-R2R-tpil-n0-k1-seed0", "D-R2R-sail-n0-k1-seed0"):
        assert json.loads((out / "rl" / run / sac_checkpoints.CHECKPOINT).read_text())["finished"]
    table = report.write_tables(results, config, out)
    assert "| D-R2R | TPIL + SAC |" in table and "| D-R2R | SAIL + SAC |" in table
    assert "Alignment complexity" not in table  # no method of this grid is on that curve: no empty table, no figure
    assert [p.name for p in report.plot_curves(results, config, out)] == ["dail-adaptation.png"]
    with pytest.raises(UsageError, match="other settings"):  # another discriminator is another grid
        curves.run(replace(config, adversarial=replace(TINY_ADV, updates=4)), out, root, progress=False)
