"""A task set's demonstrations as a GAMA run takes them in: each task's stacked transitions (an error naming the
task), each domain's layout of agent and goal entries, and the fingerprint of the data that a checkpoint records
(so a run resumes only on the demonstrations it was trained on). :class:`gama.stages.Run` builds on them."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from gama.demos import transitions
from gama.domains import get_domain

__all__ = ["task_transitions", "domain_layout", "data_fingerprint"]


def task_transitions(episodes: Sequence, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`gama.demos.transitions` with the task named in its error."""
    try:
        return transitions(episodes)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}; every alignment task needs self and expert demonstrations") from None


def domain_layout(name: str, obs_dim: int, act_dim: int) -> dict:
    """The layout of domain ``name`` that an alignment records: its agent and goal entries, which must partition the
    ``obs_dim`` observation entries of its demonstrations, and its sizes."""
    domain = get_domain(name)
    dims = sorted(domain.agent_dims + domain.goal_dims)
    if dims != list(range(obs_dim)):
        raise ValueError(
            f"domain {name!r}: agent_dims {domain.agent_dims} and goal_dims {domain.goal_dims} must partition "
            f"the {obs_dim} observation entries of its demonstrations"
        )
    return {
        "name": name,
        "agent_dims": list(domain.agent_dims),
        "goal_dims": list(domain.goal_dims),
        "obs_dim": obs_dim,
        "act_dim": act_dim,
    }


def data_fingerprint(arrays: Sequence[np.ndarray]) -> str:
    """The SHA-256 of ``arrays``' shapes and bytes, in order."""
    digest = hashlib.sha256()
    for a in arrays:
        digest.update(str(a.shape).encode())
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()
