"""GAMA: generative adversarial MDP alignment on continuous gymnasium domains (Kim et al., ICML 2020).

``gama.align`` is the function (Algorithm 1); import from the module with ``from gama.align import ...``.
"""

from gama.align import Alignment, align

__all__ = ["align", "Alignment"]
