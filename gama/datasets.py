"""Task sets on disk, as Minari datasets: making them with the demonstrator (:mod:`gama.demos`), the manifest,
and loading them back checked.

A task set is one Minari namespace ``dail/<pair>`` under the datasets root, with one Minari dataset per
(task, side) with id ``dail/<pair>/<task>-<self|expert>-v<FORMAT_VERSION>``; the namespace's
``namespace_metadata.json`` is the task set's manifest (counts and checksums), which :func:`load_task_set`
checks before trusting a file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import zlib
from collections.abc import Sequence
from dataclasses import asdict
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gama.demos import (
    ALIGNMENT_VARIATION,
    MAX_ABS_VALUE,
    SIDES,
    SPLITS,
    TARGET_VARIATION,
    Demos,
    Episode,
    TaskSet,
    Variation,
    demonstrate,
    value_problem,
    variation_for,
)
from gama.domains import Domain, Pair, domains, get_domain, get_pair, pairs
from gama.rundir import atomic_write

__all__ = [
    "FORMAT_VERSION",
    "MAX_ABS_VALUE",
    "DEFAULT_EPISODES",
    "FULL_TRANSITIONS",
    "NAMESPACE",
    "MANIFEST",
    "DatasetError",
    "dataset_id",
    "datasets_root",
    "task_set_dir",
    "episodes_for_transitions",
    "make_task_set",
    "load_task_set",
    "local_task_sets",
    "read_manifest",
    "summary",
]

FORMAT_VERSION = 1  # the generator's version: the "-v" suffix of every dataset id; bump when output changes
# (1: the manifest records each dataset's file sizes and the SHA-256 of its metadata.json)
DEFAULT_EPISODES = 10  # per task and side: a quick task set (a few thousand transitions for pendulum)
FULL_TRANSITIONS = 100_000  # per domain in the alignment set, as in the released code
NAMESPACE = "dail"
MANIFEST = "namespace_metadata.json"  # Minari's namespace metadata file doubles as the task-set manifest


class DatasetError(Exception):
    """A task set that is missing, damaged or not the one asked for; the message names the file and the fix."""

    def __init__(self, path: os.PathLike | str, problem: str, remedy: str) -> None:
        self.path = Path(path)
        super().__init__(f"{self.path}: {problem}. {remedy}")


def _slug(name: str) -> str:
    """``name`` made file- and id-safe: every character outside ``[-_A-Za-z0-9]`` becomes ``_`` (ASCII only, so no
    letter a file system might normalise or fold survives). Not injective: :func:`_pair_tasks` refuses collisions."""
    return re.sub(r"[^-_A-Za-z0-9]", "_", name)


def _slug_key(name: str) -> str:
    """What two names must not share: their slug up to case, since macOS and Windows file systems ignore case."""
    return _slug(name).casefold()


def dataset_id(pair: str, task: str, side: str) -> str:
    """The Minari dataset id of one side of one task, e.g. ``"dail/pen-pen/swingup-self-v0"``."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return f"{NAMESPACE}/{_slug(pair)}/{_slug(task)}-{side}-v{FORMAT_VERSION}"


def datasets_root(root: os.PathLike | str | None = None) -> Path:
    """``root`` if given, else ``$MINARI_DATASETS_PATH`` if set, else ``./datasets``, made absolute against the
    current directory (Minari 0.5 doubles a relative dataset path, so nothing below may see one)."""
    chosen = root if root is not None else os.environ.get("MINARI_DATASETS_PATH") or "datasets"
    return Path(chosen).expanduser().absolute()


def task_set_dir(pair: str, root: os.PathLike | str | None = None) -> Path:
    """Where the task set of ``pair`` lives: the Minari namespace directory ``<root>/dail/<pair>``."""
    return datasets_root(root) / NAMESPACE / _slug(pair)


