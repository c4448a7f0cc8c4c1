"""What a task set on disk is named and what its manifest must hold: the format version, the Minari namespace,
the manifest's file name, the dataset ids it lists (:func:`dataset_id`), :class:`DatasetError`, and
:func:`read_manifest`, which checks the manifest's structure before anything trusts a field of it.

Apart from :mod:`gama.datasets` (making and loading) so that the maker and the loader's file checks
(:mod:`gama.dataset_checks`) share these without an import circle.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

from gama.demos import SIDES, SPLITS
from gama.domains import pairs

__all__ = [
    "FORMAT_VERSION",
    "NAMESPACE",
    "MANIFEST",
    "DatasetError",
    "file_safe",
    "file_safe_key",
    "dataset_id",
    "file_sha256",
    "remake_remedy",
    "check_regular_file",
    "read_manifest",
    "check_manifest",
]

FORMAT_VERSION = 1  # the generator's version: the "-v" suffix of every dataset id; bump when output changes
# (1: the manifest records each dataset's file sizes and the SHA-256 of its metadata.json)
NAMESPACE = "dail"
MANIFEST = "namespace_metadata.json"  # Minari's namespace metadata file doubles as the task-set manifest


class DatasetError(Exception):
    """A task set that is missing, damaged or not the one asked for; the message names the file and the fix."""

    def __init__(self, path: os.PathLike | str, problem: str, remedy: str) -> None:
        self.path = Path(path)
        super().__init__(f"{self.path}: {problem}. {remedy}")


def file_safe(name: str) -> str:
    """``name`` made file- and id-safe: every character outside ``[-_A-Za-z0-9]`` becomes ``_`` (ASCII only, so no
    letter a file system might normalise or fold survives). Not injective: :func:`gama.datasets.make_task_set`
    refuses collisions."""
    return re.sub(r"[^-_A-Za-z0-9]", "_", name)


def file_safe_key(name: str) -> str:
    """What two names must not share: their slug up to case, since macOS and Windows file systems ignore case."""
    return file_safe(name).casefold()


def dataset_id(pair: str, task: str, side: str) -> str:
    """The Minari dataset id of one side of one task, e.g. ``"dail/pen-pen/swingup-self-v0"``."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return f"{NAMESPACE}/{file_safe(pair)}/{file_safe(task)}-{side}-v{FORMAT_VERSION}"


def file_sha256(path: Path) -> str:
    """The SHA-256 of the file ``path``, as the manifest records it (read in blocks of 1 MiB)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _make_command(pair: str, directory: Path, force: bool) -> str:
    """The ``gama data make`` line that (re)makes the task set of ``pair`` in ``directory``."""
    root = f" --root {directory.parent.parent}" if directory.parent.name == NAMESPACE else ""
    return f"`gama data make {pair}{' --force' if force else ''}{root}`"


def remake_remedy(pair: str, directory: Path) -> str:
    """The fix of a damaged task set of ``pair`` in ``directory``: the command and the call that rebuild it."""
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
            raise DatasetError(
                path, f"the manifest has no field {where}{key!r} ({what})", remake_remedy(pair, path.parent)
            )
        if not valid(obj[key]):
            shown = json.dumps(obj[key])
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            raise DatasetError(
                path, f"the manifest's field {where}{key!r} is {shown}, not {what}", remake_remedy(pair, path.parent)
            )


def check_regular_file(path: Path, what: str, remedy: str) -> None:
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
        raise DatasetError(path, "is not a complete task set (no manifest)", remake_remedy(pair, directory))
    check_regular_file(path, "the manifest", remake_remedy(pair, directory))
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as err:
        raise DatasetError(
            path, f"unreadable manifest ({type(err).__name__}: {err})", remake_remedy(pair, directory)
        ) from err
    if not isinstance(manifest, dict):
        raise DatasetError(path, "not a task-set manifest (not a JSON object)", remake_remedy(pair, directory))
    version = manifest.get("format_version")
    # first: another version may have another structure. By type, too: JSON true and 1.0 equal 1 in Python.
    if type(version) is not int or version != FORMAT_VERSION:
        shown = str(version)
        shown = shown if len(shown) <= 60 and shown.isprintable() else json.dumps(version)[:57] + "..."
        raise DatasetError(
            path,
            f"made by generator version {shown}, this code reads version {FORMAT_VERSION}",
            remake_remedy(pair, directory),
        )
    _check_fields(manifest, _MANIFEST_FIELDS, "", path, pair)
    names = sorted(set(manifest["alignment_tasks"] + manifest["target_tasks"]))  # one in both splits: refused later
    keys = {file_safe_key(task) for task in names}
    if "" in keys or len(keys) != len(names):  # make refuses such names (_pair_tasks); an edited manifest may not
        raise DatasetError(
            path,
            f"task names {json.dumps(names)[:80]} collide once made file-safe (characters outside "
            "[-_A-Za-z0-9] become '_', case is ignored): two tasks would read one dataset",
            remake_remedy(pair, directory),
        )
    for ds_id, entry in manifest["datasets"].items():
        if not isinstance(entry, dict):
            raise DatasetError(
                path,
                f"the manifest's entry for {ds_id!r} is {json.dumps(entry)[:60]}, not an object",
                remake_remedy(pair, directory),
            )
        _check_fields(entry, _ENTRY_FIELDS, f"datasets[{ds_id!r}].", path, pair)
    return manifest


def check_manifest(manifest: dict[str, Any], path: Path, pair: str) -> None:
    directory = path.parent
    if manifest["pair"] != pair:
        raise DatasetError(
            path, f"holds the task set of pair {manifest['pair']!r}, not {pair!r}", remake_remedy(pair, directory)
        )
    registered = pairs().get(pair)
    if registered is not None:
        expected = (registered.self_domain, registered.expert_domain)
        found = (manifest.get("self_domain"), manifest.get("expert_domain"))
        if found != expected:
            raise DatasetError(
                path,
                f"domains {found} do not match the registered pair's (self, expert) = {expected}",
                remake_remedy(pair, directory),
            )
