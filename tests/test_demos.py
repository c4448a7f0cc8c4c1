"""Demonstration task sets: round trip through Minari, the unpaired/unaligned properties, determinism,
and the errors for missing, damaged or mismatched datasets.

The tests use a private pair of gymnasium's Pendulum-v1 (self: standard masses, expert: a heavier
pole) with an energy-pumping expert defined here, so they do not depend on the project's own
environments and stay pendulum-sized.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil

import gymnasium as gym
import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gama import dataset_manifest, datasets, demos
from gama.dataset_manifest import DatasetError
from gama.datasets import load_task_set, make_task_set
from gama.demos import Episode, TaskSet, Variation, transitions
from gama.domains import Domain, Pair, register_domain, register_pair


class EnergyPendulumExpert:
    """Swing-up by energy pumping, then PD balance (gymnasium's pendulum: theta = 0 upright)."""

    def __init__(self, g: float = 10.0) -> None:
        self.w2 = 1.5 * g

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        cos, sin, vel = obs
        theta = np.arctan2(sin, cos)
        if cos > 0.85:
            return np.clip([-(20.0 * theta + 4.0 * vel)], -2.0, 2.0)
        energy = 0.5 * vel**2 + self.w2 * (cos - 1.0)
        return np.clip([-3.0 * energy * np.sign(vel) / self.w2 if vel != 0 else 1.0], -2.0, 2.0)


def _domain(name: str, g_shift: float) -> Domain:
    gravity = {"g9": 9.0 + g_shift, "g10": 10.0 + g_shift, "g11": 11.0 + g_shift}
    return Domain(
        name=name,
        env_id="Pendulum-v1",
        agent_dims=(0, 1, 2),
        goal_dims=(),
        alignment_tasks={"g9": {"g": gravity["g9"]}, "g10": {"g": gravity["g10"]}},
        target_tasks={"g11": {"g": gravity["g11"]}},
        expert=lambda task: EnergyPendulumExpert(g=gravity[task]),
        description="test pendulum",
    )


PAIR, OTHER_PAIR = "test-pen-heavy-pair", "test-pen-other-pair"


@pytest.fixture(scope="module", autouse=True)
def _test_pendulums(registry):
    register_domain(_domain("test-pen", 0.0))
    register_domain(_domain("test-pen-heavy", 0.5))  # the expert's pendulum has a stronger gravity
    register_pair(Pair(PAIR, "test-pen", "test-pen-heavy", description="test pair"))
    register_pair(Pair(OTHER_PAIR, "test-pen", "test-pen-heavy"))


EPISODES = 6
_SHORT_ENV = gym.make("Pendulum-v1", max_episode_steps=40)


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> tuple[TaskSet, object]:
    root = tmp_path_factory.mktemp("datasets")
    return make_task_set(PAIR, episodes=EPISODES, target_episodes=2, seed=3, root=root, progress=False), root


@pytest.fixture
def copy_root(made, tmp_path):
    """A private copy of the made task set, for tests that damage it."""
    _, root = made
    shutil.copytree(root, tmp_path / "root")
    return tmp_path / "root"


def _episodes(task_set: TaskSet) -> list[Episode]:
    return [e for sides in (*task_set.alignment.values(), *task_set.target.values()) for eps in sides for e in eps]


def test_round_trip(made):
    task_set, root = made
    loaded = load_task_set(PAIR, root=root)
    assert loaded.tasks == ["g9", "g10"] and list(loaded.target) == ["g11"]
    assert loaded.metadata["self_domain"] == "test-pen" and loaded.metadata["seed"] == 3
    assert _episodes(loaded) == _episodes(task_set)
    assert [e.info for e in _episodes(loaded)] == [e.info for e in _episodes(task_set)]
    for task in loaded.tasks:
        assert [len(eps) for eps in loaded.alignment[task]] == [EPISODES, EPISODES]
    assert [len(eps) for eps in loaded.target["g11"]] == [2, 2]
    # the directory path loads the same set; the datasets are plain Minari datasets with our metadata
    assert _episodes(load_task_set(str(datasets.task_set_dir(PAIR, root)))) == _episodes(task_set)
    from minari.dataset.minari_dataset import MinariDataset

    ds_id = dataset_manifest.dataset_id(PAIR, "g9", "expert")
    data = MinariDataset(root / ds_id / "data")
    meta = data.storage.metadata["dail"]
    assert (meta["domain"], meta["task"], meta["side"], meta["seed"]) == ("test-pen-heavy", "g9", "expert", 3)
    assert meta["expert"].endswith("EnergyPendulumExpert") and meta["format_version"] == dataset_manifest.FORMAT_VERSION
    assert data.total_episodes == EPISODES and data.spec.env_spec.kwargs == {"g": 9.5}


def test_transitions_stack_true_environment_steps(made):
    """Every stored (s, a, s') is one step of the real dynamics (no frame skipping)."""
    task_set, _ = made
    obs, act, next_obs = transitions(task_set.alignment["g10"][1])
    assert obs.shape == next_obs.shape == (sum(len(e) for e in task_set.alignment["g10"][1]), 3)
    assert act.shape == (len(obs), 1) and obs.dtype == act.dtype == np.float32
    env = gym.make("Pendulum-v1", g=10.5).unwrapped
    env.reset(seed=0)
    picks = np.random.default_rng(0).choice(len(obs), 200, replace=False)
    for i in picks:
        env.state = np.array([np.arctan2(obs[i, 1], obs[i, 0]), obs[i, 2]], dtype=np.float64)
        stepped, *_ = env.step(act[i])
        np.testing.assert_allclose(stepped, next_obs[i], atol=2e-5)
    with pytest.raises(ValueError, match="at least one episode"):
        transitions([])


def test_unpaired_unaligned_properties(made):
    task_set, _ = made
    alignment = [e for sides in task_set.alignment.values() for eps in sides for e in eps]
    # diverse starts, and the two sides do not start from the same states
    starts = np.stack([e.observations[0] for e in alignment])
    assert np.ptp(np.arctan2(starts[:, 1], starts[:, 0])) > 2.0
    self_starts = np.stack([e.observations[0] for e in task_set.alignment["g9"][0]])
    expert_starts = np.stack([e.observations[0] for e in task_set.alignment["g9"][1]])
    assert np.abs(self_starts - expert_starts).max() > 0.1
    assert len({e.info["warmup"] for e in alignment}) > 1
    # lengths in [H/2, H]: they differ, by at most 2x
    lengths = np.array([len(e) for e in alignment])
    assert lengths.min() >= 100 and lengths.max() <= 200 and lengths.max() / lengths.min() > 1.2
    # execution rates vary: effort gains in [0.5, 1] and decision periods; actions are held for the period
    efforts = np.array([e.info["effort"] for e in alignment])
    assert efforts.min() >= 0.5 and efforts.max() <= 1.0 and np.ptp(efforts) > 0.25
    assert {e.info["hold"] for e in alignment} == {1, 2}
    for e in alignment:
        k = e.info["hold"]
        blocks = e.actions[: len(e) // k * k].reshape(-1, k, 1)
        assert (blocks == blocks[:, :1]).all()
        if k == 1:
            assert len(np.unique(e.actions)) > len(e) // 2
    # the noisy experts still solve the task: most episodes end near upright
    upright = np.mean([e.observations[-1][0] > 0.9 for e in alignment])
    assert upright > 0.7
    # target demonstrations: plain noisy rollouts of the full horizon
    target = [e for eps in task_set.target["g11"] for e in eps]
    assert all(len(e) == 200 and (e.info["hold"], e.info["effort"], e.info["warmup"]) == (1, 1.0, 0) for e in target)


def test_rollout_respects_its_variation():
    """Property: for any Variation, an episode's length, effort, period, warm-up and actions stay within it.

    The cases that make the property interesting are counted, and must all occur (not vacuous)."""
    horizon, cases = 20, dict.fromkeys(("hold>1", "warmup>0", "shorter than H", "clipped"), 0)

    @settings(max_examples=40)
    @given(
        noise=st.floats(0.0, 3.0),
        effort=st.tuples(st.floats(0.1, 1.0), st.floats(0.0, 1.0)).map(lambda t: (t[0], t[0] + t[1])),
        holds=st.lists(st.integers(1, 4), min_size=1, max_size=3).map(tuple),
        min_length=st.floats(0.05, 1.0),
        warmup=st.floats(0.0, 0.9),
        seed=st.integers(0, 2**32 - 1),
    )
    def check(noise, effort, holds, min_length, warmup, seed):
        var = Variation(noise_std=noise, effort=effort, holds=holds, min_length=min_length, warmup=warmup)
        e = demos.demonstrate(_SHORT_ENV, EnergyPendulumExpert(), np.random.default_rng(seed), horizon, var)
        assert np.ceil(min_length * horizon) <= len(e) == e.info["horizon"] <= horizon  # the pendulum never ends
        assert effort[0] <= e.info["effort"] <= effort[1] and e.info["hold"] in holds
        assert 0 <= e.info["warmup"] <= int(warmup * horizon)
        assert np.all(np.abs(e.actions) <= 2.0)
        k = e.info["hold"]
        blocks = e.actions[: len(e) // k * k].reshape(-1, k, 1)
        assert (blocks == blocks[:, :1]).all()
        cases["hold>1"] += k > 1 and len(e) >= 2 * k
        cases["warmup>0"] += e.info["warmup"] > 0
        cases["shorter than H"] += len(e) < horizon
        cases["clipped"] += bool(np.any(np.abs(e.actions) == 2.0))

    check()
    assert min(cases.values()) >= 3, cases


def test_execution_rate_changes_the_time_to_solve():
    """A weaker effort or a longer decision period makes the swing-up slower (the rate knobs are not cosmetic)."""
    env = gym.make("Pendulum-v1", max_episode_steps=400)

    def mean_time_to_upright(effort: float, hold: int) -> float:
        var = Variation(effort=(effort, effort), holds=(hold,), min_length=1.0, warmup=0.0)
        times = []
        for seed in range(10):
            e = demos.demonstrate(env, EnergyPendulumExpert(), np.random.default_rng(seed), 200, var)
            upright = np.flatnonzero(e.observations[:, 0] > 0.95)
            times.append(upright[0] if len(upright) else 200)
        return float(np.mean(times))

    fast = mean_time_to_upright(1.0, 1)
    assert mean_time_to_upright(0.5, 1) > 1.2 * fast
    assert mean_time_to_upright(1.0, 3) > fast


def test_deterministic_under_seed(made, tmp_path):
    task_set, _ = made
    again = make_task_set(PAIR, episodes=EPISODES, target_episodes=2, seed=3, root=tmp_path / "a", progress=False)
    assert _episodes(again) == _episodes(task_set)
    fewer = make_task_set(PAIR, n_tasks=1, episodes=2, target_episodes=0, seed=3, root=tmp_path / "b", progress=False)
    assert fewer.tasks == ["g9"] and fewer.target == {}
    assert fewer.alignment["g9"][0] == task_set.alignment["g9"][0][:2]  # episode i depends on i, not on the count
    other = make_task_set(PAIR, n_tasks=1, episodes=2, target_episodes=0, seed=4, root=tmp_path / "c", progress=False)
    assert other.alignment["g9"][0][0] != task_set.alignment["g9"][0][0]


def test_missing_task_set(tmp_path):
    with pytest.raises(DatasetError) as err:
        load_task_set(PAIR, root=tmp_path)
    assert err.value.path == tmp_path / "dail" / PAIR
    assert str(err.value) == (
        f"{tmp_path / 'dail' / PAIR}: no task set for pair {PAIR!r} under {tmp_path}. "
        f"Make one with `gama data make {PAIR} --root {tmp_path}`"
    )


def _rehash(root, ds_id: str) -> None:
    """Record a dataset's files as they are now in the manifest (sizes and SHA-256), as someone who edits a set on
    purpose would, so that the checks after the checksum are what refuses the edit."""
    directory = datasets.task_set_dir(PAIR, root)
    manifest = _manifest(directory)
    data = directory / ds_id.rsplit("/", 1)[1] / "data"
    for prefix, path in (("", data / "main_data.hdf5"), ("metadata_", data / "metadata.json")):
        manifest["datasets"][ds_id][f"{prefix}bytes"] = path.stat().st_size
        manifest["datasets"][ds_id][f"{prefix}sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    _write_manifest(directory, manifest)


def test_truncated_file(copy_root):
    ds_id = dataset_manifest.dataset_id(PAIR, "g10", "self")
    h5 = copy_root / ds_id / "data" / "main_data.hdf5"
    size = h5.stat().st_size
    h5.write_bytes(h5.read_bytes()[: size // 2])
    with pytest.raises(DatasetError, match=rf"is {size // 2} bytes, the manifest says {size} \(cut short") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == h5 and "--force" in str(err.value)
    _rehash(copy_root, ds_id)  # the checksum passes: h5py is what fails
    with pytest.raises(DatasetError, match=f"dataset {ds_id} is unreadable"):
        load_task_set(PAIR, root=copy_root)


def test_episode_removed(copy_root):
    ds_id = dataset_manifest.dataset_id(PAIR, "g9", "expert")
    data = copy_root / ds_id / "data"
    with h5py.File(data / "main_data.hdf5", "a") as f:
        del f[f"episode_{EPISODES - 1}"]
    meta = json.loads((data / "metadata.json").read_text())  # a consistent Minari edit: counts updated too
    meta["total_episodes"] -= 1
    (data / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="after it was made") as err:  # its size or its checksum
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == data / "main_data.hdf5"
    _rehash(copy_root, ds_id)
    with pytest.raises(DatasetError, match=rf"total_episodes={EPISODES - 1}, the manifest says {EPISODES}") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == data / "metadata.json"


def test_episode_shortened(copy_root):
    ds_id = dataset_manifest.dataset_id(PAIR, "g9", "self")
    with h5py.File(copy_root / ds_id / "data" / "main_data.hdf5", "a") as f:
        for key in ("observations", "actions", "rewards", "terminations", "truncations"):
            shorter = f[f"episode_0/{key}"][:-1]
            del f[f"episode_0/{key}"]
            f[f"episode_0/{key}"] = shorter
    _rehash(copy_root, ds_id)
    steps = dataset_manifest.read_manifest(datasets.task_set_dir(PAIR, copy_root), PAIR)["datasets"][ds_id]["steps"]
    with pytest.raises(DatasetError, match=f"holds {EPISODES} episodes / {steps - 1} steps, the manifest says"):
        load_task_set(PAIR, root=copy_root)


def test_dataset_deleted(copy_root):
    shutil.rmtree(copy_root / dataset_manifest.dataset_id(PAIR, "g11", "expert"))
    with pytest.raises(DatasetError, match="listed in the manifest is missing"):
        load_task_set(PAIR, root=copy_root)


def test_modified_file(copy_root):
    h5 = copy_root / dataset_manifest.dataset_id(PAIR, "g9", "self") / "data" / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        f["episode_0/rewards"][0] += 1.0
    with pytest.raises(DatasetError, match="modified after it was made"):
        load_task_set(PAIR, root=copy_root)


def _set(field: str, value: float):
    """An edit of episode 1 of a dataset: one entry of ``field`` set to ``value``."""

    def edit(episode) -> None:
        episode[field][3] = value

    return edit


def _wider_observations(episode) -> None:
    wider = np.hstack([episode["observations"][:], episode["observations"][:, :1]])
    del episode["observations"]
    episode["observations"] = wider


@pytest.mark.parametrize(
    ("task", "side", "field", "edit", "message"),
    [
        ("g9", "self", "observations", _set("observations", np.nan), "hold NaN"),
        ("g10", "expert", "actions", _set("actions", np.inf), "hold an infinite value"),
        ("g11", "self", "rewards", _set("rewards", -np.inf), "hold an infinite value"),
        (
            "g9",
            "expert",
            "observations",
            _set("observations", 3e38),
            r"hold 3e\+38, beyond the demonstrations' bound of 1e\+",
        ),
        ("g11", "expert", "actions", _set("actions", -2e6), r"hold 2e\+06, beyond the demonstrations' bound"),
        ("g10", "self", "observations", _wider_observations, r"are float32 of shape \(\d+, 4\), not numbers of shape"),
    ],
    ids=["NaN", "inf", "-inf in a target demonstration", "3e38", "-2e6", "an observation too wide"],
)
def test_non_finite_huge_or_misshapen_values_are_refused(copy_root, capsys, task, side, field, edit, message):
    """A value check runs on what was loaded after the checksum matched: the manifest is rewritten to match, as
    someone who edits the data on purpose would."""
    from gama import cli

    ds_id = dataset_manifest.dataset_id(PAIR, task, side)
    h5 = copy_root / ds_id / "data" / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        edit(f["episode_1"])
    _rehash(copy_root, ds_id)
    with pytest.raises(DatasetError, match=f"dataset {ds_id} episode 1: {field} {message}") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == h5 and "Rebuild it with" in str(err.value)
    assert cli.main(["data", "info", PAIR, "--root", str(copy_root)]) == 2
    out, stderr = capsys.readouterr()
    assert out == "" and stderr.count("\n") == 1 and f"episode 1: {field}" in stderr


def test_an_empty_episode_is_refused(copy_root):
    h5 = copy_root / _G9_SELF / "data" / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        for key in ("observations", "actions", "rewards", "terminations", "truncations"):
            empty = f[f"episode_1/{key}"][: 1 if key == "observations" else 0]
            del f[f"episode_1/{key}"]
            f[f"episode_1/{key}"] = empty
        steps = sum(len(f[f"episode_{i}/rewards"]) for i in range(EPISODES))
    _rehash(copy_root, _G9_SELF)
    directory = datasets.task_set_dir(PAIR, copy_root)
    manifest = _manifest(directory)
    manifest["datasets"][_G9_SELF]["steps"] = steps
    _write_manifest(directory, manifest)
    with pytest.raises(DatasetError, match=f"dataset {_G9_SELF} episode 1 has no steps"):
        load_task_set(PAIR, root=copy_root)


def test_a_file_is_checked_before_it_is_read(copy_root, monkeypatch):
    """A small HDF5 file declaring a (2**29 + 1, 3) array it never wrote (6 GB once read) is refused from its size
    and checksum, and, with the manifest rewritten to match, from its arrays' headers: nothing reads its content."""
    ds_id = dataset_manifest.dataset_id(PAIR, "g9", "self")
    h5 = copy_root / ds_id / "data" / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        del f["episode_0/observations"]
        f["episode_0"].create_dataset("observations", shape=(2**29 + 1, 3), dtype=np.float32, chunks=True)
    assert h5.stat().st_size < 1_000_000
    reads = []
    monkeypatch.setattr(h5py.Dataset, "__getitem__", lambda self, key: reads.append(self.name))
    with pytest.raises(DatasetError, match=f"dataset {ds_id} was modified after it was made"):
        load_task_set(PAIR, root=copy_root)
    assert reads == []
    _rehash(copy_root, ds_id)
    with pytest.raises(DatasetError, match=r"arrays declare \d+ bytes, more than the file's \d+ \(space") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == h5 and reads == []


def _soft_link(f, tmp_path) -> None:
    del f["episode_0/observations"]
    f["episode_0/observations"] = h5py.SoftLink("/episode_1/observations")


def _external_link(f, tmp_path) -> None:
    with h5py.File(tmp_path / "other.hdf5", "w") as other:
        f.copy(f["episode_1"], other, "/episode")
    del f["episode_1"]
    f["episode_1"] = h5py.ExternalLink(str(tmp_path / "other.hdf5"), "/episode")


def _external_storage(f, tmp_path) -> None:
    observations, raw = f["episode_0/observations"][:], tmp_path / "raw"
    raw.write_bytes(observations.tobytes())
    del f["episode_0/observations"]
    external = [(str(raw), 0, observations.nbytes)]
    f["episode_0"].create_dataset("observations", observations.shape, observations.dtype, external=external)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_soft_link, "/episode_0/observations is not one of an episode's arrays"),
        (_external_link, "/episode_1 is not an episode group"),
        (_external_storage, "/episode_0/observations is not an array stored in the file"),
    ],
    ids=["soft link", "external link", "external storage"],
)
def test_an_hdf5_file_reading_elsewhere_is_refused(copy_root, tmp_path, edit, message):
    """Links and data kept outside the file would read what no checksum covers, or one array for many."""
    h5 = copy_root / _G9_SELF / "data" / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        edit(f, tmp_path)
    _rehash(copy_root, _G9_SELF)
    with pytest.raises(DatasetError, match=f"dataset {_G9_SELF} is not laid out as make writes it: {message}") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == h5


def _hostile_spec(env_spec: str) -> str:
    """``env_spec`` naming ``os.system`` as the environment's entry point: building it runs a command."""
    return json.dumps({**json.loads(env_spec), "entry_point": "os:system", "kwargs": {"command": "true"}})


@pytest.mark.parametrize(
    "edit",
    [
        lambda m: m["dail"]["episodes"][0].update(effort=0.01),  # shown by `gama data info`
        lambda m: m["dail"]["episodes"][1].update(hold=7),
        lambda m: m.update(observation_space=m["observation_space"].replace('"float32"', '"float64"')),
        lambda m: m.update(observation_space=m["observation_space"].replace("-8.0", "-800.0")),
        lambda m: m.update(total_steps=m["total_steps"] + 1),
        lambda m: m.update(env_spec=_hostile_spec(m["env_spec"])),
    ],
    ids=["effort", "hold", "space dtype", "space bounds", "total_steps", "entry_point"],
)
def test_an_edited_metadata_json_is_refused(copy_root, edit):
    path = copy_root / _G9_SELF / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match=rf"the metadata of dataset {_G9_SELF} (was modified|is \d+ bytes)") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == path and "Rebuild it with `gama data make" in str(err.value)


@pytest.mark.parametrize("deep", [False, True], ids=["edited", "nested past the parser's recursion limit"])
def test_gama_data_info_on_one_dataset_checks_its_metadata_before_parsing_it(copy_root, capsys, deep):
    """`gama data info DATASET_DIR` finds the dataset by its directory's name, so its metadata.json is parsed only by
    the loader, after its size and SHA-256 matched the manifest: an edit, or JSON whose parsing would raise a
    RecursionError, is one line and exit 2."""
    from gama import cli

    path = copy_root / _G9_SELF / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    meta["dail"]["episodes"][0]["effort"] = 0.01
    path.write_text("[" * 100_000 if deep else json.dumps(meta))
    assert cli.main(["data", "info", str(path.parent.parent)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err, err
    assert re.search(rf"{path}: the metadata of dataset {_G9_SELF} (was modified|is \d+ bytes)", err), err


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.pop("observation_space"), "records no observation_space"),
        (lambda m: m.update(data_format="arrow"), "data_format='arrow', the manifest says 'hdf5'"),
    ],
    ids=["no observation_space", "arrow"],
)
def test_metadata_matching_a_rewritten_manifest_is_still_checked(copy_root, monkeypatch, edit, message):
    """Without its spaces Minari would build the environment that ``env_spec`` names (any importable callable), and
    another ``data_format`` would read files no checksum covers."""
    calls = []
    monkeypatch.setattr(os, "system", lambda command: calls.append(command))
    path = copy_root / _G9_SELF / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    edit(meta)
    meta["env_spec"] = _hostile_spec(meta["env_spec"])
    path.write_text(json.dumps(meta))
    _rehash(copy_root, _G9_SELF)
    with pytest.raises(DatasetError, match=message) as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == path and calls == []


def test_mismatched_pair_and_metadata(copy_root):
    shutil.copytree(copy_root / "dail" / PAIR, copy_root / "dail" / OTHER_PAIR)
    with pytest.raises(DatasetError, match=f"holds the task set of pair '{PAIR}', not '{OTHER_PAIR}'"):
        load_task_set(OTHER_PAIR, root=copy_root)
    meta_path = copy_root / dataset_manifest.dataset_id(PAIR, "g10", "expert") / "data" / "metadata.json"
    meta = json.loads(meta_path.read_text())
    meta["dail"]["domain"] = "test-pen"
    meta_path.write_text(json.dumps(meta))
    _rehash(copy_root, dataset_manifest.dataset_id(PAIR, "g10", "expert"))
    with pytest.raises(DatasetError, match="metadata says domain='test-pen', the manifest says 'test-pen-heavy'") as e:
        load_task_set(PAIR, root=copy_root)
    assert e.value.path == meta_path
    manifest_path = copy_root / "dail" / PAIR / dataset_manifest.MANIFEST
    manifest = json.loads(manifest_path.read_text())
    manifest["format_version"] = dataset_manifest.FORMAT_VERSION + 1
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="generator version"):
        load_task_set(PAIR, root=copy_root)
    manifest.update(format_version=dataset_manifest.FORMAT_VERSION, expert_domain="test-pen")
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="do not match the registered pair"):
        load_task_set(PAIR, root=copy_root)


