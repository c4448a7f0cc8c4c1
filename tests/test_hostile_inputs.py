"""The security issue's hostile inputs, end to end: each test plants what a numbered case of the issue planted (a
pickle, a link, a FIFO, a device, NaN, an edited or re-signed file) and checks that the command refuses it in one
line with exit status 2, no traceback, in bounded time, and that nothing planted runs or is written through. Where
another file holds a case at the library level (named in each section's comment), the test here runs the command
the issue ran; what another file already holds end to end is not repeated.

The commands run through ``main`` in this process (under an alarm where the old code blocked), or in a child process
(killed at its time limit, its address space bounded) where the old code read forever or allocated gigabytes. The
children import the same tree as this process (``PYTHONPATH``), so the file also runs against an older checkout.

No test unpickles anything: a planted payload is shown live by reading its opcodes (:mod:`pickletools`), and its
effect (a marker file created) is what must not happen.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import hashlib
import io
import json
import os
import pickle
import pickletools
import re
import resource
import shutil
import signal
import subprocess
import sys
import types
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from cli_fixtures import TINY_ALIGN
from payloads import live_payload

import gama
from alignability import cli as alignability_cli
from gama import cli, dataset_manifest, datasets
from gama.dail import rl
from gama.dataset_manifest import DatasetError
from gama.datasets import load_task_set
from gama.rundir import CheckpointError, content_sha256

PAIR = "pen-pen"
TREE = Path(gama.__file__).resolve().parents[1]  # the checkout under test: the children import it too
MDP = {"transitions": [[0, 1], [1, 0]], "rewards": [[0, "1/2"], [1, 0]], "initial": [1, 0], "gamma": "9/10"}
EVALUATE = ["--rollouts", "1", "--state-episodes", "1", "--bc-steps", "5", "--no-progress"]
ONE_RESTART = [*TINY_ALIGN, "--restarts", "1"]  # checkpoint.pt at the top of the run directory


# -- running commands ------------------------------------------------------------------------------------------


class _TookTooLong(BaseException):
    """Raised by the alarm of :func:`_within`; a BaseException, so that no ``except Exception`` swallows it."""


@contextlib.contextmanager
def _within(seconds: int):
    """Fail the test if the block runs longer than ``seconds`` (a blocked ``open`` of a FIFO included)."""

    def expire(signum, frame):
        raise _TookTooLong

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    except _TookTooLong:
        pytest.fail(f"still running after {seconds} s (blocked or unbounded)")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _gama(capsys, *argv: str) -> tuple[int, str, str]:
    """``gama argv`` in this process: (exit status, stdout, stderr)."""
    try:
        code = cli.main(list(argv))
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def _alignability(capsys, *argv: str) -> tuple[int, str, str]:
    """``alignability argv`` in this process: (exit status, stdout, stderr)."""
    code = alignability_cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _child(*argv: str, timeout: float, memory: int = 2 << 30, cwd: Path) -> tuple[int, str, str]:
    """``python -m argv`` in a child process of the tree under test, its address space bounded by ``memory`` bytes
    (an allocation past it is a MemoryError, not a swapping machine); the test fails if it runs past ``timeout``."""

    def bound() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    env = {**os.environ, "PYTHONPATH": str(TREE), "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    try:
        done = subprocess.run(
            [sys.executable, "-m", *argv],
            capture_output=True,
            timeout=timeout,
            cwd=cwd,
            env=env,
            preexec_fn=bound,
            check=False,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{' '.join(argv)} still running after {timeout} s (blocked or unbounded)")
    return done.returncode, done.stdout.decode(errors="replace"), done.stderr.decode(errors="replace")


def _refused(result: tuple[int, str, str], *needles: str) -> str:
    """The command exited 2 with one line on stderr naming every needle, no traceback, nothing on stdout."""
    code, out, err = result
    assert code == 2, (code, err[-2000:])
    assert err.count("\n") == 1 and "Traceback" not in err, err[-2000:]
    assert len(err) < 1000 and not out, (err[:1000], out[:1000])
    for needle in needles:
        assert needle in err, (needle, err)
    return err


# -- task sets and run directories -----------------------------------------------------------------------------


def _copy(source: Path, destination: Path) -> Path:
    shutil.copytree(source, destination, symlinks=True)
    return destination


def _data_dir(root: Path, task: str, side: str) -> Path:
    return root / dataset_manifest.dataset_id(PAIR, task, side) / "data"


def _manifest_path(root: Path) -> Path:
    return datasets.task_set_dir(PAIR, root) / dataset_manifest.MANIFEST


def _tasks(root: Path, key: str) -> list[str]:
    return json.loads(_manifest_path(root).read_text())[key]


def _rehash(root: Path, task: str, side: str) -> None:
    """Record a dataset's files as they are now in the manifest (each size and SHA-256 it records), as someone who
    edits a set on purpose would: what refuses the edit is then a check past the checksum."""
    path = _manifest_path(root)
    manifest = json.loads(path.read_text())
    entry = manifest["datasets"][dataset_manifest.dataset_id(PAIR, task, side)]
    data = _data_dir(root, task, side)
    for prefix, file in (("", data / "main_data.hdf5"), ("metadata_", data / "metadata.json")):
        if f"{prefix}sha256" in entry:
            entry[f"{prefix}sha256"] = hashlib.sha256(file.read_bytes()).hexdigest()
        if f"{prefix}bytes" in entry:
            entry[f"{prefix}bytes"] = file.stat().st_size
    path.write_text(json.dumps(manifest, indent=2))


def _set_value(root: Path, task: str, side: str, field: str, value: float) -> Path:
    """One entry of ``field`` in episode 0 of a dataset set to ``value``, the manifest re-signed; the HDF5 file."""
    h5 = _data_dir(root, task, side) / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        f[f"episode_0/{field}"][3] = value
    _rehash(root, task, side)
    return h5


def _edit_metadata(root: Path, edit) -> Path:
    """The first alignment task's self-side metadata.json edited by ``edit`` (the manifest left as it was)."""
    path = _data_dir(root, _tasks(root, "alignment_tasks")[0], "self") / "metadata.json"
    meta = json.loads(path.read_text())
    edit(meta)
    assert meta != json.loads(path.read_text()), "the edit changed nothing"
    path.write_text(json.dumps(meta))
    return path


