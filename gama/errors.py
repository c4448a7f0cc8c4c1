"""The errors a user can fix, which the command line prints as one line (exit status 2) instead of a traceback.

The library's own live beside what they guard: :class:`gama.dataset_manifest.DatasetError` (a missing or damaged
task set) and :class:`gama.rundir.CheckpointError` (a run directory that cannot be resumed or loaded).
"""

from __future__ import annotations

__all__ = ["UsageError", "UnknownName"]


class UsageError(ValueError):
    """A value the user gave (a flag, a setting) that cannot work; the message says which and what would."""


class UnknownName(KeyError):
    """An unknown pair, domain, task or method; the message lists the known ones."""

    def __str__(self) -> str:  # KeyError's own str() quotes the message
        return str(self.args[0])