def test_environment_changed_since_make(copy_root, monkeypatch):
    import dataclasses

    from gama import domains as registry

    wider = dataclasses.replace(registry.get_domain("test-pen-heavy"), env_id="Pendulum-with-4-obs-v0")
    gym.register("Pendulum-with-4-obs-v0", entry_point=lambda **kw: _FourObs(gym.make("Pendulum-v1", **kw)))
    monkeypatch.setitem(registry._DOMAINS, "test-pen-heavy", wider)
    with pytest.raises(DatasetError, match=r"shapes \(\(3,\), \(1,\)\).* now has \(\(4,\), \(1,\)\)"):
        load_task_set(PAIR, root=copy_root)


class _FourObs(gym.ObservationWrapper):
    def __init__(self, env):
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)

    def observation(self, obs):
        return np.append(obs, 0.0).astype(np.float32)


def test_interrupted_make_leaves_nothing(made, copy_root, monkeypatch):
    before = _episodes(load_task_set(PAIR, root=copy_root))
    calls = {"n": 0}
    original = demos.demonstrate

    def interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 8:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(datasets, "demonstrate", interrupted)  # where make_task_set finds it
    with pytest.raises(KeyboardInterrupt):
        make_task_set(PAIR, episodes=3, seed=9, root=copy_root, progress=False, overwrite=True)
    assert calls["n"] == 8
    assert sorted(p.name for p in (copy_root / "dail").iterdir()) == sorted([PAIR, dataset_manifest.MANIFEST])
    assert _episodes(load_task_set(PAIR, root=copy_root)) == before  # the old set is untouched
    fresh = copy_root / "fresh"
    calls["n"] = 0
    with pytest.raises(KeyboardInterrupt):
        make_task_set(PAIR, episodes=3, root=fresh, progress=False)
    assert [p.name for p in (fresh / "dail").iterdir()] == [dataset_manifest.MANIFEST]
    with pytest.raises(FileExistsError, match="--force"):
        make_task_set(PAIR, episodes=1, root=copy_root, progress=False)


