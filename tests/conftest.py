"""Test-wide settings: one torch thread (2-core CI machines), headless MuJoCo, a hypothesis profile."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("ci", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # torch is a declared dependency; this only keeps alignability tests importable
    pass
