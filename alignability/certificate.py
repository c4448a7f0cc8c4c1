"""Certificates of Theorems 1-2 over a range of small MDP pairs: the sweep as data, in parallel and resumable.

A :class:`Range` is every self MDP up to ``self_size`` (states, actions) against every expert MDP up to
``expert_size``, one per optimality structure (:mod:`alignability.small_mdps`; every reward set with two values and
every discount give these classes). :func:`certify` runs one unit per expert MDP
(:func:`alignability.sweep.expert_tallies` against every self MDP) in ``jobs`` processes. With a ``state`` folder
each finished unit is appended to ``<state>/units.jsonl`` (one JSON line, flushed to disk), so a killed sweep
continues where it stopped; the folder's ``range.json`` says which range it holds. Resuming trusts the folder's
counts (each line is checked for form, not recomputed): resume only a sweep of your own. The certificate lists the
range, the number of classes and a digest of them, the toolkit version, and per statement the cases, how many met
the hypotheses, how many conclusions held, the counterexamples and the first one found.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import stat
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from tqdm import tqdm

from .mdp import FiniteMDP, write_text_atomically
from .small_mdps import small_mdps
from .solve import optimal_actions
from .sweep import Tally, blocks, expert_tallies, merge
from .theorems import STATEMENTS, variants

__all__ = ["Range", "certify", "classes_digest", "InvalidState"]

UNITS = "units.jsonl"
RANGE = "range.json"


class InvalidState(ValueError):
    """A state folder that is not a sweep's, or of another range; the message names the file and the fix."""


@dataclass(frozen=True)
class Range:
    """Self MDPs up to ``self_size`` against expert MDPs up to ``expert_size``, each ``(states, actions)``."""

    self_size: tuple[int, int] = (2, 2)
    expert_size: tuple[int, int] = (2, 2)

    @property
    def name(self) -> str:
        (a, b), (c, d) = self.self_size, self.expert_size
        return f"self-{a}x{b}--expert-{c}x{d}"

    def mdps(self) -> tuple[list[FiniteMDP], list[FiniteMDP]]:
        """The self and the expert MDPs of the range."""
        selves = small_mdps(*self.self_size)
        return selves, (selves if self.expert_size == self.self_size else small_mdps(*self.expert_size))


def classes_digest(mdps: list[FiniteMDP]) -> str:
    """SHA-256 of the classes' canonical structures (transitions, optimal actions, start), in order."""
    rows = [[m.transitions, optimal_actions(m).astype(int).tolist(), m.initial.index(1)] for m in mdps]
    return hashlib.sha256(json.dumps(rows, separators=(",", ":")).encode()).hexdigest()


# -- units: one expert MDP each, possibly in worker processes ------------------------------------------
_WORKER: dict[str, Any] = {}


def _start_worker(sweep_range: Range, keep: int) -> None:
    selves, experts = sweep_range.mdps()
    _WORKER.update(blocks=blocks(selves), experts=experts, keep=keep)


def _unit(index: int) -> dict[str, Any]:
    tallies = expert_tallies(_WORKER["experts"][index], _WORKER["blocks"], keep=_WORKER["keep"])
    return {"expert": index, "tallies": {t: {n: asdict(v) for n, v in by.items()} for t, by in tallies.items()}}


def _units(sweep_range: Range, pending: list[int], jobs: int, keep: int) -> Iterator[dict[str, Any]]:
    if jobs == 1:
        _start_worker(sweep_range, keep)
        yield from map(_unit, pending)
        return
    with mp.get_context("spawn").Pool(jobs, _start_worker, (sweep_range, keep)) as pool:
        yield from pool.imap_unordered(_unit, pending)


# -- the state folder ---------------------------------------------------------------------------------
def _header(sweep_range: Range, selves: list[FiniteMDP], experts: list[FiniteMDP], keep: int) -> dict[str, Any]:
    return {
        "range": {"self": list(sweep_range.self_size), "expert": list(sweep_range.expert_size)},
        "self_classes": len(selves),
        "expert_classes": len(experts),
        "classes_digest": classes_digest(selves + experts),
        "keep": keep,
    }


def _parsed_unit(line: str, number: int, path: Path, n_experts: int) -> dict[str, Any] | None:
    """A unit line read back and checked; ``None`` if it is not JSON."""
    try:
        unit = json.loads(line)
    except json.JSONDecodeError:
        return None
    where = f"{path} line {number}"
    if not isinstance(unit, dict) or not isinstance(unit.get("expert"), int) or not 0 <= unit["expert"] < n_experts:
        raise InvalidState(f"{where}: not a unit of this sweep (expert index 0..{n_experts - 1}); delete the folder")
    tallies = unit.get("tallies")
    if not isinstance(tallies, dict) or set(tallies) != set(STATEMENTS):
        raise InvalidState(f"{where}: tallies must name {sorted(STATEMENTS)}; delete the folder to start over")
    for theorem, by_variant in tallies.items():
        if not isinstance(by_variant, dict) or set(by_variant) != set(variants(theorem)):
            raise InvalidState(f"{where}: {theorem} must list {sorted(variants(theorem))}; delete the folder")
        for name, counts in by_variant.items():
            ok = isinstance(counts, dict) and set(counts) == {"cases", "met", "held", "nontrivial", "counterexamples"}
            ok = ok and all(type(counts[k]) is int and counts[k] >= 0 for k in ("cases", "met", "held", "nontrivial"))
            ok = ok and isinstance(counts["counterexamples"], list)
            if not ok or not all(isinstance(c, dict) for c in counts["counterexamples"]):
                raise InvalidState(f"{where}: {theorem} [{name}] is not a tally of counts; delete the folder")
    return unit


