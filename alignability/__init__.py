"""Exact toolkit for MDP alignment on finite deterministic MDPs (Kim et al., ICML 2020)."""

from .mdp import FiniteMDP, InvalidMDP, dump, load
from .reductions import (
    InvalidReduction,
    Reduction,
    ReductionCheck,
    Violation,
    action_section,
    adapt_policy,
    alignable,
    check_reduction,
    count_joint_reductions,
    count_permutations,
    count_reductions,
    joint_reductions,
    permutations,
    reduces_to,
    reductions,
)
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
    "Reduction",
    "ReductionCheck",
    "Violation",
    "InvalidReduction",
    "check_reduction",
    "reductions",
    "count_reductions",
    "permutations",
    "count_permutations",
    "reduces_to",
    "alignable",
    "joint_reductions",
    "count_joint_reductions",
    "action_section",
    "adapt_policy",
]
