"""Where torch trains: ``--device`` on every command that trains (GAMA, behavioural cloning, SAC and its
discriminators). The default is CUDA when torch sees a GPU and the CPU otherwise.

Every network is built on the CPU under its seed, as it always was, and then moved, so one code path serves both:
on the CPU nothing moves, and the numbers are bit-identical to a run that never heard of devices; on a GPU the
same updates run there, so its numbers agree with the CPU's to float rounding, not bit for bit. The device is not
one of a run's settings: a run directory records the one it trained on, and a resumed run may move.
"""

from __future__ import annotations

import re
from typing import Any

from gama.errors import UsageError

__all__ = ["resolve_device"]

_NAME = re.compile(r"cpu|cuda(:\d+)?")


def resolve_device(name: Any = None) -> Any:
    """The ``torch.device`` of ``name`` ("cpu", "cuda", "cuda:N", or a ``torch.device``; None: CUDA if torch sees
    one, else the CPU), refused in one line (:class:`UsageError`) if it is not one of those or torch cannot use it
    here."""
    import torch  # here, so that `gama --help` and the task-set tools do not load torch

    if isinstance(name, torch.device):
        name = str(name)
    if name is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise UsageError(f"--device {name!r}: choose cpu, cuda or cuda:N")
    device = torch.device(name)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise UsageError(f"--device {name}: torch sees no CUDA device here (a CPU build, or no GPU); use cpu")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise UsageError(f"--device {name}: torch sees {torch.cuda.device_count()} CUDA devices (0 to N-1)")
    return device