def test_killed_make_leftovers_are_ignored_then_removed(copy_root):
    """A make killed with SIGKILL leaves a hidden work directory: never read, removed by the next make."""
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    leftover = copy_root / "dail" / f".{PAIR}.partial-{dead.pid}"
    shutil.copytree(copy_root / "dail" / PAIR, leftover)
    assert [p.name for p in datasets.local_task_sets(copy_root)] == [PAIR]
    make_task_set(PAIR, n_tasks=1, episodes=1, target_episodes=0, root=copy_root, progress=False, overwrite=True)
    assert not leftover.exists()


def test_directory_without_manifest(tmp_path):
    (tmp_path / "half").mkdir()
    with pytest.raises(
        DatasetError, match="not a complete task set.*Rebuild it with `gama data make half --force`"
    ) as err:
        load_task_set(str(tmp_path / "half"))
    assert err.value.path == tmp_path / "half" / dataset_manifest.MANIFEST
    (tmp_path / "dail" / PAIR).mkdir(parents=True)  # under a root: the command names it
    with pytest.raises(DatasetError, match=f"gama data make {PAIR} --force --root {tmp_path}`"):
        load_task_set(PAIR, root=tmp_path)


def _manifest(root) -> dict:
    return json.loads((root / dataset_manifest.MANIFEST).read_text())


