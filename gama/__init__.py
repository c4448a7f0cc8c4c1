"""GAMA: generative adversarial MDP alignment on continuous gymnasium domains (Kim et al., ICML 2020).

``import gama`` registers every ``dail/`` gymnasium id (:mod:`gama.envs`) and nothing heavier: torch, the
experts and the domains load when first used. ``gama.align`` is Algorithm 1 (:func:`gama.run.align`, ``from gama
import align``); ``gama.Alignment`` is what it returns.
"""

from __future__ import annotations

from typing import Any

import gama.envs  # noqa: F401  (registers the dail/ ids)

__all__ = ["align", "Alignment"]


def __getattr__(name: str) -> Any:
    """``align`` and ``Alignment``, imported on first use: they need torch, which ``import gama`` does not load."""
    if name == "align":
        from gama.run import align

        return align
    if name == "Alignment":
        from gama.alignment import Alignment

        return Alignment
    raise AttributeError(f"module 'gama' has no attribute {name!r}")