def _pair_tasks(pair: Pair) -> tuple[Domain, Domain, list[str], list[str]]:
    x, y = pair.domains
    alignment = [t for t in x.alignment_tasks if t in y.alignment_tasks]
    target = [t for t in x.target_tasks if t in y.target_tasks]
    if not alignment:
        raise ValueError(
            f"pair {pair.name!r}: domains {x.name!r} and {y.name!r} share no alignment task name "
            f"({list(x.alignment_tasks)} vs {list(y.alignment_tasks)})"
        )
    slugs = [_slug_key(t) for t in alignment + target]
    if "" in slugs or len(set(slugs)) != len(slugs):
        raise ValueError(
            f"pair {pair.name!r}: task names {alignment + target} collide once made file-safe (characters outside "
            "[-_A-Za-z0-9] become '_', case is ignored) or one is empty; rename the tasks"
        )
    key = _slug_key(pair.name)
    others = sorted({q.name for q in pairs().values() if q.name != pair.name and _slug_key(q.name) == key})
    if not _slug(pair.name) or others:
        raise ValueError(
            f"pair {pair.name!r} would share its task-set directory {_slug(pair.name)!r} with pairs {others} "
            "(characters "
            "outside [-_A-Za-z0-9] become '_', case is ignored) or its name is empty; rename the pair"
        )
    return x, y, alignment, target


def _horizon(env: gym.Env, domain: Domain) -> int:
    horizon = env.spec.max_episode_steps if env.spec else None
    if not horizon:
        raise ValueError(f"domain {domain.name!r}: {domain.env_id} has no max_episode_steps; register it with one")
    return int(horizon)


def episodes_for_transitions(
    pair: str | Pair,
    n_tasks: int | None = None,
    transitions: int = FULL_TRANSITIONS,
    variation: Variation = ALIGNMENT_VARIATION,
) -> int:
    """Episodes per task and side so each domain's alignment set has about ``transitions`` steps.

    Uses the expected episode length under ``variation`` of the self domain's horizon (episodes that
    terminate early make the set a little smaller).
    """
    p = get_pair(pair)
    x, _, tasks, _ = _pair_tasks(p)
    tasks = _select(p, tasks, n_tasks)
    env = x.make(tasks[0])
    try:
        horizon = _horizon(env, x)
    finally:
        env.close()
    mean_length = (math.ceil(variation.min_length * horizon) + horizon) / 2
    return max(1, math.ceil(transitions / (len(tasks) * mean_length)))


def _select(pair: Pair, tasks: list[str], n_tasks: int | None) -> list[str]:
    if n_tasks is None:
        return tasks
    if not 1 <= n_tasks <= len(tasks):
        raise ValueError(f"pair {pair.name!r} has {len(tasks)} alignment tasks; n_tasks must be in 1..{len(tasks)}")
    return tasks[:n_tasks]


def _expert_name(policy: Any) -> str:
    return getattr(policy, "name", None) or f"{type(policy).__module__}.{type(policy).__qualname__}"


def _toolkit_version() -> str:
    try:
        return importlib_metadata.version("dail-toolkit")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def _collect(
    domain: Domain,
    task: str,
    side: str,
    n_episodes: int,
    seed: int,
    variation: Variation,
    bar: tqdm,
) -> tuple[list[Episode], gym.Env, str]:
    """``n_episodes`` demonstrations of ``domain``'s expert on ``task``; episode i depends only on
    (seed, domain, task, side, i), so a larger set extends a smaller one."""
    probe = domain.make(task)  # the task's own spec (time limit H), recorded in the dataset
    horizon = _horizon(probe, domain)
    env = domain.make(task, max_episode_steps=horizon + int(variation.warmup * horizon) + 1)
    policy = domain.expert(task)
    root_seq = np.random.SeedSequence(
        seed, spawn_key=(zlib.crc32(domain.name.encode()), zlib.crc32(task.encode()), SIDES.index(side))
    )
    episodes = []
    try:
        for child in root_seq.spawn(n_episodes):
            episodes.append(demonstrate(env, policy, np.random.default_rng(child), horizon, variation))
            bar.update(1)
    except BaseException:
        probe.close()
        raise
    finally:
        env.close()
    return episodes, probe, _expert_name(policy)