def _open_state(folder: Path, header: dict[str, Any], n_experts: int) -> tuple[dict[int, dict[str, Any]], int]:
    """The units already finished in ``folder`` and a descriptor to append more (the folder is made if missing;
    links are refused, a last line cut off by a kill is dropped)."""
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise InvalidState(f"--state {folder}: not a folder (a link or a file); name a new or a sweep's folder")
    folder.mkdir(parents=True, exist_ok=True)
    range_path, units_path = folder / RANGE, folder / UNITS
    if range_path.exists():
        try:
            saved = json.loads(range_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InvalidState(f"{range_path}: unreadable ({error}); delete the folder to start over") from None
        if saved != header:
            raise InvalidState(f"{range_path}: this folder holds another sweep ({saved}); use a new --state folder")
    else:
        write_text_atomically(range_path, json.dumps(header) + "\n")
    done: dict[int, dict[str, Any]] = {}
    fd = os.open(units_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise InvalidState(f"{units_path}: not a regular file; delete it")
    with os.fdopen(os.dup(fd), "rb") as file:
        data = file.read()
    *finished, cut = data.split(b"\n")  # what follows the last newline was cut off by a kill mid-write
    for number, line in enumerate(finished, 1):
        unit = _parsed_unit(line.decode("utf-8", "replace"), number, units_path, n_experts)
        if unit is None:
            raise InvalidState(f"{units_path} line {number}: not JSON; delete the folder to start over")
        done[unit["expert"]] = unit
    os.ftruncate(fd, len(data) - len(cut))
    os.lseek(fd, 0, os.SEEK_END)
    return done, fd


def _keep_needed(unit: dict[str, Any], found: dict[tuple[str, str], list[int]], keep: int) -> None:
    """Drop the unit's counterexamples of a variant where ``keep`` are known from units of smaller index (the
    certificate keeps the first ones in expert order), so the state folder stays small."""
    index = unit["expert"]
    for theorem, by_variant in unit["tallies"].items():
        for name, counts in by_variant.items():
            if not counts["counterexamples"]:
                continue
            before = found.setdefault((theorem, name), [])
            if sum(1 for i in before if i < index) >= keep:
                counts["counterexamples"] = []
            else:
                before.append(index)


def _tallies(unit: dict[str, Any]) -> dict[str, dict[str, Tally]]:
    return {t: {n: Tally(**counts) for n, counts in by.items()} for t, by in unit["tallies"].items()}


def certify(
    sweep_range: Range = Range(),
    jobs: int = 1,
    state: str | os.PathLike[str] | None = None,
    keep: int = 1,
    progress: bool = False,
) -> dict[str, Any]:
    """Sweep ``sweep_range`` (module docstring) and return its certificate as JSON-ready data."""
    selves, experts = sweep_range.mdps()
    header = _header(sweep_range, selves, experts, keep)
    done, fd = _open_state(Path(state), header, len(experts)) if state is not None else ({}, None)
    pending = [i for i in range(len(experts)) if i not in done]
    found: dict[tuple[str, str], list[int]] = {}  # units whose counterexamples are kept, per variant
    for index in sorted(done):
        _keep_needed(done[index], found, keep)
    try:
        units = _units(sweep_range, pending, jobs, keep) if pending else iter(())
        for unit in tqdm(units, desc=sweep_range.name, total=len(experts), initial=len(done), disable=not progress):
            _keep_needed(unit, found, keep)
            done[unit["expert"]] = unit
            if fd is not None:
                os.write(fd, (json.dumps(unit, separators=(",", ":")) + "\n").encode())
                os.fsync(fd)
    finally:
        if fd is not None:
            os.close(fd)
    totals = merge([_tallies(done[i]) for i in range(len(experts))], keep)
    statements = {
        theorem: {
            name: {
                "statement": variant.statement,
                "hypotheses": list(variant.hypotheses),
                "conclusions": list(variant.conclusions),
                "cases": totals[theorem][name].cases,
                "met": totals[theorem][name].met,
                "held": totals[theorem][name].held,
                "counterexamples": totals[theorem][name].met - totals[theorem][name].held,
                "nontrivial": totals[theorem][name].nontrivial,
                "first_counterexamples": totals[theorem][name].counterexamples,
            }
            for name, variant in variants(theorem).items()
        }
        for theorem in STATEMENTS
    }
    return {**header, "pairs": len(selves) * len(experts), "toolkit_version": _version(), "statements": statements}


def _version() -> str:
    try:
        return metadata.version("dail-toolkit")
    except metadata.PackageNotFoundError:
        return "unknown"
