"""A candidate MDP reduction ``(phi, psi)`` (paper, Definition 1) as data, and the validation of a map given by a
user: every entry an index of ``M_y``, one per state or action of ``M_x``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Reduction", "InvalidReduction", "validate_map"]


class Reduction(NamedTuple):
    """A candidate reduction: ``phi[s_x]`` a state of ``M_y``, ``psi[a_x]`` an action of ``M_y``."""

    phi: tuple[int, ...]
    psi: tuple[int, ...]


class InvalidReduction(ValueError):
    """Raised for a malformed map (wrong length, out-of-range entry); the message names the field."""


def validate_map(values: Sequence[int], size: int, target: int, field: str, what: str) -> tuple[int, ...]:
    """``values`` as a tuple of ints, or :class:`InvalidReduction` naming ``field`` and the fix."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence | np.ndarray):
        raise InvalidReduction(f"{field}: expected a list of {size} {what} indices, got {type(values).__name__}")
    if len(values) != size:
        raise InvalidReduction(
            f"{field}: has {len(values)} entries but M_x has {size} {what}s; give one {what} of M_y for each"
        )
    out = []
    for i, v in enumerate(values):
        if isinstance(v, (bool, float)) or not isinstance(v, (int, np.integer)):
            raise InvalidReduction(f"{field}[{i}]: {v!r} is not a {what} index; write an int")
        if not 0 <= int(v) < target:
            raise InvalidReduction(f"{field}[{i}]: {int(v)} is out of range; M_y has {what}s 0..{target - 1}")
        out.append(int(v))
    return tuple(out)
