"""Exact rationals from user input, and back to text.

Every number in `alignability` is a :class:`fractions.Fraction`. Users may write ints, Fractions,
decimal or ratio strings (``"0.3"``, ``"3/10"``) or floats; a float is taken at its *exact binary
value* (``0.1`` becomes ``3602879701896397/36028797018963968``), so write ``"0.1"`` when you mean
one tenth.

Input comes from untrusted files, so the size of a number is bounded *before* it is expanded: a
numerator or denominator may have at most :data:`MAX_DIGITS` decimal digits (``"1e100000000"`` is
twelve bytes but would take minutes to expand). Strings follow a strict ASCII grammar (no full-width
digits, no ``_`` separators). Text output goes through :func:`exact_str` and :func:`approximate`,
which work for every accepted size (Python's ``str(int)`` refuses more than 4300 digits by default,
and ``float()`` overflows past 1e308).
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Sequence
from decimal import MAX_EMAX, MIN_EMIN, Context, Decimal, localcontext
from fractions import Fraction

__all__ = ["MAX_DIGITS", "to_fraction", "fraction_to_json", "exact_str", "approximate", "short_str", "shown"]

MAX_DIGITS = 10_000
"""The most decimal digits a numerator or a denominator may have (``"1e9999"`` and ``"1e-9999"`` are
accepted, ``"1e10000"`` is not). Every float is far inside it (at most 324 digits)."""

_TOO_BIG = 10**MAX_DIGITS
_JSON_INT_LIMIT = 10**640  # 640 digits: the smallest int-string limit Python allows; longer ints go as strings
_SPACE = "[ \t\n\r]*"
_RATIO = re.compile(f"{_SPACE}([+-]?)([0-9]+)/([0-9]+){_SPACE}")
_DECIMAL = re.compile(f"{_SPACE}([+-]?)(?=[0-9]|\\.[0-9])([0-9]*)(?:\\.([0-9]*))?(?:[eE]([+-]?[0-9]+))?{_SPACE}")


def _int(digits: str) -> int:
    """The int of an ASCII digit string of any length (``int()`` refuses over 4300 digits)."""
    return int(Decimal(digits))


def _parse(text: str) -> Fraction | None:
    """The value of ``text`` in the documented grammar; None when it does not match or is too big.

    The digit counts are read off the text first, so nothing past :data:`MAX_DIGITS` is ever expanded.
    """
    ratio = _RATIO.fullmatch(text)
    if ratio:
        sign, num, den = ratio[1], ratio[2].lstrip("0"), ratio[3].lstrip("0")
        if len(num) > MAX_DIGITS or len(den) > MAX_DIGITS:
            return None
        if not den:
            raise ZeroDivisionError
        return Fraction(_int(sign + (num or "0")), _int(den))
    decimal = _DECIMAL.fullmatch(text)
    if not decimal:
        raise ValueError(text)
    sign, whole, fraction, exponent = decimal[1], decimal[2], decimal[3] or "", decimal[4] or "0"
    mantissa = (whole + fraction).lstrip("0")
    if not mantissa:
        return Fraction(0)
    exponent_digits = exponent.lstrip("+-").lstrip("0")
    if len(exponent_digits) > len(str(MAX_DIGITS)) + 1:
        return None
    shift = int(exponent) - len(fraction)  # value = mantissa * 10**shift
    if len(mantissa) + max(shift, 0) > MAX_DIGITS or 1 + max(-shift, 0) > MAX_DIGITS:
        return None
    value = _int(sign + mantissa)
    return Fraction(value * 10**shift) if shift >= 0 else Fraction(value, 10**-shift)


def to_fraction(value: object, where: str, error: type[Exception] = ValueError) -> Fraction:
    """Convert ``value`` to an exact Fraction; raise ``error`` naming ``where`` on bad input."""
    if isinstance(value, bool):
        raise error(f"{where}: got the boolean {value!r}; write a number such as 1, '3/10' or '0.5'")
    if isinstance(value, str):
        try:
            result = _parse(value)
        except (ValueError, ZeroDivisionError):
            raise error(
                f"{where}: cannot read {value!r:.80} as a rational; write an integer, a decimal like '0.3' "
                "or a ratio like '3/10' (ASCII digits only)"
            ) from None
    elif isinstance(value, numbers.Rational):
        result = value if isinstance(value, Fraction) else Fraction(int(value.numerator), int(value.denominator))
    elif isinstance(value, numbers.Real):
        as_float = float(value)
        if not math.isfinite(as_float):
            raise error(f"{where}: got {value!r}; rewards and probabilities must be finite numbers")
        return Fraction(as_float)
    else:
        raise error(f"{where}: got {type(value).__name__} {shown(value)}; expected an int, Fraction, str or float")
    if result is None or abs(result.numerator) >= _TOO_BIG or result.denominator >= _TOO_BIG:
        raise error(
            f"{where}: {shown(value) if isinstance(value, str) else short_str(result)} has more than {MAX_DIGITS} "
            "digits in its numerator or denominator "
            f"(written out in full); numbers may have at most {MAX_DIGITS} digits each"
        )
    return result


def _digits(n: int) -> str:
    """``str(n)`` for an int of any size (``str`` refuses over 4300 digits by default)."""
    return str(n) if abs(n) < _JSON_INT_LIMIT else str(Decimal(n))


def exact_str(value: Fraction) -> str:
    """``"p/q"``, or ``"n"`` when whole: exact, for a value of any size."""
    num = _digits(value.numerator)
    return num if value.denominator == 1 else f"{num}/{_digits(value.denominator)}"


def fraction_to_json(value: Fraction) -> int | str:
    """An int when whole (and at most 640 digits, so any JSON reader in Python takes it), else the
    string ``"p/q"``: exact and readable in JSON."""
    if value.denominator == 1 and abs(value.numerator) < _JSON_INT_LIMIT:
        return value.numerator
    return exact_str(value)


def approximate(value: Fraction, digits: int = 6) -> str:
    """``value`` rounded to ``digits`` significant digits, printed like ``%g`` (``'0.333333'``,
    ``'1e+400'``); unlike ``float(value)`` it never overflows or underflows."""
    if value == 0:
        return "0"
    with localcontext(Context(prec=digits, Emax=MAX_EMAX, Emin=MIN_EMIN)):
        q = (Decimal(value.numerator) / Decimal(value.denominator)).normalize()
    exponent = q.adjusted()
    if -4 <= exponent < digits:
        return format(q, "f")
    sign, coefficient, _ = q.as_tuple()
    mantissa = "".join(map(str, coefficient))
    mantissa = mantissa[0] + (f".{mantissa[1:]}" if len(mantissa) > 1 else "")
    return f"{'-' if sign else ''}{mantissa}e{exponent:+03d}"


def short_str(value: Fraction, width: int = 100) -> str:
    """The exact value when it fits in ``width`` characters, else ``"~"`` and :func:`approximate`:
    for tables and messages, where a 10,000-digit number would bury the rest (``--json`` has it exact)."""
    if value.numerator.bit_length() + value.denominator.bit_length() <= 4 * width:
        text = exact_str(value)
        if len(text) <= width:
            return text
    return f"~{approximate(value)}"


def shown(value: object, width: int = 80) -> str:
    """``repr(value)`` cut to ``width`` characters, for messages about bad input; unlike ``repr`` it does
    not fail on an int past Python's 4300-digit conversion limit (or a list holding one)."""
    try:
        text = repr(value)
    except ValueError:
        text = f"<{type(value).__name__} too large to print>"
    return text[:width]


def to_distribution(values: Sequence[object], where: str, error: type[Exception] = ValueError) -> tuple[Fraction, ...]:
    """Exact probabilities from ``values``; raise ``error`` naming ``where`` unless they are >= 0 and sum to 1."""
    probs = tuple(to_fraction(p, f"{where}[{i}]", error) for i, p in enumerate(values))
    if any(p < 0 for p in probs) or sum(probs) != 1:
        raise error(
            f"{where}: is not a distribution (sum {short_str(sum(probs))}, smallest entry "
            f"{short_str(min(probs, default=Fraction(0)))}); use entries >= 0 summing to 1"
        )
    return probs
