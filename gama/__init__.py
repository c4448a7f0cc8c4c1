"""GAMA: generative adversarial MDP alignment on continuous gymnasium domains (Kim et al., ICML 2020).

``import gama`` registers every ``dail/`` gymnasium id (:mod:`gama.envs`) and nothing heavier: torch, the
experts and the domains load when first used. ``gama.align`` is Algorithm 1, the function (``from gama import
align`` or ``from gama.align import align``); ``gama.Alignment`` is what it returns.
"""

from __future__ import annotations

import sys
import types
from typing import Any

import gama.envs  # noqa: F401  (registers the dail/ ids)

__all__ = ["align", "Alignment"]


class _Package(types.ModuleType):
    """The package, with ``align`` resolved on first use. The name is both the function and its module: the
    import system records the module ``gama.align`` here when it is first imported, and the function must
    still be what ``gama.align`` and ``from gama import align`` give (``sys.modules`` keeps the module)."""

    @property
    def align(self) -> Any:
        from gama.align import align

        return align

    @align.setter
    def align(self, _module: types.ModuleType) -> None:
        pass


def __getattr__(name: str) -> Any:
    if name == "Alignment":
        from gama.alignment import Alignment

        return Alignment
    raise AttributeError(f"module 'gama' has no attribute {name!r}")


sys.modules[__name__].__class__ = _Package
