"""What the ``gama`` sub-commands' parsers share: value types that refuse a bad value in one line, and ``--root``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from gama.config import GamaConfig
from gama.errors import UsageError
from gama.jobs import ENGINES, Backend

__all__ = [
    "at_least",
    "sizes",
    "root_argument",
    "show_progress",
    "grid_arguments",
    "grid_backend",
    "gama_arguments",
    "with_gama_overrides",
]

Grid = TypeVar("Grid")  # a grid's frozen config dataclass with a ``gama`` dict of GamaConfig overrides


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


def root_argument(parser: argparse.ArgumentParser) -> None:
    """``--root``, the datasets root, as every command names it."""
    parser.add_argument(
        "--root", type=Path, default=None, help="datasets root (default: $MINARI_DATASETS_PATH, else ./datasets)"
    )


def device_argument(parser: argparse.ArgumentParser) -> None:
    """``--device``, for a command that trains (:func:`gama.devices.resolve_device` reads it)."""
    parser.add_argument(
        "--device",
        default=None,
        metavar="DEVICE",
        help="where torch trains: cpu, cuda or cuda:N (default: cuda if torch sees a GPU, else cpu); on the CPU "
        "the numbers are the same as ever, on a GPU equal to float rounding; not a setting: a results or run "
        "directory may be resumed on another device",
    )


def show_progress(args: argparse.Namespace) -> bool:
    """Whether a command draws progress bars: not with ``--no-progress``, and only where stderr is a terminal (a
    redirected stream, a log file, gets none)."""
    return not args.no_progress and sys.stderr.isatty()


def grid_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--engine``, ``--address`` and ``--connect-timeout``, for a command that runs a grid of fits
    (:class:`gama.jobs.Backend`); :func:`grid_backend` reads them."""
    parser.add_argument(
        "--workers",
        type=at_least(1),
        default=1,
        help="fit this many jobs at a time; the numbers do not depend on it (default 1: in this process)",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=None,
        help="where the workers run: pool, processes on this machine, or ray, a Ray cluster (pip install -e "
        "'.[cluster]'; a local one unless --address names one) (default: ray with --address, else pool)",
    )
    parser.add_argument(
        "--address", default=None, metavar="HOST:PORT", help="run the jobs on the running Ray cluster at this address"
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="give up on the Ray cluster if it has not answered within this many seconds (default 30)",
    )


def grid_backend(args: argparse.Namespace) -> Backend:
    """The :class:`Backend` that :func:`grid_arguments`' flags name, checked before any work is done: Ray missing,
    or nothing or no Ray cluster answering at ``--address``, is one line within ``--connect-timeout``."""
    backend = Backend(args.workers, args.engine, args.address, args.connect_timeout)
    backend.check()
    return backend


_GAMA_FIELDS = {f.name: f.default for f in dataclasses.fields(GamaConfig)}
_BOOLEANS = {"true": True, "on": True, "yes": True, "1": True, "false": False, "off": False, "no": False, "0": False}


def gama_override(text: str) -> tuple[str, Any]:
    """``FIELD=VALUE``, a :class:`GamaConfig` field and its value read as the field's type (a boolean as
    true/false, layer sizes as ``200,200``)."""
    name, sep, value = text.partition("=")
    if not sep or name not in _GAMA_FIELDS:
        raise argparse.ArgumentTypeError(
            f"expected FIELD=VALUE with FIELD one of GamaConfig's fields ({', '.join(_GAMA_FIELDS)}), got {text!r}"
        )
    default = _GAMA_FIELDS[name]
    try:
        if isinstance(default, bool):
            return name, _BOOLEANS[value.lower()]
        if isinstance(default, tuple):
            return name, sizes(value)
        return name, type(default)(value)
    except (KeyError, ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(
            f"{name} takes {type(default).__name__} values (default {default!r}), got {value!r}"
        ) from None


def gama_arguments(parser: argparse.ArgumentParser) -> None:
    """``--gama FIELD=VALUE ...``, for a command whose grid runs GAMA alignments."""
    parser.add_argument(
        "--gama",
        nargs="+",
        type=gama_override,
        default=[],
        metavar="FIELD=VALUE",
        help="GamaConfig fields for every GAMA alignment, over each pair's defaults (and --quick's), "
        "e.g. --gama align_patience=20; the fields are `gama align`'s flags (docs/gama.md). A results "
        "directory keeps one GamaConfig per pair: changing them needs another --out",
    )


def with_gama_overrides(config: Grid, overrides: list[tuple[str, Any]], pairs: Iterable[str]) -> Grid:
    """``config`` with ``--gama``'s fields over its own GAMA overrides, refused in one line if they make no valid
    :class:`GamaConfig` for one of ``pairs``."""
    try:
        merged = dataclasses.replace(config, gama={**config.gama, **dict(overrides)})
        for pair in pairs:
            GamaConfig.for_pair(pair, **merged.gama)
    except ValueError as err:
        raise UsageError(f"--gama: {err}") from None
    return merged
