"""`FiniteMDP`: the small, immutable data type every algorithm in `alignability` works on.

A finite MDP with deterministic dynamics, as in the paper's setup section: states ``0..S-1``,
actions ``0..A-1`` (every state has the same ``A`` actions), ``transitions[s][a]`` the next state,
``rewards[s][a]`` and ``initial[s]`` exact rationals, and a discount ``gamma`` in (0, 1).
"""

from __future__ import annotations

import json
import math
import os
import stat
import unicodedata
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar

import networkx as nx
import numpy as np

from .rationals import fraction_to_json, short_str, shown, to_fraction

__all__ = ["FiniteMDP", "InvalidMDP", "load", "dump", "write_text_atomically"]

DICT_KEYS = ("transitions", "rewards", "initial", "gamma")
OPTIONAL_KEYS = ("states", "actions")
# Unicode categories refused in names: control characters (NUL, tab, newline...), lone surrogates (not
# encodable as UTF-8) and line/paragraph separators; each would break a one-line table cell.
BAD_NAME_CATEGORIES = ("Cc", "Cs", "Zl", "Zp")
# Invisible format characters refused in names: bidi embeddings, overrides and isolates (U+202A-U+202E,
# U+2066-U+2069) and marks (U+200E, U+200F, U+061C) reorder the text around them, and zero-width spaces and
# joiners (U+200B-U+200D, U+2060, U+FEFF) make two names that print alike differ.
BAD_NAME_CHARS = frozenset(
    "\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069\u200e\u200f\u061c\u200b\u200c\u200d\u2060\ufeff"
)
MAX_NAME_LENGTH = 200  # characters: names are labels in one-line tables and messages, which quote them whole


T = TypeVar("T")


class InvalidMDP(ValueError):
    """Raised for malformed MDP input; the message names the field, the index and the fix."""


