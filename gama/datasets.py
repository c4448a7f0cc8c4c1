"""Task sets on disk, as Minari datasets: making them with the demonstrator (:mod:`gama.demos`) and loading them
back checked.

A task set is one Minari namespace ``dail/<pair>`` under the datasets root, with one Minari dataset per
(task, side) with id ``dail/<pair>/<task>-<self|expert>-v<FORMAT_VERSION>``; the namespace's
``namespace_metadata.json`` is the task set's manifest (counts and checksums), which :func:`load_task_set`
checks before trusting a file. The manifest's schema and names are :mod:`gama.dataset_manifest`; the checks of
each dataset's files as loaded, :mod:`gama.dataset_checks`.
"""

from __future__ import annotations

import json
import math
import os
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

from gama.dataset_checks import load_dataset
from gama.dataset_manifest import (
    FORMAT_VERSION,
    MANIFEST,
    NAMESPACE,
    DatasetError,
    check_manifest,
    dataset_id,
    file_safe,
    file_safe_key,
    file_sha256,
    read_manifest,
    remake_remedy,
)
from gama.demos import (
    ALIGNMENT_VARIATION,
    SIDES,
    SPLITS,
    TARGET_VARIATION,
    Demos,
    Episode,
    TaskSet,
    Variation,
    demonstrate,
    variation_for,
)
from gama.domains import Domain, Pair, get_pair, pairs
from gama.rundir import atomic_write

__all__ = [
    "DEFAULT_EPISODES",
    "FULL_TRANSITIONS",
    "datasets_root",
    "task_set_dir",
    "episodes_for_transitions",
    "make_task_set",
    "load_task_set",
    "local_task_sets",
    "summary",
]

DEFAULT_EPISODES = 10  # per task and side: a quick task set (a few thousand transitions for pendulum)
FULL_TRANSITIONS = 100_000  # per domain in the alignment set, as in the released code


def datasets_root(root: os.PathLike | str | None = None) -> Path:
    """``root`` if given, else ``$MINARI_DATASETS_PATH`` if set, else ``./datasets``, made absolute against the
    current directory (Minari 0.5 doubles a relative dataset path, so nothing below may see one)."""
    chosen = root if root is not None else os.environ.get("MINARI_DATASETS_PATH") or "datasets"
    return Path(chosen).expanduser().absolute()


def task_set_dir(pair: str, root: os.PathLike | str | None = None) -> Path:
    """Where the task set of ``pair`` lives: the Minari namespace directory ``<root>/dail/<pair>``."""
    return datasets_root(root) / NAMESPACE / file_safe(pair)


def _pair_tasks(pair: Pair) -> tuple[Domain, Domain, list[str], list[str]]:
    x, y = pair.domains
    alignment = [t for t in x.alignment_tasks if t in y.alignment_tasks]
    target = [t for t in x.target_tasks if t in y.target_tasks]
    if not alignment:
        raise ValueError(
            f"pair {pair.name!r}: domains {x.name!r} and {y.name!r} share no alignment task name "
            f"({list(x.alignment_tasks)} vs {list(y.alignment_tasks)})"
        )
    slugs = [file_safe_key(t) for t in alignment + target]
    if "" in slugs or len(set(slugs)) != len(slugs):
        raise ValueError(
            f"pair {pair.name!r}: task names {alignment + target} collide once made file-safe (characters outside "
            "[-_A-Za-z0-9] become '_', case is ignored) or one is empty; rename the tasks"
        )
    key = file_safe_key(pair.name)
    others = sorted({q.name for q in pairs().values() if q.name != pair.name and file_safe_key(q.name) == key})
    if not file_safe(pair.name) or others:
        raise ValueError(
            f"pair {pair.name!r} would share its task-set directory {file_safe(pair.name)!r} with pairs {others} "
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


def _recorded(path: Path, prefix: str) -> dict[str, Any]:
    """The size and SHA-256 of ``path`` as the manifest records them: ``<prefix>bytes`` and ``<prefix>sha256``."""
    return {f"{prefix}bytes": path.stat().st_size, f"{prefix}sha256": file_sha256(path)}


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
    check_manifest(manifest, directory / MANIFEST, pair)
    splits: dict[str, dict[str, Demos]] = {split: {} for split in SPLITS}
    shapes: dict[str, tuple] = {}
    for split, key in zip(SPLITS, ("alignment_tasks", "target_tasks")):
        for task in manifest[key]:
            sides = []
            for side in SIDES:
                ds_id = dataset_id(pair, task, side)
                if ds_id not in manifest["datasets"]:
                    raise DatasetError(
                        directory / MANIFEST,
                        f"manifest lists task {task!r} without {ds_id}",
                        remake_remedy(pair, directory),
                    )
                if manifest["datasets"][ds_id]["split"] != split:
                    raise DatasetError(
                        directory / MANIFEST,
                        f"manifest lists task {task!r} in {key}, but {ds_id} is in "
                        f"the {manifest['datasets'][ds_id]['split']} split",
                        remake_remedy(pair, directory),
                    )
                sides.append(load_dataset(directory, ds_id, manifest["datasets"][ds_id], pair, shapes))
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