def _resave_checkpoint(path: Path, **changes) -> None:
    """A GAMA checkpoint written back with ``changes`` and its checksum recomputed (re-signed)."""
    state = torch.load(path, weights_only=True)
    state.update(changes)
    if "sha256" in state:
        state["sha256"] = content_sha256({k: v for k, v in state.items() if k != "sha256"})
    torch.save(state, path)


def _resave_alignment(directory: Path, weights: dict, spec: dict) -> None:
    """A saved alignment written back, its weights' checksum recomputed (re-signed)."""
    torch.save(weights, directory / "alignment.pt")
    if "weights_sha256" in spec:
        spec = {**spec, "weights_sha256": content_sha256(weights)}
    (directory / "alignment.json").write_text(json.dumps(spec))


@pytest.fixture
def root(pen_pen_root: Path, tmp_path: Path) -> Path:
    """A copy of the tiny pen-pen task set, to damage."""
    return _copy(pen_pen_root, tmp_path / "datasets")


@pytest.fixture
def run(pen_pen_run: Path, tmp_path: Path) -> Path:
    """A copy of the finished tiny `gama align` run on it, to damage; without the evaluation.json that another test
    may have written into the shared run (the tests here check that none is written)."""
    copy = _copy(pen_pen_run, tmp_path / "run")
    (copy / "evaluation.json").unlink(missing_ok=True)
    return copy


@pytest.fixture
def checkpointed(capsys, pen_pen_root: Path, tmp_path: Path) -> Path:
    """A `gama align` run stopped after 5 steps, its checkpoint.pt at the top of the run directory."""
    out = tmp_path / "stopped"
    code, _, err = _gama(
        capsys, "align", PAIR, "--out", str(out), "--root", str(pen_pen_root), "--max-steps", "5", *ONE_RESTART
    )
    assert code == 0 and (out / "checkpoint.pt").is_file(), err
    return out