def _table(value: Any, field: str) -> list[list[Any]]:
    """A rectangular, non-empty S x A table (list of rows)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidMDP(f"{field}: expected a list of rows (one per state), got {type(value).__name__}")
    if len(value) == 0:
        raise InvalidMDP(f"{field}: is empty; an MDP needs at least one state with at least one action")
    rows = []
    for s, row in enumerate(value):
        if isinstance(row, np.ndarray):
            row = row.tolist()
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence):
            raise InvalidMDP(f"{field}[{s}]: expected a list with one entry per action, got {shown(row)}")
        rows.append(list(row))
    width = len(rows[0])
    if width == 0:
        raise InvalidMDP(f"{field}[0]: has no actions; every state needs at least one action")
    for s, row in enumerate(rows):
        if len(row) != width:
            raise InvalidMDP(
                f"{field}[{s}]: has {len(row)} actions but {field}[0] has {width}; "
                "every state must list the same actions (repeat a self-loop to pad)"
            )
    return rows


def _names(value: Any, count: int, field: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidMDP(f"{field}: expected a list of {count} names, got {type(value).__name__}")
    names = tuple(value)
    for i, name in enumerate(names):
        if not isinstance(name, str):
            raise InvalidMDP(f"{field}[{i}]: {shown(name)} is not a string; names are strings")
        if not name:
            raise InvalidMDP(f"{field}[{i}]: is empty; give every name at least one character")
        if len(name) > MAX_NAME_LENGTH:
            raise InvalidMDP(
                f"{field}[{i}]: {shown(name[:MAX_NAME_LENGTH])}... is {len(name)} characters long; "
                f"names are at most {MAX_NAME_LENGTH}"
            )
        bad = next((c for c in name if unicodedata.category(c) in BAD_NAME_CATEGORIES), None)
        if bad is not None:
            raise InvalidMDP(
                f"{field}[{i}]: {shown(name)} contains {bad!r} (a control character, line break or lone "
                "surrogate); a name is one line of printable text"
            )
        bad = next((c for c in name if c in BAD_NAME_CHARS), None)
        if bad is not None:
            raise InvalidMDP(
                f"{field}[{i}]: {shown(name)} contains {ascii(bad)} (a bidi control or zero-width character, "
                "which hides or reorders text); a name is one line of visible text"
            )
        if name.isspace():
            raise InvalidMDP(f"{field}[{i}]: {shown(name)} is only whitespace; give every name a visible character")
    if len(names) != count:
        raise InvalidMDP(f"{field}: has {len(names)} names but the MDP has {count}; give one name each")
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        key = unicodedata.normalize("NFC", name)  # names that differ only in how an accent is encoded look alike
        if key in seen:
            j = seen[key]
            how = "" if names[j] == name else ", equal after Unicode NFC normalisation"
            raise InvalidMDP(
                f"{field}[{i}]: duplicate name {shown(name)} (also at index {j}{how}); names must be unique"
            )
        seen[key] = i
    return names


@dataclass(frozen=True, init=False)
class FiniteMDP:
    """A finite MDP with deterministic dynamics; immutable, validated, exact.

    Args:
        transitions: ``transitions[s][a]`` is the state reached from ``s`` under ``a`` (an int).
        rewards: ``rewards[s][a]``, an exact rational (int, Fraction, ``"3/10"``; a float is
            taken at its exact binary value).
        initial: ``initial[s]``, the initial distribution: non-negative rationals summing to 1.
        gamma: the discount factor, a rational in (0, 1).
        state_names, action_names: optional unique labels, used in tables and pictures.
    """

    transitions: tuple[tuple[int, ...], ...]
    rewards: tuple[tuple[Fraction, ...], ...]
    initial: tuple[Fraction, ...]
    gamma: Fraction
    state_names: tuple[str, ...] | None
    action_names: tuple[str, ...] | None

    def __init__(
        self,
        transitions: Sequence[Sequence[int]],
        rewards: Sequence[Sequence[Any]],
        initial: Sequence[Any],
        gamma: Any,
        state_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
    ) -> None:
        trans_rows = _table(transitions, "transitions")
        n_states, n_actions = len(trans_rows), len(trans_rows[0])
        trans: list[tuple[int, ...]] = []
        for s, row in enumerate(trans_rows):
            out = []
            for a, nxt in enumerate(row):
                if isinstance(nxt, (bool, float)) or not isinstance(nxt, (int, np.integer)):
                    raise InvalidMDP(f"transitions[{s}][{a}]: {shown(nxt)} is not a state index; write an int")
                if not 0 <= int(nxt) < n_states:
                    raise InvalidMDP(
                        f"transitions[{s}][{a}]: next state {short_str(Fraction(int(nxt)))} is out of range; "
                        f"states are 0..{n_states - 1}"
                    )
                out.append(int(nxt))
            trans.append(tuple(out))

        reward_rows = _table(rewards, "rewards")
        if (len(reward_rows), len(reward_rows[0])) != (n_states, n_actions):
            raise InvalidMDP(
                f"rewards: shape {len(reward_rows)}x{len(reward_rows[0])} does not match transitions "
                f"{n_states}x{n_actions}; give one reward per (state, action)"
            )
        rew = tuple(
            tuple(to_fraction(r, f"rewards[{s}][{a}]", InvalidMDP) for a, r in enumerate(row))
            for s, row in enumerate(reward_rows)
        )

        if isinstance(initial, np.ndarray):
            initial = initial.tolist()
        if isinstance(initial, (str, bytes)) or not isinstance(initial, Sequence):
            raise InvalidMDP(f"initial: expected a list of {n_states} probabilities, got {type(initial).__name__}")
        if len(initial) != n_states:
            raise InvalidMDP(f"initial: has {len(initial)} entries but there are {n_states} states; give one each")
        init = tuple(to_fraction(p, f"initial[{s}]", InvalidMDP) for s, p in enumerate(initial))
        for s, p in enumerate(init):
            if p < 0:
                raise InvalidMDP(f"initial[{s}]: {short_str(p)} is negative; probabilities must be >= 0")
        if sum(init) != 1:
            raise InvalidMDP(
                f"initial: sums to {short_str(sum(init))}, not 1; normalise it (exactly, e.g. '1/3' not 0.333)"
            )

        disc = to_fraction(gamma, "gamma", InvalidMDP)
        if not 0 < disc < 1:
            raise InvalidMDP(f"gamma: {short_str(disc)} is outside (0, 1); use a discount such as '9/10'")

        object.__setattr__(self, "transitions", tuple(trans))
        object.__setattr__(self, "rewards", rew)
        object.__setattr__(self, "initial", init)
        object.__setattr__(self, "gamma", disc)
        object.__setattr__(self, "state_names", _names(state_names, n_states, "states"))
        object.__setattr__(self, "action_names", _names(action_names, n_actions, "actions"))

    # -- sizes and views -------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.transitions)

    @property
    def n_actions(self) -> int:
        return len(self.transitions[0])

    @cached_property
    def next_state(self) -> np.ndarray:
        """``transitions`` as a read-only int array of shape (S, A), for vectorised code."""
        arr = np.array(self.transitions, dtype=np.int64)
        arr.setflags(write=False)
        return arr

    def state_label(self, s: int) -> str:
        return self.state_names[s] if self.state_names else str(s)

    def action_label(self, a: int) -> str:
        return self.action_names[a] if self.action_names else str(a)

    def memo(self, key: Hashable, compute: Callable[[], T]) -> T:
        """The fact ``key`` derived from this (immutable) MDP, computed once by ``compute``: the one cache that
        every module (solving, reductions, the theorems' chain quantities) keeps on an MDP."""
        table = self.__dict__.setdefault("_memo", {})
        if key not in table:
            table[key] = compute()
        return table[key]

    def __repr__(self) -> str:
        return f"FiniteMDP(n_states={self.n_states}, n_actions={self.n_actions}, gamma={short_str(self.gamma)})"

    # -- dict / JSON -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dict: rationals as ints or exact ``"p/q"`` strings (any size, see ``fraction_to_json``)."""
        d: dict[str, Any] = {
            "transitions": [list(row) for row in self.transitions],
            "rewards": [[fraction_to_json(r) for r in row] for row in self.rewards],
            "initial": [fraction_to_json(p) for p in self.initial],
            "gamma": fraction_to_json(self.gamma),
        }
        if self.state_names:
            d["states"] = list(self.state_names)
        if self.action_names:
            d["actions"] = list(self.action_names)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FiniteMDP:
        """Build from a dict with exactly the keys of :meth:`to_dict` (``states``/``actions`` optional)."""
        if not isinstance(d, Mapping):
            raise InvalidMDP(f"expected a JSON object with keys {', '.join(DICT_KEYS)}, got {type(d).__name__}")
        missing = [k for k in DICT_KEYS if k not in d]
        if missing:
            raise InvalidMDP(f"missing key(s) {', '.join(missing)}; an MDP needs {', '.join(DICT_KEYS)}")
        unknown = sorted(map(shown, set(d) - set(DICT_KEYS) - set(OPTIONAL_KEYS)))
        if unknown:
            raise InvalidMDP(f"unknown key(s) {', '.join(unknown)}; allowed: {', '.join(DICT_KEYS + OPTIONAL_KEYS)}")
        return cls(d["transitions"], d["rewards"], d["initial"], d["gamma"], d.get("states"), d.get("actions"))

    # -- networkx --------------------------------------------------------------------------------
    def to_networkx(self) -> nx.MultiDiGraph:
        """States as nodes (attrs ``name``, ``initial``), one edge per action keyed by its index
        (attrs ``action``, ``label``, ``reward``); the graph carries ``gamma``."""
        g = nx.MultiDiGraph(gamma=self.gamma, actions=self.action_names)
        for s in range(self.n_states):
            g.add_node(s, name=self.state_label(s), initial=self.initial[s])
        for s, row in enumerate(self.transitions):
            for a, nxt in enumerate(row):
                g.add_edge(s, nxt, key=a, action=a, label=self.action_label(a), reward=self.rewards[s][a])
        return g

    @classmethod
    def from_networkx(cls, g: nx.MultiDiGraph, gamma: Any | None = None) -> FiniteMDP:
        """Inverse of :meth:`to_networkx`: nodes ``0..S-1`` with attr ``initial``; every node has one
        out-edge per action with attrs ``action`` (index) and ``reward``. ``gamma`` defaults to the
        graph attribute."""
        nodes = list(range(g.number_of_nodes()))
        if set(g.nodes) != set(nodes):
            raise InvalidMDP(
                "graph nodes: must be the integers 0..S-1; relabel with nx.convert_node_labels_to_integers"
            )
        gamma = g.graph.get("gamma") if gamma is None else gamma
        if gamma is None:
            raise InvalidMDP("gamma: the graph has no 'gamma' attribute; pass gamma=...")
        transitions: list[dict[int, int]] = [{} for _ in nodes]
        rewards: list[dict[int, Any]] = [{} for _ in nodes]
        for u, v, data in g.edges(data=True):
            if "action" not in data or "reward" not in data:
                raise InvalidMDP(f"graph edge {u}->{v}: needs attributes 'action' (index) and 'reward'")
            a = data["action"]
            if isinstance(a, bool) or not isinstance(a, (int, np.integer)):
                raise InvalidMDP(f"graph edge {u}->{v}: action {shown(a)} is not an action index; write an int")
            if a in transitions[u]:
                raise InvalidMDP(
                    f"graph edge {u}->{v}: action {a} leaves state {u} twice; dynamics must be deterministic"
                )
            transitions[u][a] = v
            rewards[u][a] = data["reward"]
        n_actions = max((len(t) for t in transitions), default=0)
        for s, t in enumerate(transitions):
            if sorted(t) != list(range(n_actions)):
                raise InvalidMDP(f"graph node {s}: has actions {sorted(t)}, expected 0..{n_actions - 1}")
        initial = [g.nodes[s].get("initial", 0) for s in nodes]
        names = [g.nodes[s].get("name", str(s)) for s in nodes]
        default = names == [str(s) for s in nodes]  # to_networkx labels unnamed states by index
        return cls(
            [[t[a] for a in range(n_actions)] for t in transitions],
            [[r[a] for a in range(n_actions)] for r in rewards],
            initial,
            gamma,
            None if default else names,
            g.graph.get("actions"),
        )


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object's dict, refusing a repeated key (``json`` would silently keep the last value)."""
    d: dict[str, Any] = {}
    for key, value in pairs:
        if key in d:
            raise InvalidMDP(f"duplicate key {shown(key)} in a JSON object; give each key once")
        d[key] = value
    return d


def _json_int(text: str) -> int:
    """A JSON integer literal, within the same digit bound as every other number (``MAX_DIGITS``)."""
    return to_fraction(text, "a JSON integer", InvalidMDP).numerator


def _json_float(text: str) -> float:
    """A JSON number with a fraction or exponent: a float, refused where the float would not be its value."""
    value = float(text)
    if not math.isfinite(value):
        how = "overflows"
    elif value == 0 and any(c in "123456789" for c in text.lower().partition("e")[0]):
        how = "underflows to 0"
    else:
        return value
    raise InvalidMDP(
        f'the JSON number {text:.40} {how} as a float; write it as a string, e.g. "{text:.40}", for its exact value'
    )


def load(path: str | os.PathLike[str]) -> FiniteMDP:
    """Read a FiniteMDP from a JSON file (format: :meth:`FiniteMDP.to_dict`).

    Stricter than ``json.loads``: a repeated key, a float literal that overflows or underflows, and an
    integer literal past ``MAX_DIGITS`` digits are refused (as ``InvalidMDP``), not silently changed.
    """
    path = Path(path)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block the read, a device never end it
            raise InvalidMDP(f"{path}: not a regular file (a directory, a FIFO or a device); give a JSON file")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidMDP(f"{path}: no such file") from None
    except OSError as err:
        raise InvalidMDP(f"{path}: cannot be read ({err.strerror or err}); give a readable JSON file") from None
    except UnicodeDecodeError:
        raise InvalidMDP(f"{path}: is not UTF-8 text; an MDP file is JSON") from None
    try:
        data = json.loads(text, object_pairs_hook=_unique_keys, parse_int=_json_int, parse_float=_json_float)
    except InvalidMDP as err:
        raise InvalidMDP(f"{path}: {err}") from None
    except json.JSONDecodeError as err:
        raise InvalidMDP(f"{path}: not valid JSON ({err.msg} at line {err.lineno}, column {err.colno})") from None
    except RecursionError:
        raise InvalidMDP(f"{path}: JSON nested too deeply; an MDP file nests lists at most two deep") from None
    try:
        return FiniteMDP.from_dict(data)
    except InvalidMDP as err:
        raise InvalidMDP(f"{path}: {err}") from None


def write_text_atomically(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file renamed into place). The temporary file is made new,
    never opened through a link (a leftover of its name, a planted link included, is removed first), and the rename
    replaces ``path`` itself: no write follows a symbolic link."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.unlink(missing_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        with os.fdopen(fd, "w") as file:
            file.write(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def dump(mdp: FiniteMDP, path: str | os.PathLike[str]) -> None:
    """Write ``mdp`` to a JSON file with :func:`write_text_atomically` (no write follows a symbolic link)."""
    write_text_atomically(path, json.dumps(mdp.to_dict(), indent=1) + "\n")
