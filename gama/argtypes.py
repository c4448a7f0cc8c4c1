"""argparse value types shared by the ``gama`` sub-commands: a bad value is refused by the parser, in one line."""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["at_least", "sizes"]


def at_least(low: int) -> Callable[[str], int]:
    """An integer flag's type that refuses values below ``low`` (``at_least(1)`` for counts that cannot be 0)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def sizes(text: str) -> tuple[int, ...]:
    """Comma-separated layer sizes, e.g. ``200,200``."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer sizes like 200,200, got {text!r}") from None
    if any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"layer sizes must be >= 1, got {text!r}")
    return values