def _write_dataset(path: Path, ds_id: str, env: gym.Env, episodes: Sequence[Episode], meta: dict[str, Any]) -> None:
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    try:  # Minari records the spec to recreate the environment; an unserialisable one is left out
        env_spec = env.spec if env.spec is not None and env.spec.to_json() else None
    except (ValueError, TypeError, gym.error.Error):
        env_spec = None
    (path / "data").mkdir(parents=True)
    storage = MinariStorage.new(
        path / "data", observation_space=env.observation_space, action_space=env.action_space, env_spec=env_spec
    )
    storage.update_metadata(
        {
            "dataset_id": ds_id,
            "algorithm_name": f"expert:{meta['expert']}",
            "description": f"{meta['side']}-domain ({meta['domain']}) expert demonstrations of task "
            f"{meta['task']!r} ({meta['split']}) for pair {meta['pair']}",
            "code_permalink": "gama.demos",
            "minari_version": minari.__version__,
            "dail": meta,
        }
    )
    storage.update_episodes(
        EpisodeBuffer(
            id=i,
            seed=e.info.get("seed"),
            observations=e.observations,
            actions=e.actions,
            rewards=list(e.rewards),
            terminations=[False] * (len(e) - 1) + [e.terminated],
            truncations=[False] * (len(e) - 1) + [not e.terminated],
        )
        for i, e in enumerate(episodes)
    )


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _recorded(path: Path, prefix: str) -> dict[str, Any]:
    """The size and SHA-256 of ``path`` as the manifest records them: ``<prefix>bytes`` and ``<prefix>sha256``."""
    return {f"{prefix}bytes": path.stat().st_size, f"{prefix}sha256": _sha256(path)}


def _write_json(path: Path, obj: Any) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(obj, indent=2, default=str)))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(parent: Path, slug: str) -> None:
    """Remove the hidden work directories of makes of this pair that were killed (their process is gone)."""
    for path in (*parent.glob(f".{slug}.partial-*"), *parent.glob(f".{slug}.old-*")):
        pid = path.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _pid_alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)


def make_task_set(
    pair: str | Pair,
    n_tasks: int | None = None,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    root: os.PathLike | str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    target_episodes: int | None = None,
    variation: Variation = ALIGNMENT_VARIATION,
    target_variation: Variation = TARGET_VARIATION,
) -> TaskSet:
    """Generate and store the alignment task set of ``pair`` (first ``n_tasks`` alignment tasks, all if
    None) and its target-task demonstrations; return it as :func:`load_task_set` would.

    ``episodes`` (and ``target_episodes``, default ``episodes``) are per task and side. The set is
    built in a hidden directory beside its destination and renamed into place only when complete,
    so an interrupted call (Ctrl-C included) leaves no dataset behind. An existing set is replaced
    only with ``overwrite=True``.
    """
    p = get_pair(pair)
    if episodes < 1 or (target_episodes is not None and target_episodes < 0):
        raise ValueError(f"episodes must be >= 1 and target_episodes >= 0, got {episodes} and {target_episodes}")
    target_episodes = episodes if target_episodes is None else target_episodes
    x, y, alignment_tasks, target_tasks = _pair_tasks(p)
    alignment_tasks = _select(p, alignment_tasks, n_tasks)
    if target_episodes == 0:
        target_tasks = []
    final = task_set_dir(p.name, root)
    if final.exists() and not overwrite:
        raise FileExistsError(
            f"{final}: a task set for pair {p.name!r} already exists; pass overwrite=True (gama data make --force) "
            "to replace it"
        )
    final.parent.mkdir(parents=True, exist_ok=True)
    if not (final.parent / MANIFEST).exists():  # Minari's marker for the "dail" namespace
        _write_json(final.parent / MANIFEST, {"description": "Domain adaptive imitation learning task sets"})
    _remove_stale(final.parent, final.name)
    partial = final.parent / f".{final.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    plan = [
        (split, task, side, domain, n)
        for split, tasks, n in (("alignment", alignment_tasks, episodes), ("target", target_tasks, target_episodes))
        for task in tasks
        for side, domain in zip(SIDES, (x, y))
    ]
    manifest: dict[str, Any] = {
        "description": f"alignment task set of pair {p.name}: {x.name} (self) <- {y.name} (expert)",
        "pair": p.name,
        "self_domain": x.name,
        "expert_domain": y.name,
        "format_version": FORMAT_VERSION,
        "toolkit_version": _toolkit_version(),
        "seed": seed,
        "episodes": episodes,
        "target_episodes": target_episodes,
        "alignment_tasks": alignment_tasks,
        "target_tasks": target_tasks,
        "variation": asdict(variation),
        "target_variation": asdict(target_variation),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "datasets": {},
    }
    try:
        partial.mkdir()
        with tqdm(total=sum(n for *_, n in plan), desc=f"demos {p.name}", unit="ep", disable=not progress) as bar:
            for split, task, side, domain, n in plan:
                bar.set_postfix_str(f"{task}/{side}")
                var = variation_for(domain.name, variation if split == "alignment" else target_variation)
                eps, env, expert = _collect(domain, task, side, n, seed, var, bar)
                ds_id = dataset_id(p.name, task, side)
                meta = {
                    "pair": p.name,
                    "split": split,
                    "task": task,
                    "side": side,
                    "domain": domain.name,
                    "env_id": domain.env_id,
                    "env_kwargs": dict(domain.tasks[task]),
                    "expert": expert,
                    "seed": seed,
                    "format_version": FORMAT_VERSION,
                    "toolkit_version": manifest["toolkit_version"],
                    "variation": asdict(var),
                    "episodes": [dict(e.info) for e in eps],
                }
                path = partial / ds_id.rsplit("/", 1)[1]
                _write_dataset(path, ds_id, env, eps, meta)
                env.close()
                manifest["datasets"][ds_id] = {
                    "split": split,
                    "task": task,
                    "side": side,
                    "domain": domain.name,
                    "episodes": len(eps),
                    "steps": sum(len(e) for e in eps),
                    **_recorded(path / "data" / "main_data.hdf5", ""),
                    **_recorded(path / "data" / "metadata.json", "metadata_"),
                }
        _write_json(partial / MANIFEST, manifest)
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        if final.exists():
            os.replace(final, old)
        try:
            os.replace(partial, final)
        except BaseException:
            if old.exists() and not final.exists():
                os.replace(old, final)  # put the previous set back
            raise
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return load_task_set(p.name, root)