# -- 1. nothing in a results directory runs as code ------------------------------------------------------------
# Also: test_dail_rl.py::test_no_file_of_a_checkpoint_is_unpickled (today's record and tensor file, a planted
# checkpoint.pkl beside them).


def _sb3_zip_carrying(payload: bytes) -> bytes:
    """A model.zip as SB3's ``save`` writes it, one of whose saved objects is ``payload`` (``SAC.load`` cloudpickles
    every ``:serialized:`` entry of the zip's ``data``)."""
    data = io.BytesIO()
    with zipfile.ZipFile(data, "w") as archive:
        serialized = {":type:": "<class 'function'>", ":serialized:": base64.b64encode(payload).decode()}
        archive.writestr("data", json.dumps({"lr_schedule": serialized}))
        archive.writestr("_stable_baselines3_version", "2.0.0")
    return data.getvalue()


_SAC = rl.SACSettings(steps=40, hidden=(8,), learning_starts=10, batch_size=8)


def _env():
    from gama.domains import get_domain

    return get_domain("pen").make("swingup")


def _sb3_zip(tmp_path: Path) -> bytes:
    """A real SAC model.zip of :data:`_SAC` on :func:`_env` (written by SB3, read by no one here)."""
    rl.new_sac(_env(), _SAC, seed=3).save(tmp_path / "model.zip")
    return (tmp_path / "model.zip").read_bytes()


def _old_checkpoint(**fields) -> bytes:
    """A checkpoint.pkl laid out as version 0.1 wrote it for ``train_sac(_env(), out, _SAC, seed=3)``: plain data
    (dicts, numbers, bytes) around SB3's own files, so that its outer pickle runs nothing. Format 1 was 0.1's."""
    state = {"format": 1, "settings": dataclasses.asdict(_SAC), "seed": 3, "steps": 0, **fields}
    data = pickle.dumps(state, protocol=4)
    globals_ = [arg for op, arg, _ in pickletools.genops(data) if op.name in ("GLOBAL", "STACK_GLOBAL", "REDUCE")]
    assert globals_ == [], globals_  # nothing but plain data at the outer level
    return data


@pytest.mark.parametrize(
    "carrier",
    ["the whole file", "the model.zip inside it (SAC.load)", "the replay buffer inside it (load_replay_buffer)"],
)
def test_a_pickled_sac_checkpoint_is_refused_and_no_payload_in_it_runs(tmp_path, carrier):
    """A rerun of a `gama dail` RL job (``train_sac`` on ``OUT/rl/<job>/``) finding a checkpoint.pkl: whichever part
    of it carries the payload, the file is refused by its name, unopened, and the payload never runs."""
    marker, out = tmp_path / "MARKER", tmp_path / "rl" / "job"
    out.mkdir(parents=True)
    payload = live_payload(marker)
    if carrier == "the whole file":
        planted = payload
    elif carrier.startswith("the model.zip"):
        planted = _old_checkpoint(finished=True, model=_sb3_zip_carrying(payload))
    else:
        planted = _old_checkpoint(finished=False, model=_sb3_zip(tmp_path), replay=payload)
    (out / "checkpoint.pkl").write_bytes(planted)
    try:
        with _within(30):
            rl.train_sac(_env(), out, _SAC, seed=3, checkpoint_every=20, progress=False)
    except Exception as err:  # whatever the old code raised after the payload ran, reported below
        refusal = str(err) if isinstance(err, CheckpointError) else f"{type(err).__name__}: {err}"
    else:
        refusal = "loaded"
    assert not marker.exists(), f"the planted payload ran ({refusal})"
    assert "checkpoint.pkl is a checkpoint in an old, unsafe format" in refusal and "\n" not in refusal, refusal
    assert (out / "checkpoint.pkl").read_bytes() == planted


