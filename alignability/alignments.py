"""Alignments ``(f, g, pi_y)`` and what the paper judges them by, computed exactly for finite deterministic MDPs.

- the composite policy ``pi_x = g . pi_y . f`` (paper, section "Alignable MDPs", Theorem 1);
- the co-domain execution process and its Cesàro triple distribution ``sigma_xy`` (Definition 4 and
  the equation after it), next to the expert's ``sigma_yy``;
- objective 1 (``pi_x`` is optimal for ``J`` from ``eta_x``) and objective 2 (``sigma_xy = sigma_yy``);
- ``R_M``, the *optimally reachable* states (reachable from ``supp(eta)`` along actions with ``Q* = V*``);
- the constructions in Theorem 2's proof: a reduction gives ``(f, g, covering pi_y)`` (=>), and
  ``(f, injective g, pi_y)`` gives ``(phi, psi)`` with dummy states and actions (<=).

The theorems' statements and checkers (:mod:`alignability.theorems`) and their hypotheses
(:mod:`alignability.theorem_cases`) are built on these; every quantity is memoised on its MDP.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from .chains import policy_chain, stationary_distribution, stochastic_policy, triple_distribution
from .maps import Reduction
from .mdp import FiniteMDP
from .predicates import covering_policy, dummy_actions, dummy_states
from .reductions import action_section
from .solve import is_optimal_policy, optimal_reachable_states, reachable_along

__all__ = [
    "Policy",
    "Triple",
    "Objectives",
    "checked_state_map",
    "checked_action_map",
    "checked_reduction",
    "composite_policy",
    "memoized",
    "long_run_distribution",
    "sigma_xy",
    "sigma_yy",
    "state_distribution",
    "expert_distribution",
    "codomain_distribution",
    "objectives",
    "optimally_reachable",
    "policy_support",
    "long_run_classes",
    "sigma_matches",
    "alignment_from_reduction",
    "reduction_from_alignment",
    "converse_construction",
]

Policy = tuple[tuple[Fraction, ...], ...]
Triple = dict[tuple[int, int, int], Fraction]


# -- validation ------------------------------------------------------------------------------------
def _map(values: Sequence[int], length: int, size: int, field_name: str, meaning: str) -> tuple[int, ...]:
    """A map ``range(length) -> range(size)`` given as a sequence; clear errors on bad input."""
    try:
        out = tuple(int(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(
            f"{field_name}: expected a sequence of {length} integers ({meaning}), got {values!r}"
        ) from None
    if len(out) != length:
        raise ValueError(f"{field_name}: has {len(out)} entries but must have {length} ({meaning})")
    for i, v in enumerate(out):
        if not 0 <= v < size:
            raise ValueError(f"{field_name}[{i}]: {v} is out of range 0..{size - 1} ({meaning})")
    return out


def checked_state_map(mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], name: str = "f") -> tuple[int, ...]:
    """``f`` as a map from the states of ``mx`` to those of ``my``; a ValueError naming ``name`` if it is not."""
    return _map(f, mx.n_states, my.n_states, name, "one expert state per self state")


def checked_action_map(mx: FiniteMDP, my: FiniteMDP, g: Sequence[int]) -> tuple[int, ...]:
    """``g`` as a map from the actions of ``my`` to those of ``mx``; a ValueError if it is not."""
    return _map(g, my.n_actions, mx.n_actions, "g", "one self action per expert action")


def checked_reduction(mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]]) -> Reduction:
    """``(phi, psi)`` as maps from ``mx`` to ``my`` (not checked to be a reduction); a ValueError if they are not."""
    phi, psi = reduction
    return Reduction(
        checked_state_map(mx, my, phi, "reduction.phi"),
        _map(psi, mx.n_actions, my.n_actions, "reduction.psi", "one expert action per self action"),
    )


# -- the objects -----------------------------------------------------------------------------------
def composite_policy(
    f: Sequence[int], g: Sequence[int], pi_y: Sequence[Sequence[Fraction]], n_actions_x: int
) -> Policy:
    """``pi_x(a_x | s_x) = sum over a_y with g(a_y) = a_x of pi_y(a_y | f(s_x))``: the policy ``g . pi_y . f``."""
    rows = []
    for s_y in f:
        row = [Fraction(0)] * n_actions_x
        for a_y, p in enumerate(pi_y[s_y]):
            row[g[a_y]] += p
        rows.append(tuple(row))
    return tuple(rows)


def memoized(m: FiniteMDP, name: str, key: Any, compute: Callable[[], Any]) -> Any:
    """The theorems' chain quantities, in the MDP's memo (:meth:`FiniteMDP.memo`): a sweep computes each once."""
    return m.memo(("theorems", name, key), compute)


def long_run_distribution(m: FiniteMDP, policy: Policy) -> tuple[Fraction, ...]:
    """:func:`state_distribution` of a policy already given as exact rows (memoised)."""
    return memoized(m, "mu", policy, lambda: stationary_distribution(policy_chain(m, policy), m.initial))


def policy_support(pi: Policy) -> tuple[tuple[int, ...], ...]:
    """The actions each row of ``pi`` plays with positive probability."""
    return tuple(tuple(a for a, p in enumerate(row) if p) for row in pi)


def long_run_classes(m: FiniteMDP, support: Sequence[Sequence[int]]) -> tuple[frozenset[int], ...]:
    """The recurrent classes reached from ``supp(eta)`` by a policy playing the actions ``support[s]`` at ``s``
    (any probabilities): the closed classes of its graph that the start reaches. Their union is the support of
    the Cesàro limit, the states of positive long-run frequency (memoised)."""

    def compute() -> tuple[frozenset[int], ...]:
        closure = [reachable_along(m, support, [s]) for s in range(m.n_states)]
        recurrent = {s for s in reachable_along(m, support) if all(s in closure[t] for t in closure[s])}
        return tuple(sorted({closure[s] for s in recurrent}, key=min))

    return memoized(m, "classes of support", tuple(tuple(sorted(row)) for row in support), compute)


def sigma_yy(my: FiniteMDP, policy: Policy) -> Triple:
    """:func:`expert_distribution` of a policy already given as exact rows (memoised; not a copy)."""
    return memoized(my, "sigma", policy, lambda: triple_distribution(my, policy))


def sigma_xy(mx: FiniteMDP, f: tuple[int, ...], g: tuple[int, ...], policy_y: Policy) -> Triple:
    """:func:`codomain_distribution` of checked maps and a policy already given as exact rows."""
    mu = long_run_distribution(mx, composite_policy(f, g, policy_y, mx.n_actions))
    sigma: Triple = {}
    for s, mass in enumerate(mu):
        if not mass:
            continue
        for a_y, p in enumerate(policy_y[f[s]]):
            if p:
                key = (f[s], a_y, f[mx.transitions[s][g[a_y]]])
                sigma[key] = sigma.get(key, Fraction(0)) + mass * p
    return sigma


def sigma_matches(mx: FiniteMDP, my: FiniteMDP, f: tuple[int, ...], g: tuple[int, ...], policy_y: Policy) -> bool:
    """Objective 2, ``sigma_xy == sigma_yy``, decided from supports wherever they decide it, exactly.

    Let ``X`` be the long-run support of ``pi_x = g . pi_y . f`` and ``Y`` that of ``pi_y``. The triples of
    ``sigma_xy`` are ``(f(s), a, f(P_x(s, g(a))))`` for ``s`` in ``X`` and ``a`` played at ``f(s)``; those of
    ``sigma_yy`` are ``(s, a, P_y(s, a))``. So equality needs (a) ``f(X) = Y`` and (b) ``f(P_x(s, g(a))) =
    P_y(f(s), a)`` on those triples. Given (b), ``f`` maps the chain of ``pi_x`` on ``X`` onto the chain of
    ``pi_y``, so ``f_* mu_x`` is stationary for ``pi_y``; given (a) it lives on ``Y``. When ``Y`` is one recurrent
    class its stationary law is unique, so ``f_* mu_x = mu_y`` and both triple laws are ``mu_y(s) pi_y(a|s)``.
    With several classes their weights decide, and the distributions are compared exactly.
    """
    support_y = policy_support(policy_y)
    played = [sorted({g[a] for a in support_y[s_y]}) for s_y in f]
    x_support = set().union(*long_run_classes(mx, played))
    y_classes = long_run_classes(my, support_y)
    if {f[s] for s in x_support} != set().union(*y_classes):
        return False
    t_x, t_y = mx.transitions, my.transitions
    if any(f[t_x[s][g[a]]] != t_y[f[s]][a] for s in x_support for a in support_y[f[s]]):
        return False
    return len(y_classes) == 1 or sigma_xy(mx, f, g, policy_y) == sigma_yy(my, policy_y)


def state_distribution(m: FiniteMDP, pi: Sequence[Any]) -> tuple[Fraction, ...]:
    """The Cesàro limit of ``Pr(s_t = s)`` when ``pi`` runs in ``m`` from ``m.initial`` (exists for every chain)."""
    return long_run_distribution(m, stochastic_policy(m, pi))


def expert_distribution(my: FiniteMDP, pi_y: Sequence[Any]) -> Triple:
    """``sigma_yy(s, a, s')``: the Cesàro triple distribution of ``pi_y`` in ``M_y`` (the paper's target)."""
    return dict(sigma_yy(my, stochastic_policy(my, pi_y)))


def codomain_distribution(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> Triple:
    """``sigma_xy``: the Cesàro distribution of ``(f(s_t), a_y_t, f(s_{t+1}))`` of the co-domain process.

    The process (paper, Definition 4) runs ``g . pi_y . f`` in ``M_x`` and records the *sampled expert
    action* ``a_y_t``, so a non-injective ``g`` is handled as the definition says. Only triples of
    positive probability are listed.
    """
    return sigma_xy(mx, checked_state_map(mx, my, f), checked_action_map(mx, my, g), stochastic_policy(my, pi_y))


@dataclass(frozen=True)
class Objectives:
    """The paper's two objectives for ``(f, g, pi_y)``: 1. ``pi_x`` optimal, 2. ``sigma_xy = sigma_yy``."""

    policy: Policy
    optimal: bool
    sigma_xy: Triple
    sigma_yy: Triple

    @property
    def matched(self) -> bool:
        return self.sigma_xy == self.sigma_yy


