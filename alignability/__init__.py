"""Exact toolkit for MDP alignment on finite deterministic MDPs (Kim et al., ICML 2020)."""

from .mdp import FiniteMDP, InvalidMDP, dump, load
from .solve import optimal_actions, optimal_values, optimality, policy_values, q_values

__all__ = [
    "FiniteMDP",
    "InvalidMDP",
    "load",
    "dump",
    "optimal_values",
    "q_values",
    "optimal_actions",
    "optimality",
    "policy_values",
]