# -- 2. no write through a link in a run directory, no FIFO waited on ------------------------------------------
# Also: test_rundir.py::test_no_write_follows_a_link_planted_in_a_run_directory and
# ::test_a_fifo_in_a_run_directory_is_refused_not_waited_on (run_lock itself, log.csv, atomic_write).


def _lock_argv(command: str, out: Path, root: Path) -> list[str]:
    """A tiny run of ``command`` into ``out``. results.json of other settings stops dail and table1 right after
    they take the lock, and --max-steps 0 stops align there: the old code wrote the pid, then stopped."""
    if command == "align":
        return ["align", PAIR, "--out", str(out), "--root", str(root), "--max-steps", "0", *TINY_ALIGN]
    (out / "results.json").write_text(json.dumps({"settings": {}}))
    if command == "dail":
        return [
            "dail",
            "D-R2R",
            "--methods",
            "self-demo",
            "--seeds",
            "1",
            "--out",
            str(out),
            "--root",
            str(root),
            "--no-progress",
        ]
    return [
        "table1",
        "--pairs",
        PAIR,
        "--methods",
        "random",
        "--seeds",
        "1",
        "--out",
        str(out),
        "--root",
        str(root),
        "--no-progress",
    ]


@pytest.mark.parametrize("command", ["align", "dail", "table1"])
@pytest.mark.parametrize("planted", ["a symbolic link", "a FIFO"])
def test_a_run_lock_planted_as_a_link_or_fifo_is_refused_in_one_line(capsys, pen_pen_root, tmp_path, command, planted):
    victim, out = tmp_path / "victim.txt", tmp_path / "out"
    victim.write_text("the user's own file")
    out.mkdir()
    argv = _lock_argv(command, out, pen_pen_root)
    if planted == "a FIFO":
        os.mkfifo(out / "run.lock")
    else:
        (out / "run.lock").symlink_to(victim)
    with _within(30):
        result = _gama(capsys, *argv)
    assert victim.read_text() == "the user's own file"
    _refused(result, "run.lock is a symbolic link or a special file", "nothing is written through it")


# -- 3. NaN, infinity and huge values are refused before training or scoring -----------------------------------
# Also: test_demos.py::test_non_finite_huge_or_misshapen_values_are_refused (the loader and `gama data info`).


@pytest.mark.parametrize(
    ("field", "value"),
    [("observations", np.nan), ("actions", np.inf), ("observations", 3e38)],
    ids=["NaN", "inf", "3e38"],
)
def test_gama_align_refuses_non_finite_self_demonstrations_and_writes_no_checkpoint(
    capsys, root, tmp_path, field, value
):
    """With the manifest re-signed, the old code trained on them and checkpointed a NaN map normaliser."""
    h5 = _set_value(root, _tasks(root, "alignment_tasks")[0], "self", field, value)
    out = tmp_path / "out"
    with _within(60):
        result = _gama(capsys, "align", PAIR, "--out", str(out), "--root", str(root), *ONE_RESTART)
    _refused(result, str(h5), f"episode 0: {field} hold")
    assert not list(out.rglob("checkpoint.pt")) and not list(out.rglob("alignment.pt"))


def test_gama_evaluate_refuses_nan_in_a_target_set_before_computing(capsys, root, run):
    """The old code computed for seconds, then crashed writing NaN to evaluation.json (not JSON compliant)."""
    h5 = _set_value(root, _tasks(root, "target_tasks")[0], "expert", "observations", np.nan)
    with _within(60):
        result = _gama(capsys, "evaluate", str(run), "--root", str(root), *EVALUATE)
    _refused(result, str(h5), "episode 0: observations hold NaN")
    assert not (run / "evaluation.json").exists()


# -- 4. an HDF5 file declaring gigabytes it never wrote ---------------------------------------------------------
# Also: test_demos.py::test_a_file_is_checked_before_it_is_read (the loader reads no array, with the manifest
# re-signed too).