def objectives(mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]) -> Objectives:
    """Evaluate objectives 1 and 2 exactly."""
    f, g = checked_state_map(mx, my, f), checked_action_map(mx, my, g)
    policy_y = stochastic_policy(my, pi_y)
    policy_x = composite_policy(f, g, policy_y, mx.n_actions)
    return Objectives(
        policy_x, is_optimal_policy(mx, policy_x), sigma_xy(mx, f, g, policy_y), dict(sigma_yy(my, policy_y))
    )


def optimally_reachable(m: FiniteMDP) -> frozenset[int]:
    """``R_M``: states reachable from ``supp(eta)`` along optimal actions (the rows where ``O_M`` has a 1)."""
    return memoized(m, "R", None, lambda: frozenset(int(s) for s, r in enumerate(optimal_reachable_states(m)) if r))


# -- the constructions in the proofs ---------------------------------------------------------------
def alignment_from_reduction(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], pi_y: Sequence[Any] | None = None
) -> tuple[tuple[int, ...], tuple[int, ...], Policy]:
    """Theorem 2 (=>), the proof's construction: ``f = phi``, ``g(a_y)`` the smallest action in
    ``psi^-1(a_y)`` (action 0 when empty), and ``pi_y`` a covering policy (default: :func:`covering_policy`)."""
    red = checked_reduction(mx, my, reduction)
    return (
        red.phi,
        action_section(red, my.n_actions),
        stochastic_policy(my, covering_policy(my) if pi_y is None else pi_y),
    )