def _make_command(pair: str, directory: Path, force: bool) -> str:
    """The ``gama data make`` line that (re)makes the task set of ``pair`` in ``directory``."""
    root = f" --root {directory.parent.parent}" if directory.parent.name == NAMESPACE else ""
    return f"`gama data make {pair}{' --force' if force else ''}{root}`"


def _remake(pair: str, directory: Path) -> str:
    return f"Rebuild it with {_make_command(pair, directory, True)} (or make_task_set({pair!r}, overwrite=True))"


def _is_name(value: Any) -> bool:
    return isinstance(value, str) and value != ""


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_names(value: Any) -> bool:
    return isinstance(value, list) and all(map(_is_name, value)) and len(set(value)) == len(value)


def _is_sha256(value: Any) -> bool:
    return isinstance(value, str) and re.fullmatch("[0-9a-f]{64}", value) is not None


# What the loader and `gama data list` read from a manifest, each with what it must be
_MANIFEST_FIELDS: dict[str, tuple[Any, str]] = {
    "pair": (_is_name, "a pair name"),
    "self_domain": (_is_name, "a domain name"),
    "expert_domain": (_is_name, "a domain name"),
    "seed": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    "episodes": (_is_count, "a count, an integer >= 0"),
    "alignment_tasks": (lambda v: _is_names(v) and len(v) > 0, "a non-empty list of distinct task names"),
    "target_tasks": (_is_names, "a list of distinct task names"),
    "datasets": (lambda v: isinstance(v, dict), "an object of dataset entries"),
}
_ENTRY_FIELDS: dict[str, tuple[Any, str]] = {
    "split": (lambda v: isinstance(v, str) and v in SPLITS, f"one of {list(SPLITS)}"),
    "task": (_is_name, "a task name"),
    "side": (lambda v: isinstance(v, str) and v in SIDES, f"one of {list(SIDES)}"),
    "domain": (_is_name, "a domain name"),
    "episodes": (_is_count, "a count, an integer >= 0"),
    "steps": (_is_count, "a count, an integer >= 0"),
    "bytes": (_is_count, "a count, an integer >= 0"),
    "sha256": (_is_sha256, "64 hexadecimal digits"),
    "metadata_bytes": (_is_count, "a count, an integer >= 0"),
    "metadata_sha256": (_is_sha256, "64 hexadecimal digits"),
}


