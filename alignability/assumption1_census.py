"""The paper's Assumption 1 (appendix), literally, tested exhaustively on small MDPs: none satisfies it.

Assumption 1 asks every MDP to be unichain in the paper's sense (Definition 6: every policy irreducible, every
stochastic optimal policy ergodic) and to have a dummy state and a dummy action. The census tries every
transition structure up to a size, and completes those that keep every policy irreducible with every reward
table and point-mass initial state (``gamma = 1/2``, as the audit's sweep, :mod:`alignability.audit`).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import product
from typing import Any

from .mdp import FiniteMDP
from .small_mdps import GAMMA
from .theorem_cases import satisfies_assumption1

__all__ = ["assumption1_census"]


def _all_policies_irreducible(transitions: Sequence[Sequence[int]]) -> bool:
    """Every deterministic policy's chain is irreducible: its successor map is one cycle through all states."""
    n = len(transitions)
    for policy in product(range(len(transitions[0])), repeat=n):
        s, seen = 0, set()
        while s not in seen:
            seen.add(s)
            s = transitions[s][policy[s]]
        if s != 0 or len(seen) != n:
            return False
    return True


def assumption1_census(max_states: int = 3, max_actions: int = 2, rewards: Sequence[int] = (0, 1)) -> dict[str, Any]:
    """Exhaustive test of the literal Assumption 1.

    Every transition structure up to the sizes is tested for "every policy is irreducible" (stochastic
    policies are irreducible when every deterministic one is, since each contains a deterministic one).
    The survivors are completed with every reward table over ``rewards``, ``gamma = 1/2`` and every
    point-mass initial state, and tested for the full Assumption 1 (:func:`satisfies_assumption1`).
    """
    sizes, structures, irreducible, single_successor, mdps, satisfying = [], 0, 0, 0, 0, []
    for n in range(1, max_states + 1):
        for k in range(1, max_actions + 1):
            sizes.append([n, k])
            for flat in product(range(n), repeat=n * k):
                t = [flat[s * k : (s + 1) * k] for s in range(n)]
                structures += 1
                if not _all_policies_irreducible(t):
                    continue
                irreducible += 1
                single_successor += all(len(set(row)) == 1 for row in t)
                for flat_r in product(rewards, repeat=n * k):
                    r = [flat_r[s * k : (s + 1) * k] for s in range(n)]
                    for start in range(n):
                        m = FiniteMDP(t, r, [int(s == start) for s in range(n)], GAMMA)
                        mdps += 1
                        if satisfies_assumption1(m):
                            satisfying.append(m.to_dict())
    return {
        "sizes": sizes,
        "transition_structures": structures,
        "every_policy_irreducible": irreducible,
        "of_which_single_successor_cycle": single_successor,
        "mdps_tested": mdps,
        "satisfying": satisfying,
    }