def _write_manifest(root, manifest) -> None:
    (root / dataset_manifest.MANIFEST).write_text(json.dumps(manifest))


_G9_SELF = dataset_manifest.dataset_id(PAIR, "g9", "self")


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda m: m.pop("alignment_tasks"), "has no field 'alignment_tasks' \\(a non-empty list of distinct task"),
        (lambda m: m.update(alignment_tasks=[]), "field 'alignment_tasks' is \\[\\], not a non-empty list"),
        (
            lambda m: m.update(alignment_tasks=["g9", "g9"]),
            '\'alignment_tasks\' is \\["g9", "g9"\\], not a non-empty list of distinct',
        ),
        (lambda m: m.update(datasets=list(m["datasets"])), "field 'datasets' is \\[.*\\.\\.\\., not an object"),
        (lambda m: m["datasets"].update({_G9_SELF: None}), f"entry for '{_G9_SELF}' is null, not an object"),
        (lambda m: m["datasets"][_G9_SELF].pop("sha256"), f"no field datasets\\['{_G9_SELF}'\\].'sha256'"),
        (
            lambda m: m["datasets"][_G9_SELF].update(steps="12"),
            f"datasets\\['{_G9_SELF}'\\].'steps' is \"12\", not a count",
        ),
        (lambda m: m["datasets"][_G9_SELF].update(episodes=True), "'episodes' is true, not a count"),
        (lambda m: m.update(target_tasks=["g9"]), "lists task 'g9' in target_tasks, but .* is in the alignment split"),
        (lambda m: m.update(seed=None), "field 'seed' is null, not an integer"),
        (
            lambda m: m.update(format_version=str(dataset_manifest.FORMAT_VERSION)),
            f"made by generator version {dataset_manifest.FORMAT_VERSION}, "
            f"this code reads version {dataset_manifest.FORMAT_VERSION}",
        ),
        (lambda m: m.update(format_version=0), f"version 0, this code reads version {dataset_manifest.FORMAT_VERSION}"),
        (
            lambda m: m.update(format_version=True),
            f"version True, this code reads version {dataset_manifest.FORMAT_VERSION}",
        ),
        (
            lambda m: m.update(format_version=1.0),
            f"version 1.0, this code reads version {dataset_manifest.FORMAT_VERSION}",
        ),
        (lambda m: m.update(format_version="1\n" * 50), 'version "1\\\\n1\\\\n.*\\.\\.\\., this code reads'),
        (lambda m: m["datasets"][_G9_SELF].pop("bytes"), f"no field datasets\\['{_G9_SELF}'\\].'bytes'"),
        (lambda m: m["datasets"][_G9_SELF].pop("metadata_sha256"), f"no field datasets\\['{_G9_SELF}'\\].'metadata_"),
    ],
)
def test_a_manifest_of_the_wrong_structure_names_the_field(copy_root, damage, message):
    directory = datasets.task_set_dir(PAIR, copy_root)
    manifest = _manifest(directory)
    damage(manifest)
    _write_manifest(directory, manifest)
    with pytest.raises(DatasetError, match=message) as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == directory / dataset_manifest.MANIFEST and "Rebuild it with" in str(err.value)