def test_a_small_hdf5_declaring_gigabytes_is_refused_by_its_checksum_within_a_memory_bound(root, tmp_path):
    """A (2**29 + 1, 3) array never written (6 GB once read) in a file of kilobytes: refused from the manifest's
    size and checksum in a process bounded to 2 GiB, where the old code allocated it first (a MemoryError)."""
    h5 = _data_dir(root, _tasks(root, "alignment_tasks")[0], "self") / "main_data.hdf5"
    with h5py.File(h5, "a") as f:
        del f["episode_0/observations"]
        f["episode_0"].create_dataset("observations", shape=(2**29 + 1, 3), dtype=np.float32, chunks=True)
    assert h5.stat().st_size < 100_000
    result = _child("gama", "data", "info", PAIR, "--root", str(root), timeout=60, cwd=tmp_path)
    _refused(result, str(h5), "after it was made")


# -- 5. metadata.json is covered by the checksum ----------------------------------------------------------------
# Also: test_demos.py::test_an_edited_metadata_json_is_refused (the loader, the same edits) and
# ::test_metadata_matching_a_rewritten_manifest_is_still_checked.


def _hostile_spec(meta: dict) -> None:
    """``env_spec`` naming ``os.system`` as the environment's entry point: building it runs a command."""
    meta["env_spec"] = json.dumps(
        {**json.loads(meta["env_spec"]), "entry_point": "os:system", "kwargs": {"command": "true"}}
    )


METADATA_EDITS = {
    "an episode's effort": lambda m: m["dail"]["episodes"][0].update(effort=0.01),
    "an episode's hold": lambda m: m["dail"]["episodes"][1].update(hold=7),
    "the observation bounds": lambda m: m.update(observation_space=m["observation_space"].replace("-8.0", "-800.0")),
    "the observation dtype": lambda m: m.update(
        observation_space=m["observation_space"].replace('"float32"', '"float64"')
    ),
    "total_steps": lambda m: m.update(total_steps=m["total_steps"] + 1),
    "env_spec's entry point": _hostile_spec,
}


@pytest.mark.parametrize("edit", METADATA_EDITS.values(), ids=METADATA_EDITS.keys())
def test_gama_align_refuses_an_edited_metadata_json(capsys, root, tmp_path, edit):
    path = _edit_metadata(root, edit)
    result = _gama(
        capsys, "align", PAIR, "--out", str(tmp_path / "out"), "--root", str(root), "--max-steps", "0", *TINY_ALIGN
    )
    _refused(result, str(path), "after it was made")


@pytest.mark.parametrize("edit", ["an episode's effort", "env_spec's entry point"])
def test_gama_evaluate_refuses_an_edited_metadata_json(capsys, root, run, edit):
    path = _edit_metadata(root, METADATA_EDITS[edit])
    with _within(60):
        result = _gama(capsys, "evaluate", str(run), "--root", str(root), *EVALUATE)
    _refused(result, str(path), "after it was made")


# -- 6. FIFOs and devices are refused, not waited on or read forever -------------------------------------------
# Also: test_gama_cli.py::test_a_checkpoint_that_is_a_fifo_is_refused_not_waited_on (restart-0/checkpoint.pt) and
# test_cli.py::test_a_special_file_is_refused_not_read (a FIFO to solve and reductions, /dev/zero, a directory).


def test_gama_align_refuses_a_top_level_checkpoint_that_is_a_fifo_at_once(capsys, pen_pen_root, tmp_path):
    """A one-restart run's checkpoint.pt (test_gama_cli.py has a restart's, without a time bound)."""
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "checkpoint.pt")
    with _within(20):
        result = _gama(capsys, "align", PAIR, "--out", str(out), "--root", str(pen_pen_root), *ONE_RESTART)
    _refused(result, str(out / "checkpoint.pt"), "not a regular file")


