"""What the paper's two objectives can see of an alignment's state map, exactly.

Take deterministic finite MDPs ``M_x``, ``M_y``, a state map ``f``, any action map ``g`` and any expert
policy ``pi_y``, and let ``pi_x = g . pi_y . f`` (:func:`~alignability.alignments.composite_policy`). Write

- ``R`` for the self states reachable from ``supp(eta_x)`` along the actions ``pi_x`` plays with positive
  probability (:func:`visible_states`), and
- ``C`` for the recurrent ones, the support of ``pi_x``'s Cesàro limit from ``eta_x`` (``supp(sigma_xx)``).

Then, with ``g`` and ``pi_y`` fixed (:func:`visibility` returns each key):

1. objective 1 (``pi_x`` optimal for ``J`` from ``eta_x``) is a function of the *supports* of ``pi_x``'s rows
   on ``R`` (``Visibility.objective1``);
2. ``sigma_xy`` (Definition 4, Cesàro), hence objective 2, is a function of ``pi_x``'s rows on ``R`` and of
   ``f`` on ``C`` (``Visibility.cesaro``). ``f`` off ``C`` still matters, but only through the actions it
   makes ``pi_x`` play: which recurrent class the chain ends in;
3. the discounted ``sigma_xy`` (:func:`discounted_sigma_xy`, GAMA's default objective 2 in
   :mod:`gama.finite`) is a function of ``f`` on ``R`` (``Visibility.discounted``).

So changing ``f`` off ``R`` changes neither objective, nor ``R``, ``C`` or either ``sigma_xy``, while the
reduction's conditions (Definition 1) constrain ``phi`` at every state: eq. 1 and eq. 3 run over all
``(s, a)`` with ``O_y(phi(s), psi(a)) = 1``. A map that meets both objectives is therefore pinned down
only on ``R``. And since an optimal ``pi_x`` reaches only optimally reachable states, a self state outside
``R_{M_x}`` is outside ``R`` for *every* alignment that meets objective 1: no amount of training on the
objectives from ``eta_x`` can decide where ``f`` sends it.

*Why.* The rows of ``pi_x`` on ``R`` depend on ``f`` only on ``R``, and reachability from ``supp(eta_x)``
reads only those rows (``supp(eta_x) ⊆ R``), so ``R`` is a function of them; objective 1 is a statement
about the actions played on ``R`` (:func:`~alignability.theorem_cases.plays_optimally`). The Cesàro limit
from ``eta_x`` is a function of the chain restricted to ``R``; ``sigma_xy`` sums
``(f(s), a_y, f(P_x(s, g(a_y))))`` over ``s ∈ C`` and the ``a_y`` that ``pi_y`` plays at ``f(s)``, whose
``g(a_y)`` ``pi_x`` then plays at ``s``: the successor stays in ``s``'s recurrent class, inside ``C``. The
discounted occupancy from ``eta_x`` is positive on all of ``R`` and zero elsewhere, so the same sum over
``R`` reads ``f`` on ``R``. tests/test_occupancy_support.py checks all three on every small MDP pair, for
injective ``g``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from .alignments import (
    Policy,
    Triple,
    checked_action_map,
    checked_state_map,
    composite_policy,
    long_run_distribution,
    memoized,
    policy_support,
)
from .chains import occupancy_measure, stochastic_policy
from .mdp import FiniteMDP
from .solve import reachable_along

__all__ = ["Visibility", "reached_states", "visibility", "visible_states", "discounted_sigma_xy"]


def reached_states(m: FiniteMDP, policy: Sequence[Any]) -> frozenset[int]:
    """The states reachable from ``supp(m.initial)`` along the actions ``policy`` plays with positive
    probability (with a covering optimal policy: ``R_M``, the optimally reachable states)."""
    return _reached(m, stochastic_policy(m, policy))


def _reached(m: FiniteMDP, rows: Policy) -> frozenset[int]:
    """:func:`reached_states` of a policy already given as exact rows."""
    return reachable_along(m, policy_support(rows))


@dataclass(frozen=True)
class Visibility:
    """``R`` and ``C`` of an alignment (module docstring) and, per objective, everything it reads of ``f``:
    two state maps with equal keys (same ``g``, ``pi_y``) have equal objective values."""

    reached: frozenset[int]
    recurrent: frozenset[int]
    objective1: tuple[tuple[int, tuple[int, ...]], ...]  # (s, actions pi_x plays at s) for s in R
    cesaro: tuple[tuple, tuple]  # ((s, pi_x(.|s)) for s in R), ((s, f(s)) for s in C)
    discounted: tuple[tuple[int, int], ...]  # (s, f(s)) for s in R


def visibility(mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]) -> Visibility:
    """:class:`Visibility` of the alignment ``(f, g, pi_y)``; ValueErrors name a malformed map or policy."""
    f, g = checked_state_map(mx, my, f), checked_action_map(mx, my, g)
    policy = composite_policy(f, g, stochastic_policy(my, pi_y), mx.n_actions)
    reached = _reached(mx, policy)
    mu = long_run_distribution(mx, policy)
    order = sorted(reached)
    return Visibility(
        reached,
        frozenset(s for s, p in enumerate(mu) if p),
        tuple((s, tuple(a for a, p in enumerate(policy[s]) if p)) for s in order),
        (tuple((s, policy[s]) for s in order), tuple((s, f[s]) for s in order if mu[s])),
        tuple((s, f[s]) for s in order),
    )


def visible_states(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> frozenset[int]:
    """``R``: the self states whose images under ``f`` the objectives can see (module docstring)."""
    return visibility(mx, my, f, g, pi_y).reached


def discounted_sigma_xy(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> Triple:
    """``sigma_xy`` with the normalised discounted occupancy of ``pi_x`` from ``eta_x`` in place of the Cesàro
    limit: the law of ``(f(s_x), a_y, f(P_x(s_x, g(a_y))))`` for ``s_x`` from ``(1 - gamma) d_x``, ``a_y`` from
    ``pi_y(f(s_x))`` (what :mod:`gama.finite` matches with ``sigma="discounted"``, exactly)."""
    f, g = checked_state_map(mx, my, f), checked_action_map(mx, my, g)
    policy_y: Policy = stochastic_policy(my, pi_y)
    policy = composite_policy(f, g, policy_y, mx.n_actions)
    q = memoized(mx, "occupancy", policy, lambda: occupancy_measure(mx, policy))
    out: Triple = {}
    for s, row in enumerate(q):
        mass = sum(row) * (1 - mx.gamma)
        for a_y, p in enumerate(policy_y[f[s]]):
            if mass and p:
                key = (f[s], a_y, f[mx.transitions[s][g[a_y]]])
                out[key] = out.get(key, Fraction(0)) + mass * p
    return out