@pytest.mark.parametrize(
    "where",
    [
        dataset_manifest.MANIFEST,
        f"{_G9_SELF.rsplit('/', 1)[1]}/data/main_data.hdf5",
        f"{_G9_SELF.rsplit('/', 1)[1]}/data/metadata.json",
    ],
)
@pytest.mark.timeout(60)
def test_a_fifo_or_directory_in_place_of_a_file_is_refused_without_opening_it(copy_root, where):
    path = datasets.task_set_dir(PAIR, copy_root) / where
    path.unlink()
    os.mkfifo(path)  # opening it to read would wait for a writer forever
    with pytest.raises(DatasetError, match="is not a regular file") as err:
        load_task_set(PAIR, root=copy_root)
    assert err.value.path == path
    path.unlink()
    path.mkdir()
    with pytest.raises(DatasetError, match="is not a regular file"):
        load_task_set(PAIR, root=copy_root)


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="n_tasks must be in 1..2"):
        make_task_set(PAIR, n_tasks=3, root=tmp_path, progress=False)
    with pytest.raises(KeyError, match="unknown pair"):
        make_task_set("no-such-pair", root=tmp_path, progress=False)
    with pytest.raises(ValueError, match="holds"):
        Variation(holds=(0,))
    with pytest.raises(ValueError, match="effort"):
        Variation(effort=(0.0, 1.0))
    with pytest.raises(ValueError, match="min_length"):
        Variation(min_length=0.0)
    with pytest.raises(ValueError, match="observations"):
        Episode(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros(3))
    assert not (tmp_path / "dail" / PAIR).exists()