def reduction_from_alignment(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any], psi_rule: str = "image"
) -> Reduction:
    """Theorem 2 (<=), the proof's construction of ``(phi, psi)`` from an injective ``g``.

    ``phi = f`` on ``supp(sigma_xx)`` (the states ``pi_x`` visits in the long run) and the first dummy
    state of ``M_y`` elsewhere. ``psi = g^-1`` on a set of self actions and the first dummy action
    elsewhere: with ``psi_rule="paper"`` that set is ``A_pi`` (the actions ``pi_x`` plays), as in the
    proof; with ``psi_rule="image"`` (default) it is all of ``g(A_y)``, which makes ``psi . g = id``
    on every expert action. Where ``M_y`` has no dummy state (action), ``f`` (action 0) is used
    instead; the checker then reports whether the result still is a reduction.
    """
    if psi_rule not in ("paper", "image"):
        raise ValueError(f"psi_rule: {psi_rule!r} is not 'paper' or 'image'")
    f, g = checked_state_map(mx, my, f), checked_action_map(mx, my, g)
    if len(set(g)) != len(g):
        raise ValueError(f"g: {g} is not injective; the converse construction needs an injective action map")
    support_y = policy_support(stochastic_policy(my, pi_y))
    played = [{g[a] for a in support_y[s]} for s in f]
    visited = set().union(*long_run_classes(mx, played))
    kept = set().union(*played) if psi_rule == "paper" else set(g)
    return converse_construction(f, g, visited, kept, dummy_states(my), dummy_actions(my), mx.n_actions)


def converse_construction(
    f: Sequence[int],
    g: Sequence[int],
    visited: set[int] | frozenset[int],
    kept: set[int],
    d_states: Sequence[int],
    d_actions: Sequence[int],
    n_actions_x: int,
) -> Reduction:
    """:func:`reduction_from_alignment` from its ingredients: ``phi = f`` on ``visited``, else the first of
    ``d_states`` (``f`` if none); ``psi = g^-1`` on ``kept``, else the first of ``d_actions`` (action 0 if none)."""
    phi = tuple(f[s] if s in visited or not d_states else d_states[0] for s in range(len(f)))
    inverse = {a_x: a_y for a_y, a_x in enumerate(g)}
    fallback = d_actions[0] if d_actions else 0
    psi = tuple(inverse[a] if a in kept else fallback for a in range(n_actions_x))
    return Reduction(phi, psi)
