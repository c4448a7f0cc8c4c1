"""Exact rationals from user input.

Every number in `alignability` is a :class:`fractions.Fraction`. Users may write ints, Fractions,
decimal or ratio strings (``"0.3"``, ``"3/10"``) or floats; a float is taken at its *exact binary
value* (``0.1`` becomes ``3602879701896397/36028797018963968``), so write ``"0.1"`` when you mean
one tenth.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from fractions import Fraction

__all__ = ["to_fraction", "fraction_to_json"]


def to_fraction(value: object, where: str, error: type[Exception] = ValueError) -> Fraction:
    """Convert ``value`` to an exact Fraction; raise ``error`` naming ``where`` on bad input."""
    if isinstance(value, bool):
        raise error(f"{where}: got the boolean {value!r}; write a number such as 1, '3/10' or '0.5'")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, numbers.Rational):
        return Fraction(int(value.numerator), int(value.denominator))
    if isinstance(value, numbers.Real):
        as_float = float(value)
        if not math.isfinite(as_float):
            raise error(f"{where}: got {value!r}; rewards and probabilities must be finite numbers")
        return Fraction(as_float)
    if isinstance(value, str):
        try:
            return Fraction(value.strip())
        except (ValueError, ZeroDivisionError):
            raise error(
                f"{where}: cannot read {value!r} as a rational; write an integer, a decimal like '0.3' "
                "or a ratio like '3/10'"
            ) from None
    raise error(f"{where}: got {type(value).__name__} {value!r}; expected an int, Fraction, str or float")


def fraction_to_json(value: Fraction) -> int | str:
    """An int when whole, else the string ``"p/q"``: exact and readable in JSON."""
    return value.numerator if value.denominator == 1 else f"{value.numerator}/{value.denominator}"


def to_distribution(values: Sequence[object], where: str, error: type[Exception] = ValueError) -> tuple[Fraction, ...]:
    """Exact probabilities from ``values``; raise ``error`` naming ``where`` unless they are >= 0 and sum to 1."""
    probs = tuple(to_fraction(p, f"{where}[{i}]", error) for i, p in enumerate(values))
    if any(p < 0 for p in probs) or sum(probs) != 1:
        raise error(
            f"{where}: is not a distribution (sum {sum(probs)}, smallest entry {min(probs, default=0)}); "
            "use entries >= 0 summing to 1"
        )
    return probs