def _with_tasks(name: str, tasks: list[str]) -> Domain:
    return dataclasses.replace(_domain(name, 0.0), alignment_tasks={t: {"g": 10.0} for t in tasks}, target_tasks={})


@pytest.mark.parametrize(
    "tasks",
    [["swingup+0.3", "swingup_0.3"], ["g9", "G9"], ["gé", "gè"], ["g9", ""]],
)
def test_task_names_sharing_a_dataset_id_are_refused_at_make_time(tmp_path, monkeypatch, tasks):
    """Slugs are not injective (``+``, ``.``, ``_`` all become ``_``; case folds on macOS/Windows file systems)."""
    from gama import domains

    monkeypatch.setattr(domains, "_DOMAINS", dict(domains._DOMAINS))
    monkeypatch.setattr(domains, "_PAIRS", dict(domains._PAIRS))
    register_domain(_with_tasks("test-collide", tasks))
    register_pair(Pair("test-collide-pair", "test-collide", "test-collide"))
    with pytest.raises(ValueError, match="collide once made file-safe"):
        make_task_set("test-collide-pair", episodes=1, root=tmp_path, progress=False)
    assert not (tmp_path / "dail" / "test-collide-pair").exists()


@pytest.mark.parametrize("names", [("test+pen", "test_pen"), ("test-Pen", "test-pen"), ("", "test-pen-ok")])
def test_pairs_sharing_a_task_set_directory_are_refused_at_make_time(tmp_path, monkeypatch, names):
    from gama import domains

    monkeypatch.setattr(domains, "_PAIRS", dict(domains._PAIRS))
    for name in names:
        register_pair(Pair(name, "test-pen", "test-pen-heavy"))
    with pytest.raises(ValueError, match="would share its task-set directory"):
        make_task_set(names[0], episodes=1, root=tmp_path, progress=False)
    assert not (tmp_path / "dail").exists() or not any((tmp_path / "dail").iterdir())


