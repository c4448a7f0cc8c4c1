"""The alignability tests' settings of :mod:`alignability.strategies`: more reward values and discounts than its
defaults, up to 5 states."""

from fractions import Fraction

from alignability import strategies

GAMMAS = (Fraction(1, 2), Fraction(9, 10), Fraction(1, 3), Fraction(2, 3))
# few distinct reward values, so that exact ties between actions are common
REWARDS = (Fraction(0), Fraction(1), Fraction(1, 2), Fraction(3, 10), Fraction(-1), Fraction(2))

stochastic_policies = strategies.policies
deterministic_policies = strategies.deterministic_policies


def mdps(max_states: int = 5, max_actions: int = 3, min_states: int = 1):
    """:func:`alignability.strategies.mdps` with these rewards and discounts."""
    return strategies.mdps(min_states, max_states, max_actions, REWARDS, GAMMAS)
