"""A pickle payload for the tests that plant one in a results directory: it creates a marker file when unpickled,
so a test shows that nothing ran by the marker's absence. No test unpickles it: :func:`live_payload` shows it is
live by reading its opcodes (:mod:`pickletools`)."""

from __future__ import annotations

import pickle
import pickletools
from pathlib import Path


class Payload:
    """What a planted pickle could run: here, create ``marker``."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return Path.touch, (self.marker,)


def live_payload(marker: Path) -> bytes:
    """The pickled :class:`Payload`, checked live by its opcodes: loading it would look up ``Path.touch`` and call it
    on ``marker``."""
    payload = pickle.dumps(Payload(marker), protocol=2)
    ops = [(op.name, arg) for op, arg, _ in pickletools.genops(payload)]
    assert ("GLOBAL", "pathlib Path") in ops and ("BINUNICODE", "touch") in ops and ("REDUCE", None) in ops
    assert ("BINUNICODE", str(marker)) in ops or ("BINUNICODE", marker.name) in ops
    return payload