def _check_fields(obj: dict[str, Any], fields: dict[str, tuple[Any, str]], where: str, path: Path, pair: str) -> None:
    for key, (valid, what) in fields.items():
        if key not in obj:
            raise DatasetError(path, f"the manifest has no field {where}{key!r} ({what})", _remake(pair, path.parent))
        if not valid(obj[key]):
            shown = json.dumps(obj[key])
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            raise DatasetError(
                path, f"the manifest's field {where}{key!r} is {shown}, not {what}", _remake(pair, path.parent)
            )


def _regular_file(path: Path, what: str, remedy: str) -> None:
    """Refuse ``path`` unless it is a regular file, without opening it (a FIFO would block the reader)."""
    if not path.exists():
        raise DatasetError(path, f"{what} is missing", remedy)
    if not path.is_file():
        raise DatasetError(path, f"{what} is not a regular file (a directory, FIFO or device)", remedy)


def read_manifest(directory: Path, pair: str) -> dict[str, Any]:
    """The manifest of the task set in ``directory``, its structure checked: every field the loader reads is
    there with the right type (:class:`DatasetError` naming the field otherwise)."""
    path = directory / MANIFEST
    if not directory.exists():
        raise DatasetError(
            directory,
            f"no task set for pair {pair!r} under {directory.parent.parent}",
            f"Make one with {_make_command(pair, directory, False)}",
        )
    if not path.exists():
        raise DatasetError(path, "is not a complete task set (no manifest)", _remake(pair, directory))
    _regular_file(path, "the manifest", _remake(pair, directory))
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as err:
        raise DatasetError(
            path, f"unreadable manifest ({type(err).__name__}: {err})", _remake(pair, directory)
        ) from err
    if not isinstance(manifest, dict):
        raise DatasetError(path, "not a task-set manifest (not a JSON object)", _remake(pair, directory))
    version = manifest.get("format_version")
    # first: another version may have another structure. By type, too: JSON true and 1.0 equal 1 in Python.
    if type(version) is not int or version != FORMAT_VERSION:
        shown = str(version)
        shown = shown if len(shown) <= 60 and shown.isprintable() else json.dumps(version)[:57] + "..."
        raise DatasetError(
            path,
            f"made by generator version {shown}, this code reads version {FORMAT_VERSION}",
            _remake(pair, directory),
        )
    _check_fields(manifest, _MANIFEST_FIELDS, "", path, pair)
    names = sorted(set(manifest["alignment_tasks"] + manifest["target_tasks"]))  # one in both splits: refused later
    keys = {_slug_key(task) for task in names}
    if "" in keys or len(keys) != len(names):  # make refuses such names (_pair_tasks); an edited manifest may not
        raise DatasetError(
            path,
            f"task names {json.dumps(names)[:80]} collide once made file-safe (characters outside "
            "[-_A-Za-z0-9] become '_', case is ignored): two tasks would read one dataset",
            _remake(pair, directory),
        )
    for ds_id, entry in manifest["datasets"].items():
        if not isinstance(entry, dict):
            raise DatasetError(
                path,
                f"the manifest's entry for {ds_id!r} is {json.dumps(entry)[:60]}, not an object",
                _remake(pair, directory),
            )
        _check_fields(entry, _ENTRY_FIELDS, f"datasets[{ds_id!r}].", path, pair)
    return manifest


def _check_manifest(manifest: dict[str, Any], path: Path, pair: str) -> None:
    directory = path.parent
    if manifest["pair"] != pair:
        raise DatasetError(
            path, f"holds the task set of pair {manifest['pair']!r}, not {pair!r}", _remake(pair, directory)
        )
    registered = pairs().get(pair)
    if registered is not None:
        expected = (registered.self_domain, registered.expert_domain)
        found = (manifest.get("self_domain"), manifest.get("expert_domain"))
        if found != expected:
            raise DatasetError(
                path,
                f"domains {found} do not match the registered pair's (self, expert) = {expected}",
                _remake(pair, directory),
            )


