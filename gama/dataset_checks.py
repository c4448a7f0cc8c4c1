"""The checks of one dataset of a task set as it is loaded: each file's size and SHA-256 against the manifest before
anything parses it, then its metadata, its HDF5 layout and every episode's arrays. A manifest is rewritten as
easily as the data, so what is loaded is checked too; :func:`load_dataset` is what
:func:`gama.datasets.load_task_set` calls for each dataset.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from gama.dataset_manifest import DatasetError, check_regular_file, file_sha256, remake_remedy
from gama.demos import Episode, value_problem
from gama.domains import domains, get_domain

__all__ = ["load_dataset"]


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
    if file_sha256(path) != entry[f"{prefix}sha256"]:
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


def load_dataset(
    directory: Path, ds_id: str, entry: dict[str, Any], pair: str, shapes: dict[str, tuple]
) -> list[Episode]:
    """The episodes of one dataset. Each file is compared with the manifest's size and SHA-256 before anything parses
    it; what was loaded is then checked too (layout, counts, shapes, finite bounded values), since a manifest is
    rewritten as easily as the data by whoever made the set."""
    from minari.dataset.minari_dataset import MinariDataset

    remedy = remake_remedy(pair, directory)
    data = directory / ds_id.rsplit("/", 1)[1] / "data"
    h5, meta_path = data / "main_data.hdf5", data / "metadata.json"
    check_regular_file(h5, f"dataset {ds_id} listed in the manifest", remedy)
    check_regular_file(meta_path, f"the metadata of dataset {ds_id}", remedy)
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