def test_slugs_are_ascii_and_keep_the_registered_ids():
    """Only ``[-_A-Za-z0-9]`` survives (``\\w`` would keep letters a file system may normalise or fold)."""
    assert dataset_manifest.dataset_id("pen-pen", "swingup+0.3", "self") == "dail/pen-pen/swingup_0_3-self-v1"
    assert (
        dataset_manifest.dataset_id("reach2-reach3", "wall-0.15-e", "expert")
        == "dail/reach2-reach3/wall-0_15-e-expert-v1"
    )
    assert dataset_manifest.dataset_id("p", "gé\u0301٣", "self") == "dail/p/g___-self-v1"


def test_effort_floors_raise_the_range():
    assert demos.variation_for("cart", Variation(effort=(0.5, 1.0))).effort == (demos.EFFORT_FLOORS["cart"], 1.0)
    assert demos.variation_for("test-pen", Variation(effort=(0.5, 0.7))).effort == (0.5, 0.7)


def test_project_pendulum_pair(tmp_path):
    """The real pen-pen pair (classic control, fast): one task, one episode a side, checked on load."""
    task_set = make_task_set("pen-pen", n_tasks=1, episodes=1, target_episodes=0, root=tmp_path, progress=False)
    (self_eps, expert_eps) = task_set.alignment[task_set.tasks[0]]
    assert self_eps[0].observations.shape[1] == expert_eps[0].observations.shape[1] == 3
    assert task_set.metadata["self_domain"] == "pen" and task_set.metadata["expert_domain"] == "pen-perm"


def test_episodes_for_transitions():
    # 2 tasks, mean length (100 + 200) / 2 = 150: 1e5 transitions need 334 episodes per task and side
    assert datasets.episodes_for_transitions(PAIR) == 334
    assert datasets.episodes_for_transitions(PAIR, n_tasks=1, transitions=1500) == 10
    # plain demonstrations run the whole horizon: 1e5 / (2 * 200)
    assert datasets.episodes_for_transitions(PAIR, variation=demos.TARGET_VARIATION) == 250


