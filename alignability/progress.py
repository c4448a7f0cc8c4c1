"""Progress for exact work that may run long: a bar that appears only after a few seconds, only on a terminal.

The exact solver and the reduction search run in microseconds on almost every input (the tests make
millions of such calls), and for minutes on a few small files (a discount with thousands of digits, a
chain of 10^5 states, a search over thousands of actions). A tqdm bar costs about 80 microseconds to
create even when disabled, so :class:`Progress` counts without one and starts it only once the work has
run :data:`DELAY` seconds and stderr is a terminal. Ctrl-C stops the work at any point (the command
line prints one line and exits with 130).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType

from tqdm import tqdm

__all__ = ["DELAY", "Progress"]

DELAY = 2.0
"""Seconds of work before a bar appears."""


class Progress:
    """A count of work steps shown as a tqdm bar (``desc``, ``unit``; ``total`` if known) once the work has run
    :data:`DELAY` seconds, on a terminal only. Use as a context manager, which closes the bar."""

    def __init__(self, desc: str, unit: str = "step", total: int | None = None) -> None:
        self.desc, self.unit, self.total = desc, unit, total
        self.n = 0
        self._show_at = time.monotonic() + DELAY
        self._bar: tqdm | None = None

    def update(self, n: int = 1, **postfix: object) -> None:
        """Count ``n`` more steps; ``postfix`` (e.g. ``round=3``) is shown after the count."""
        self.n += n
        if self._bar is None:
            if time.monotonic() < self._show_at:
                return
            if not sys.stderr.isatty():
                self._show_at = float("inf")
                return
            self._bar = tqdm(
                desc=self.desc, unit=self.unit, total=self.total, initial=self.n, leave=False, postfix=postfix
            )
            return
        if postfix:
            self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(n)

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self._bar is not None:
            self._bar.close()
