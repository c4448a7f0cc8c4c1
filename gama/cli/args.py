"""What the ``gama`` sub-commands' parsers share: value types that refuse a bad value in one line, and ``--root``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

__all__ = ["at_least", "sizes", "root_argument", "grid_arguments"]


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


def root_argument(parser: argparse.ArgumentParser, old_name: bool = False) -> None:
    """``--root``, the datasets root, as every command names it; ``old_name`` also accepts ``--data``, its name
    on ``gama align`` and ``gama evaluate`` before, hidden from ``--help``."""
    parser.add_argument("--root", type=Path, default=None,
                        help="datasets root (default: $MINARI_DATASETS_PATH, else ./datasets)")  # fmt: skip
    if old_name:
        parser.add_argument("--data", dest="root", type=Path, help=argparse.SUPPRESS)


def grid_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--address``, for a command that runs a grid of fits (:func:`gama.grid.run_grid`)."""
    parser.add_argument("--workers", type=at_least(1), default=1,
                        help="fit this many jobs at a time, on Ray when it is installed (pip install -e "
                        "'.[cluster]'), else on a local process pool; the numbers do not depend on it (default 1: "
                        "in this process)")  # fmt: skip
    parser.add_argument("--address", default=None, metavar="HOST:PORT",
                        help="run the jobs on the Ray cluster at this address instead of a local one")  # fmt: skip
