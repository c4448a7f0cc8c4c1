"""Moved: :mod:`alignability.generators` (the name clashed with the repository's ``examples/`` folder). The old
names still work, with a warning."""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    import warnings

    from alignability import generators

    if name not in generators.__all__:
        raise AttributeError(f"module 'alignability.examples' has no attribute {name!r}")
    warnings.warn(f"alignability.examples.{name} moved: use alignability.generators.{name}", DeprecationWarning,
                  stacklevel=2)  # fmt: skip
    return getattr(generators, name)