def _registered_shapes(domain: str, task: str, cache: dict[str, tuple[tuple[int, ...], ...]]) -> tuple | None:
    """(observation shape, action shape) of the registered domain now, or None if it is not registered."""
    if domain not in cache:
        if domain not in domains():
            return None
        env = get_domain(domain).make(task)
        cache[domain] = (env.observation_space.shape, env.action_space.shape)
        env.close()
    return cache[domain]


def _check_recorded(path: Path, entry: dict[str, Any], prefix: str, what: str, remedy: str) -> None:
    """Refuse ``path`` unless its size and SHA-256 are the ones the manifest recorded at make time. Nothing has parsed
    the file yet: hashing reads its bytes only, so a hostile file costs no more than its size on disk."""
    size, recorded = path.stat().st_size, entry[f"{prefix}bytes"]
    if size != recorded:
        problem = f"{what} is {size} bytes, the manifest says {recorded} (cut short or changed after it was made)"
        raise DatasetError(path, problem, remedy)
    if _sha256(path) != entry[f"{prefix}sha256"]:
        raise DatasetError(path, f"{what} was modified after it was made (checksum differs)", remedy)


def _read_metadata(path: Path, ds_id: str, entry: dict[str, Any], remedy: str) -> dict[str, Any]:
    """The Minari metadata of ``ds_id`` (its checksum matched), refused unless Minari reads it as make wrote it: both
    spaces recorded (without them Minari builds the environment ``env_spec`` names, any importable callable), HDF5
    data (the file checked) and the manifest's episode count (Minari allocates ``total_episodes`` indices first)."""
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as err:
        raise DatasetError(
            path, f"the metadata of dataset {ds_id} is unreadable ({type(err).__name__}: {err})", remedy
        ) from err
    if not isinstance(meta, dict):
        raise DatasetError(path, f"the metadata of dataset {ds_id} is not a JSON object", remedy)
    expected = {"data_format": "hdf5", "total_episodes": entry["episodes"]}
    for key in ("observation_space", "action_space"):
        if not isinstance(meta.get(key), str):
            raise DatasetError(path, f"the metadata of dataset {ds_id} records no {key}", remedy)
    for key, value in expected.items():
        if meta.get(key) != value:
            raise DatasetError(
                path, f"dataset {ds_id} metadata says {key}={meta.get(key)!r}, the manifest says {value!r}", remedy
            )
    return meta


_EPISODE_ARRAYS = ("observations", "actions", "rewards", "terminations", "truncations")  # what make writes an episode


def _layout_problem(f: Any, size: int) -> str | None:
    """What in the open HDF5 file ``f`` (of ``size`` bytes) is not the layout make writes, or None. Uses h5py's
    low-level API: opening every array through the high-level one would nearly double the time a set takes to load."""
    from h5py import h5d, h5g, h5l, h5o

    declared = 0
    for name in f.id:  # names as bytes
        group = h5o.open(f.id, name) if f.id.links.get_info(name).type == h5l.TYPE_HARD else None
        if not isinstance(group, h5g.GroupID):
            return f"/{name.decode(errors='replace')} is not an episode group"
        for key in group:
            path = f"/{name.decode(errors='replace')}/{key.decode(errors='replace')}"
            if path.rsplit("/", 1)[1] not in _EPISODE_ARRAYS or group.links.get_info(key).type != h5l.TYPE_HARD:
                return f"{path} is not one of an episode's arrays {list(_EPISODE_ARRAYS)}"
            array = h5o.open(group, key)
            plist = array.get_create_plist() if isinstance(array, h5d.DatasetID) else None
            if plist is None or plist.get_layout() == h5d.VIRTUAL or plist.get_external_count():
                return f"{path} is not an array stored in the file"
            declared += array.get_space().get_simple_extent_npoints() * array.get_type().get_size()
    if declared > size:
        return f"its arrays declare {declared} bytes, more than the file's {size} (space declared but never written)"
    return None


