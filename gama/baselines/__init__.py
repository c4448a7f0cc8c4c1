"""Baselines for MDP alignment (paper, Table 1), each ``fit(task_set, rng, **hyper) -> StateMap``.

- ``cca``: canonical correlation analysis on time-step pairs (Hotelling 1936).
- ``uma``: unsupervised manifold alignment (Wang & Mahadevan 2009; Ammar et al. 2015).
- ``if``: invariant feature spaces with DTW pairings, alternating (Gupta et al. 2017).
- ``ifo``: an observation-conditioned state map on state-space DTW pairings (Liu et al. 2018).
- ``random``: a randomly initialised state-map network.
- ``gw``: a Gromov-Wasserstein coupling of the two domains' states, barycentric projection (not in the paper).

``fitter(name)`` imports the module on demand (the neural ones pull in torch).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

from gama.baselines.common import StateMap
from gama.errors import UnknownName

__all__ = ["BASELINES", "QUICK_HYPER", "StateMap", "fitter"]

# Name -> module; each module defines ``fit(task_set, rng, **hyper) -> StateMap``.
BASELINES: dict[str, str] = {
    "cca": "gama.baselines.cca",
    "uma": "gama.baselines.uma",
    "if": "gama.baselines.invariant_features",
    "ifo": "gama.baselines.ifo",
    "random": "gama.baselines.random_map",
    "gw": "gama.baselines.gromov",
}

# Short fits for the quick runs (`gama table1 --quick`, and the RL baselines of `gama dail --quick`): keyword
# arguments per baseline; the others keep their defaults.
QUICK_HYPER: dict[str, dict[str, Any]] = {
    "if": {"rounds": 2, "steps_per_round": 600},
    "ifo": {"steps": 1500},
    "gw": {"n_points": 300},
}


def fitter(name: str) -> Callable[..., StateMap]:
    """The ``fit`` function of baseline ``name`` (one of :data:`BASELINES`)."""
    if name not in BASELINES:
        raise UnknownName(f"unknown baseline {name!r}; choose one of: {', '.join(BASELINES)}")
    fit: Callable[[Any, np.random.Generator], StateMap] = importlib.import_module(BASELINES[name]).fit
    return fit