def test_cli_make_plain_has_only_the_noise(tmp_path, capsys):
    from gama import cli

    args = ["data", "make", PAIR, "--tasks", "1", "--episodes", "4", "--target-episodes", "0", "--no-progress"]
    assert cli.main([*args, "--root", str(tmp_path / "plain"), "--plain"]) == 0
    assert cli.main([*args, "--root", str(tmp_path / "varied")]) == 0
    capsys.readouterr()
    plain, varied = (datasets.load_task_set(PAIR, root=tmp_path / k) for k in ("plain", "varied"))
    assert plain.metadata["variation"] == json.loads(json.dumps(dataclasses.asdict(demos.TARGET_VARIATION)))
    for task_set, full_length in ((plain, True), (varied, False)):
        lengths = {len(e) for sides in task_set.alignment.values() for side in sides for e in side}
        assert (lengths == {200}) is full_length, lengths


def test_cli_make_info_list(tmp_path, capsys):
    from gama import cli

    root = str(tmp_path)
    assert (
        cli.main(
            [
                "data",
                "make",
                PAIR,
                "--tasks",
                "1",
                "--episodes",
                "2",
                "--target-episodes",
                "0",
                "--root",
                root,
                "--no-progress",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "g9" in out and "expert" in out and "transitions" in out
    assert cli.main(["data", "info", PAIR, "--root", root]) == 0
    assert "test-pen-heavy" in capsys.readouterr().out
    one = tmp_path / dataset_manifest.dataset_id(PAIR, "g9", "expert")
    assert cli.main(["data", "info", str(one)]) == 0
    out = capsys.readouterr().out
    assert "expert" in out and " self " not in out
    assert cli.main(["data", "list", "--root", root]) == 0
    assert PAIR in capsys.readouterr().out
    assert cli.main(["data", "info", "test-pen-other-pair", "--root", root]) == 2
    assert "gama data make test-pen-other-pair" in capsys.readouterr().err


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


@st.composite
def _fuzzed_manifest(draw, manifest: dict) -> tuple[str, bool]:
    """The made set's manifest under a few random edits, as JSON text (sometimes not JSON at all), and whether
    every edit was one the loader ignores (a field it does not read, an extra field)."""
    if draw(st.integers(0, 19)) == 0:  # a file that is not a manifest at all
        return draw(st.text(max_size=30) | _JSON.map(json.dumps)), False
    manifest = json.loads(json.dumps(manifest))
    harmless = True
    for _ in range(draw(st.integers(0, 3))):
        entries = list(manifest["datasets"].values()) if isinstance(manifest.get("datasets"), dict) else []
        target = draw(st.sampled_from([manifest, *[e for e in entries if isinstance(e, dict)]]))
        kind = draw(st.sampled_from(["unread", "extra", "delete", "replace", "replace"]))
        if kind in ("unread", "extra"):  # a field the loader does not read, or one of its own
            read = dataset_manifest._MANIFEST_FIELDS if target is manifest else dataset_manifest._ENTRY_FIELDS
            key = draw(
                st.sampled_from(["description", "created", "variation", "toolkit_version"])
                if kind == "unread" and target is manifest
                else st.text(min_size=1, max_size=6)
            )
            if key in read or key == "format_version":
                continue
            target[key] = draw(_JSON)
        elif target:
            key = draw(st.sampled_from(sorted(target)))
            harmless &= key not in {
                *dataset_manifest._MANIFEST_FIELDS,
                *dataset_manifest._ENTRY_FIELDS,
                "format_version",
            }
            if kind == "delete":
                del target[key]
            else:
                target[key] = draw(_JSON | st.integers(0, 40) | st.sampled_from(["g9", "alignment", "expert", PAIR]))
    return json.dumps(manifest), harmless


@pytest.fixture(scope="module")
def one_task_set(tmp_path_factory):
    """A task set of two small datasets, fast to load again and again."""
    root = tmp_path_factory.mktemp("fuzz")
    make_task_set(PAIR, n_tasks=1, episodes=2, target_episodes=0, seed=5, root=root, progress=False)
    return root


def _alarm(signum, frame):
    raise TimeoutError("load_task_set took more than 5 s on one manifest")


def test_fuzzed_manifests_load_or_raise_dataset_error(one_task_set):
    import signal

    path = datasets.task_set_dir(PAIR, one_task_set) / dataset_manifest.MANIFEST
    original = path.read_text()
    outcomes = {"loaded": 0, "refused": 0, "harmless refused": 0}

    @settings(max_examples=150, derandomize=True, deadline=None, database=None)
    @given(_fuzzed_manifest(json.loads(original)))
    def check(case):
        text, harmless = case
        path.write_text(text)
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(5)  # a per-input bound: a hang fails the test instead of stalling it
        try:
            task_set = load_task_set(PAIR, root=one_task_set)
            assert task_set.metadata == json.loads(text) and task_set.tasks == ["g9"]
            outcomes["loaded"] += 1
        except DatasetError:
            outcomes["refused"] += 1
            outcomes["harmless refused"] += harmless
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)

    try:
        check()
    finally:
        path.write_text(original)
    assert outcomes["harmless refused"] == 0, outcomes  # what the loader does not read does not stop it
    assert min(outcomes["loaded"], outcomes["refused"]) >= 30, outcomes  # both outcomes, often