def _check_layout(h5: Path, ds_id: str, remedy: str) -> None:
    """Refuse an HDF5 file unless it holds episode groups of plain arrays (no links, no data kept elsewhere) whose
    declared sizes add up to no more than the file: Minari allocates each array in full, so chunks declared but never
    written, or one array linked from many episodes, would cost gigabytes for a file of kilobytes. Reads the arrays'
    headers only."""
    import h5py

    with h5py.File(h5, "r") as f:
        problem = _layout_problem(f, h5.stat().st_size)
    if problem:
        raise DatasetError(h5, f"dataset {ds_id} is not laid out as make writes it: {problem}", remedy)


def _checked_episode(
    raw: Any, index: int, spaces: tuple, info: dict[str, Any], ds_id: str, h5: Path, remedy: str
) -> Episode:
    """Episode ``index`` as loaded, refused unless its arrays are numbers of the stored spaces' shapes, finite and of
    magnitude at most :data:`MAX_ABS_VALUE` (a NaN or an overflow would otherwise be trained on)."""
    arrays = {field: np.asarray(getattr(raw, field)) for field in ("observations", "actions", "rewards")}
    steps = len(arrays["rewards"])  # Minari slices rewards, so they have a length
    if steps == 0:
        raise DatasetError(h5, f"dataset {ds_id} episode {index} has no steps", remedy)
    shapes = {"observations": (steps + 1, *spaces[0]), "actions": (steps, *spaces[1]), "rewards": (steps,)}
    for field, values in arrays.items():
        problem = value_problem(values, shapes[field])
        if problem:
            raise DatasetError(h5, f"dataset {ds_id} episode {index}: {field} {problem}", remedy)
    return Episode(*arrays.values(), bool(raw.terminations[-1]), info)


def _load_dataset(
    directory: Path, ds_id: str, entry: dict[str, Any], pair: str, shapes: dict[str, tuple]
) -> list[Episode]:
    """The episodes of one dataset. Each file is compared with the manifest's size and SHA-256 before anything parses
    it; what was loaded is then checked too (layout, counts, shapes, finite bounded values), since a manifest is
    rewritten as easily as the data by whoever made the set."""
    from minari.dataset.minari_dataset import MinariDataset

    remedy = _remake(pair, directory)
    data = directory / ds_id.rsplit("/", 1)[1] / "data"
    h5, meta_path = data / "main_data.hdf5", data / "metadata.json"
    _regular_file(h5, f"dataset {ds_id} listed in the manifest", remedy)
    _regular_file(meta_path, f"the metadata of dataset {ds_id}", remedy)
    _check_recorded(h5, entry, "", f"dataset {ds_id}", remedy)
    _check_recorded(meta_path, entry, "metadata_", f"the metadata of dataset {ds_id}", remedy)
    meta = _read_metadata(meta_path, ds_id, entry, remedy).get("dail")
    try:
        _check_layout(h5, ds_id, remedy)
        dataset = MinariDataset(data)
        raw = list(dataset.iterate_episodes())
    except DatasetError:
        raise
    except Exception as err:  # h5py/Minari errors of a file that is not what make writes
        raise DatasetError(h5, f"dataset {ds_id} is unreadable ({type(err).__name__}: {err})", remedy) from err
    if not isinstance(meta, dict):
        raise DatasetError(meta_path, f"dataset {ds_id} has no 'dail' metadata", remedy)
    for key in ("pair", "split", "task", "side", "domain"):
        if meta.get(key) != (pair if key == "pair" else entry[key]):
            raise DatasetError(
                meta_path,
                f"dataset {ds_id} metadata says {key}={meta.get(key)!r}, the manifest says "
                f"{pair if key == 'pair' else entry[key]!r}",
                remedy,
            )
    stored = (dataset.observation_space.shape, dataset.action_space.shape)
    registered = _registered_shapes(entry["domain"], entry["task"], shapes)
    if registered is not None and tuple(map(tuple, registered)) != tuple(map(tuple, stored)):
        raise DatasetError(
            meta_path,
            f"dataset {ds_id} has observation/action shapes {stored}, the registered domain {entry['domain']!r} "
            f"now has {registered}: its environment changed since the data was made",
            remedy,
        )
    steps = sum(len(e.rewards) for e in raw)
    if (len(raw), steps) != (entry["episodes"], entry["steps"]) or len(meta.get("episodes", ())) != len(raw):
        raise DatasetError(
            h5,
            f"dataset {ds_id} holds {len(raw)} episodes / {steps} steps, the manifest says "
            f"{entry['episodes']} / {entry['steps']} (episodes removed or file cut short)",
            remedy,
        )
    return [
        _checked_episode(e, i, stored, info, ds_id, h5, remedy)
        for i, (e, info) in enumerate(zip(raw, meta["episodes"]))
    ]


