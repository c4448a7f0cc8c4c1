"""GAMA's models stage with every task updated in one step (GamaConfig.batched_models): the stacked networks against
the per-task ones, each policy's updates against the loop's, resume, and the run's schedule."""

import csv
import dataclasses

import pytest
import torch

from gama.batched import StackedMLP
from gama.config import GamaConfig
from gama.datasets import load_task_set, make_task_set
from gama.networks import mlp
from gama.run import align
from gama.stages import Run

torch.set_num_threads(1)

SMALL = dict(map_hidden=(32, 32), dynamics_hidden=(32, 32), discriminator_hidden=(32, 32), policy_hidden=(32, 32))
TINY = GamaConfig(
    **SMALL,
    batch_size=64,
    model_steps=40,
    pretrain_steps=21,
    align_steps=41,
    inverse_steps=20,
    eval_every=10,
    eval_size=128,
    checkpoint_every=30,
    log_every=10,
    batched_models=True,
)


@pytest.fixture(scope="module")
def task_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("pen-pen", n_tasks=3, episodes=3, target_episodes=1, root=root, progress=False)
    return load_task_set("pen-pen", root=root)


@pytest.mark.parametrize("squash", [False, True])
def test_stacked_mlp_gives_the_per_task_outputs_and_gradients(squash):
    torch.manual_seed(0)
    nets = [mlp(5, 2, (7, 6), squash=squash) for _ in range(3)]
    stacked = StackedMLP(nets)
    x = torch.randn(3, 11, 5)
    out = stacked(x)
    expected = torch.stack([net(x[n]) for n, net in enumerate(nets)])
    torch.testing.assert_close(out, expected)
    weights = torch.randn(3, 11, 2)
    (out * weights).sum().backward()
    sum((net(x[n]) * weights[n]).sum() for n, net in enumerate(nets)).backward()
    for j, linear in enumerate(m for m in nets[1] if isinstance(m, torch.nn.Linear)):
        torch.testing.assert_close(stacked.weights[j].grad[1], linear.weight.grad.T)
        torch.testing.assert_close(stacked.biases[j].grad[1, 0], linear.bias.grad)
    copies = [mlp(5, 2, (7, 6), squash=squash) for _ in range(3)]
    stacked.unstack_into(copies)
    torch.testing.assert_close(torch.stack([c(x[n]) for n, c in enumerate(copies)]), out)


def test_a_batched_models_step_updates_every_task_and_counts_as_n_steps(task_set, tmp_path):
    run = Run(task_set, 0, TINY)
    before = [p.detach().clone() for p in run.stacked.parameters()]
    stage, done, losses = run.train_step()
    assert (stage, done, run.step) == ("models", 3, 3) and set(losses) == {"policy", "dynamics"}
    moved = [(p - b).flatten(1).abs().sum(1) for p, b in zip(run.stacked.parameters(), before)]
    assert all(bool((m > 0).all()) for m in moved)  # every task's policy moved
    run.step = TINY.model_steps - 1  # a stage's last step does not pass its end
    assert run.train_step()[:2] == ("models", TINY.model_steps) and run.stage_at(run.step)[0] == "pretrain"
    align(task_set, seed=0, config=TINY, out=tmp_path, progress=False)
    with open(tmp_path / "log.csv", newline="") as fh:
        steps = [int(row["step"]) for row in csv.DictReader(fh)]
    assert steps == sorted(steps) and len(steps) == len(set(steps)) and steps[-1] == run.total_steps // 10 * 10


def test_an_interrupted_batched_run_resumes_to_the_uninterrupted_result(task_set, tmp_path):
    config = dataclasses.replace(TINY, demo_discriminator=True, discriminator_steps=2, grad_penalty=1.0)
    whole = align(task_set, seed=2, config=config, out=tmp_path / "whole", progress=False)
    for stop in (37, 50, 64, 100):  # inside the models, pretrain and align stages and mid-way through a batched step
        part = align(task_set, seed=2, config=config, out=tmp_path / "split", progress=False, max_steps=stop)
        assert not part.info["complete"]
    resumed = align(task_set, seed=2, config=config, out=tmp_path / "split", progress=False)
    a, b = whole.modules.state_dict(), resumed.modules.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    saved = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)["modules"]["policies"]
    plain = dataclasses.replace(config, batched_models=False)
    assert set(saved) == set(Run(task_set, 2, plain).policies.state_dict())


def test_batched_models_give_each_policy_the_loops_updates_then_run_the_loop(task_set):
    """With batched_models the models stage is stacked (each policy as many Adam steps as in the loop), and the
    later stages are the one-task loop on the policies it fitted."""
    config = dataclasses.replace(TINY, demo_discriminator=True, model_steps=42)
    runs = {
        "batched": Run(task_set, 0, config),
        "loop": Run(task_set, 0, dataclasses.replace(config, batched_models=False)),
    }
    for run in runs.values():
        while run.step < config.model_steps:
            run.train_step()
    adam = {name: [int(s["step"]) for s in run.optimizers["models"].state.values()] for name, run in runs.items()}
    assert set(adam["batched"]) == set(adam["loop"]) == {config.model_steps // len(task_set.tasks)}
    run = runs["batched"]
    assert run.stage_at(run.step)[0] == "pretrain"
    before = [d.state_dict()["0.weight"].clone() for d in run.discriminators]
    while run.stage_at(run.step)[0] != "align" or run.stage_at(run.step)[1] < len(task_set.tasks):
        assert run.train_step()[2] and run.step  # one task a step: the loop
    x = torch.randn(5, run.policies[0].net[0].in_features)
    for i, policy in enumerate(run.policies):  # the loop's policies are the stacked ones fitted
        torch.testing.assert_close(policy.net(x), run.stacked(x.expand(len(run.policies), -1, -1))[i])
    assert all(not torch.equal(b, d.state_dict()["0.weight"]) for b, d in zip(before, run.discriminators))