def _mdp_file(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "m.json"
    path.write_text(json.dumps({**MDP, **changes}))
    return path


@pytest.mark.parametrize("command", ["solve", "reductions"])
def test_alignability_refuses_dev_urandom_at_once(tmp_path, command):
    """The old code read /dev/urandom for more than 20 s (test_cli.py holds a FIFO and /dev/zero)."""
    argv = [command, "/dev/urandom"] if command == "solve" else [command, str(_mdp_file(tmp_path)), "/dev/urandom"]
    result = _child("alignability", *argv, timeout=15, memory=1 << 30, cwd=tmp_path)
    _refused(result, "/dev/urandom", "not a regular file")


# -- 7. a re-signed checkpoint, NaN weights, a full disk: one line, not a traceback ----------------------------
# Also: test_gama.py::test_a_resigned_checkpoint_with_a_step_outside_the_run_is_refused and
# ::test_a_resigned_alignment_with_nan_weights_or_bad_tasks_is_refused (the library), and
# test_rundir.py::test_a_full_disk_is_one_line_keeping_the_old_file (atomic_write).


@pytest.mark.parametrize("step", [10**9, -1])
def test_gama_align_refuses_a_resigned_checkpoint_whose_step_is_outside_the_run(
    capsys, pen_pen_root, checkpointed, step
):
    """10**9 ended in a traceback (cli/align.py); -1 resumed."""
    _resave_checkpoint(checkpointed / "checkpoint.pt", step=step)
    argv = ["align", PAIR, "--out", str(checkpointed), "--root", str(pen_pen_root), *ONE_RESTART]
    _refused(_gama(capsys, *argv), "checkpoint.pt", f"records step {step}")
    assert not (checkpointed / "alignment.pt").exists()


def _nan_weights(weights: dict) -> dict:
    name = next(k for k, v in weights.items() if v.is_floating_point() and v.numel())
    bad = {**weights, name: weights[name].clone()}
    bad[name].view(-1)[0] = float("nan")
    return bad


def _tasks_field(tasks):
    return lambda weights, spec: (weights, {**spec, "info": {**spec["info"], "tasks": tasks}})


ALIGNMENT_EDITS = {  # name: (edit of (weights, spec), the file the refusal names)
    "NaN weights": (lambda weights, spec: (_nan_weights(weights), spec), "alignment.pt"),
    "tasks a string": (_tasks_field("swingup"), "alignment.json"),
    "tasks empty": (_tasks_field([]), "alignment.json"),
    "tasks not names": (_tasks_field([1]), "alignment.json"),
    "tasks repeated": (_tasks_field(["swingup", "swingup"]), "alignment.json"),
}


@pytest.mark.parametrize(("edit", "named"), ALIGNMENT_EDITS.values(), ids=ALIGNMENT_EDITS.keys())
def test_gama_evaluate_refuses_a_resigned_alignment_with_nan_weights_or_bad_tasks(
    capsys, pen_pen_root, run, edit, named
):
    """NaN weights ended in an IndexError in the pendulum expert; a malformed tasks field was not checked."""
    weights, spec = edit(
        torch.load(run / "alignment.pt", weights_only=True), json.loads((run / "alignment.json").read_text())
    )
    _resave_alignment(run, weights, spec)
    with _within(60):
        result = _gama(capsys, "evaluate", str(run), "--root", str(pen_pen_root), *EVALUATE)
    _refused(result, str(run / named))
    assert not (run / "evaluation.json").exists()


TORCH_DISK_FULL = (
    "[enforce fail at inline_container.cc:672] . PytorchStreamWriter failed writing file data/0: file write failed"
)


def test_a_full_disk_while_checkpointing_is_one_line_naming_the_path_and_keeps_the_last_checkpoint(
    capsys, monkeypatch, pen_pen_root, tmp_path
):
    """The second checkpoint's write fails as torch reports a full disk (its zip writer's RuntimeError)."""
    out, save, saved = tmp_path / "out", torch.save, []

    def full_after_one(obj, f, *args, **kwargs):
        if "checkpoint.pt" in str(f) and saved:
            Path(f).write_bytes(b"half a checkpoint")
            raise RuntimeError(TORCH_DISK_FULL)
        save(obj, f, *args, **kwargs)
        if "checkpoint.pt" in str(f):
            saved.append(Path(f).read_bytes())

    monkeypatch.setattr(torch, "save", full_after_one)
    argv = ["align", PAIR, "--out", str(out), "--root", str(pen_pen_root), "--checkpoint-every", "5", *ONE_RESTART]
    _refused(_gama(capsys, *argv), str(out / "checkpoint.pt"), "could not be written")
    assert (out / "checkpoint.pt").read_bytes() == saved[0]
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name]