def load_task_set(pair: str | Pair, root: os.PathLike | str | None = None) -> TaskSet:
    """Load the task set of ``pair`` made by :func:`make_task_set`, checking it against its manifest.

    ``pair`` is a :class:`~gama.domains.Pair`, a pair name (looked up under ``root``, see :func:`datasets_root`)
    or the path of a task-set directory. Raises :class:`DatasetError` naming the file and the remedy when the set is
    missing, truncated, changed, or not the pair asked for.
    """
    if isinstance(pair, Pair):
        pair = pair.name
    if root is None and (os.sep in pair or Path(pair).is_dir()):  # a directory (pair names have no "/")
        directory = Path(pair).absolute()
        pair = read_manifest(directory, directory.name)["pair"]
    else:
        directory = task_set_dir(pair, root)
    manifest = read_manifest(directory, pair)
    _check_manifest(manifest, directory / MANIFEST, pair)
    splits: dict[str, dict[str, Demos]] = {split: {} for split in SPLITS}
    shapes: dict[str, tuple] = {}
    for split, key in zip(SPLITS, ("alignment_tasks", "target_tasks")):
        for task in manifest[key]:
            sides = []
            for side in SIDES:
                ds_id = dataset_id(pair, task, side)
                if ds_id not in manifest["datasets"]:
                    raise DatasetError(
                        directory / MANIFEST, f"manifest lists task {task!r} without {ds_id}", _remake(pair, directory)
                    )
                if manifest["datasets"][ds_id]["split"] != split:
                    raise DatasetError(
                        directory / MANIFEST,
                        f"manifest lists task {task!r} in {key}, but {ds_id} is in "
                        f"the {manifest['datasets'][ds_id]['split']} split",
                        _remake(pair, directory),
                    )
                sides.append(_load_dataset(directory, ds_id, manifest["datasets"][ds_id], pair, shapes))
            splits[split][task] = (sides[0], sides[1])
    return TaskSet(pair, splits["alignment"], splits["target"], manifest)


def local_task_sets(root: os.PathLike | str | None = None) -> list[Path]:
    """The task-set directories (complete ones: with a manifest) under ``root``."""
    base = datasets_root(root) / NAMESPACE
    if not base.is_dir():
        return []
    return sorted(d for d in base.iterdir() if not d.name.startswith(".") and (d / MANIFEST).is_file())


def summary(task_set: TaskSet) -> list[dict[str, Any]]:
    """One row per (split, task, side): episodes, transitions, length and effort ranges, decision periods,
    episodes that terminated before their length, mean return."""
    rows = []
    for split, demos in (("alignment", task_set.alignment), ("target", task_set.target)):
        for task, sides in demos.items():
            for side, eps in zip(SIDES, sides):
                lengths = [len(e) for e in eps]
                efforts = [e.info.get("effort", 1.0) for e in eps]
                rows.append(
                    {
                        "split": split,
                        "task": task,
                        "side": side,
                        "episodes": len(eps),
                        "transitions": sum(lengths),
                        "length": f"{min(lengths)}-{max(lengths)}",
                        "effort": f"{min(efforts):.2f}-{max(efforts):.2f}",
                        "holds": ",".join(str(k) for k in sorted({e.info.get("hold", 1) for e in eps})),
                        "ended_early": sum(e.terminated for e in eps),
                        "mean_return": float(np.mean([e.ret for e in eps])),
                    }
                )
    return rows
