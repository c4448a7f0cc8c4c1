"""Test-wide settings: one torch thread (2-core CI machines), headless MuJoCo, a hypothesis profile; a tiny pen-pen
task set and GAMA run that the command-line tests share."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
from cli_fixtures import TINY_ALIGN  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("ci", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # torch is a declared dependency; this only keeps alignability tests importable
    pass


@pytest.fixture(scope="module")
def registry():
    """A private copy of gama's domain/pair registry: what a test registers in it is gone afterwards.

    The registry is process-wide; without this, test domains would leak into the tests that check every
    registered domain.
    """
    from gama import domains

    domains.domains()  # load the package's own domains first
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(domains, "_DOMAINS", dict(domains._DOMAINS))
        patch.setattr(domains, "_PAIRS", dict(domains._PAIRS))
        yield


@pytest.fixture(scope="session")
def pen_pen_root(tmp_path_factory):
    """A datasets root holding a tiny pen-pen task set (one task, two episodes a side)."""
    from gama.datasets import make_task_set

    root = tmp_path_factory.mktemp("datasets")
    make_task_set("pen-pen", n_tasks=1, episodes=2, target_episodes=1, root=root, progress=False)
    return root


@pytest.fixture(scope="session")
def pen_pen_run(pen_pen_root, tmp_path_factory):
    """A finished `gama align pen-pen` run directory of :data:`TINY_ALIGN` on :func:`pen_pen_root`."""
    from gama import cli

    out = tmp_path_factory.mktemp("runs") / "pen-pen"
    assert cli.main(["align", "pen-pen", "--out", str(out), "--root", str(pen_pen_root), *TINY_ALIGN]) == 0
    return out