# -- 8. the lower items -----------------------------------------------------------------------------------------
# Also: test_gama.py::test_a_checkpoint_or_alignment_holding_objects_is_refused_in_one_line,
# test_demos.py::test_task_names_sharing_a_dataset_id_are_refused_at_make_time, test_mdp_io.py's
# ::test_names_are_nonempty_printable_lines_unique_after_nfc and ::test_refusals_quoting_input_are_one_bounded_line.


@pytest.mark.parametrize(
    "version",
    [False, 0.0, bool(dataset_manifest.FORMAT_VERSION), float(dataset_manifest.FORMAT_VERSION)],
    ids=["false", "0.0", "the version as a JSON boolean", "the version as a JSON float"],
)
def test_a_manifest_format_version_equal_only_in_python_is_refused(root, version):
    """``false == 0`` and ``1.0 == 1`` in Python; the manifest's version must be the JSON integer."""
    path = _manifest_path(root)
    manifest = json.loads(path.read_text())
    manifest["format_version"] = version
    path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match=re.escape(f"made by generator version {version}, this code reads")) as err:
        load_task_set(PAIR, root=root)
    assert "\n" not in str(err.value)


def test_a_manifest_listing_tasks_that_collide_once_file_safe_is_refused(root):
    """``swingup+0.3`` and ``swingup_0.3`` name one dataset id: make refuses such tasks, and so does the loader when a
    manifest is edited to list both (the one dataset would be read as two tasks)."""
    path = _manifest_path(root)
    manifest = json.loads(path.read_text())
    manifest["target_tasks"] = ["swingup+0.3", "swingup_0.3"]
    path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match=r"task names .* collide once made file-safe") as err:
        load_task_set(PAIR, root=root)
    assert "\n" not in str(err.value)


def _objects(path: Path) -> None:
    torch.save({"x": types.SimpleNamespace()}, path)  # a pickle of a global other than tensors: not plain values


def _garbage(path: Path) -> None:
    path.write_bytes(b"not a checkpoint")


@pytest.mark.parametrize("damage", [_objects, _garbage], ids=["objects", "damaged"])
def test_gama_align_refuses_a_checkpoint_holding_objects_or_damaged_in_one_line(
    capsys, pen_pen_root, checkpointed, damage
):
    """torch's weights-only refusal runs to many lines (and suggests loading the file unsafely)."""
    damage(checkpointed / "checkpoint.pt")
    argv = ["align", PAIR, "--out", str(checkpointed), "--root", str(pen_pen_root), *ONE_RESTART]
    err = _refused(_gama(capsys, *argv), "checkpoint.pt")
    assert "weights_only" not in err


@pytest.mark.parametrize("damage", [_objects, _garbage], ids=["objects", "damaged"])
def test_gama_evaluate_refuses_an_alignment_holding_objects_or_damaged_in_one_line(capsys, pen_pen_root, run, damage):
    damage(run / "alignment.pt")
    err = _refused(_gama(capsys, "evaluate", str(run), "--root", str(pen_pen_root), *EVALUATE), "alignment")
    assert "weights_only" not in err


@pytest.mark.parametrize(
    "name",
    ["a\u202eb", "a\u200db", "   ", "\u3000", "x" * 10_000_000],
    ids=["a bidi override", "a zero-width joiner", "spaces only", "an ideographic space only", "10 MB long"],
)
def test_alignability_refuses_a_hostile_state_name_in_one_short_line(capsys, tmp_path, name):
    """The old code took them all (a 10 MB name printed 30 MB)."""
    path = _mdp_file(tmp_path, states=["ok", name])
    _refused(_alignability(capsys, "solve", str(path)), str(path), "states[1]")
