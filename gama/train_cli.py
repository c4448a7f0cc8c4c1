"""Moved: :func:`gama.evaluate.evaluate` (``gama.train_cli.evaluate`` still works, with a warning); the command
line is :mod:`gama.cli.train`."""

from __future__ import annotations

import warnings
from typing import Any


def __getattr__(name: str) -> Any:
    if name == "evaluate":
        warnings.warn("gama.train_cli.evaluate moved: use gama.evaluate.evaluate", DeprecationWarning, stacklevel=2)
        from gama.evaluate import evaluate

        return evaluate
    raise AttributeError(f"module 'gama.train_cli' has no attribute {name!r}")
