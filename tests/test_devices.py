"""--device (gama.devices): resolved or refused in one line, the CPU path the same numbers as before, the device
recorded where a run trained, and (where a GPU is at hand) the CUDA path agreeing with the CPU's to rounding."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from gama.adapt import behavioral_cloning
from gama.cli import main
from gama.config import GamaConfig
from gama.datasets import load_task_set, make_task_set
from gama.devices import resolve_device
from gama.errors import UsageError
from gama.run import align

TINY = GamaConfig(
    model_steps=20, pretrain_steps=10, align_steps=20, inverse_steps=10, eval_every=10, eval_size=64, batch_size=32
)
CUDA = torch.cuda.is_available()


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    make_task_set("pen-pen", n_tasks=1, episodes=2, target_episodes=1, root=root, progress=False)
    return root


def test_a_device_is_resolved_or_refused_in_one_line():
    assert resolve_device(None) == torch.device("cuda" if CUDA else "cpu")  # the default: CUDA where torch sees one
    assert resolve_device("cpu") == resolve_device(torch.device("cpu")) == torch.device("cpu")
    for name, message in (("tpu", "choose cpu, cuda or cuda:N"), ("cuda:x", "choose"), ("", "choose")):
        with pytest.raises(UsageError, match=message):
            resolve_device(name)
    if not CUDA:
        with pytest.raises(UsageError, match="torch sees no CUDA device here"):
            resolve_device("cuda:0")


@pytest.mark.skipif(CUDA, reason="the refusal of an unusable --device needs a machine without CUDA")
@pytest.mark.parametrize("command", ["align", "evaluate", "table1", "dail"])
def test_every_training_command_refuses_an_unusable_device_in_one_line(command, root, tmp_path, capsys):
    argv = {
        "align": ["align", "pen-pen", "--root", str(root), "--out", str(tmp_path / "run")],
        "evaluate": ["evaluate", str(tmp_path / "run"), "--root", str(root)],
        "table1": ["table1", "--pairs", "pen-pen", "--root", str(root), "--out", str(tmp_path / "t1")],
        "dail": ["dail", "V-R2W", "--root", str(root), "--out", str(tmp_path / "dail")],
    }[command]
    if command == "evaluate":  # an alignment to evaluate, trained on the CPU
        align(load_task_set("pen-pen", root), seed=0, config=TINY, out=tmp_path / "run", progress=False, device="cpu")
    assert main([*argv, "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--device cuda: torch sees no CUDA device here" in err and "\n" not in err, err
    assert not (tmp_path / "t1").exists() and not (tmp_path / "dail").exists()  # refused before anything ran


def test_the_cpu_is_the_same_run_named_or_not_and_is_recorded(root, tmp_path):
    task_set = load_task_set("pen-pen", root)
    named = align(task_set, seed=1, config=TINY, out=tmp_path / "cpu", progress=False, device="cpu")
    default = align(task_set, seed=1, config=TINY, progress=False, device=None if not CUDA else "cpu")
    assert (
        named.info["device"] == "cpu"
        and json.loads((tmp_path / "cpu" / "alignment.json").read_text())["info"]["device"] == "cpu"
    )
    for key, value in named.modules.state_dict().items():
        assert torch.equal(value, default.modules.state_dict()[key]), key
    assert named.info["gama_loss"] == default.info["gama_loss"]


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_the_cuda_path_is_the_same_code_and_agrees_to_rounding(root):
    task_set = load_task_set("pen-pen", root)
    cpu = align(task_set, seed=1, config=dataclasses.replace(TINY, restarts=2), progress=False, device="cpu")
    gpu = align(task_set, seed=1, config=dataclasses.replace(TINY, restarts=2), progress=False, device="cuda")
    assert gpu.info["device"].startswith("cuda")
    states = task_set.alignment["swingup"][0][0].observations
    assert np.allclose(cpu.map_states(states), gpu.map_states(states), atol=1e-3)  # the alignment is back on the CPU
    obs, act = np.random.default_rng(0).normal(size=(2, 64, 3)).astype(np.float32)
    on_gpu = behavioral_cloning(obs, act[:, :1], steps=20, device="cuda")
    assert next(on_gpu.parameters()).device.type == "cpu"


def test_cloning_on_the_cpu_is_the_same_named_or_not():
    obs, act = np.random.default_rng(0).normal(size=(2, 64, 3)).astype(np.float32)
    named = behavioral_cloning(obs, act[:, :1], steps=30, hidden=(16,), device="cpu")
    default = behavioral_cloning(obs, act[:, :1], steps=30, hidden=(16,), device=None if not CUDA else "cpu")
    assert all(torch.equal(a, b) for a, b in zip(named.state_dict().values(), default.state_dict().values()))


def test_a_sac_run_records_its_device_and_reloads_under_another_name_for_it(tmp_path):
    from gama.dail import rl
    from gama.dail.problems import get_problem
    from gama.dail.proxy import MultiTaskEnv
    from gama.dail.sac_checkpoints import CHECKPOINT
    from gama.domains import get_domain

    def env() -> MultiTaskEnv:
        x = get_domain("reach2")
        return MultiTaskEnv({t: x.make(t) for t in get_problem("D-R2R").targets[:2]})

    settings = rl.SACSettings(steps=60, hidden=(8,), learning_starts=20, batch_size=8)
    trained = rl.train_sac(env(), tmp_path, settings, seed=3, progress=False, device="cpu")
    assert json.loads((tmp_path / CHECKPOINT).read_text())["device"] == "cpu"
    reloaded = rl.train_sac(env(), tmp_path, settings, seed=3, progress=False, device=torch.device("cpu"))
    observation = env().reset(seed=0)[0]
    assert np.array_equal(trained.act(observation), reloaded.act(observation))
