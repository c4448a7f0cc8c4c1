"""The hypotheses and conclusions of Theorems 1-2, evaluated lazily on one instance (a *case*).

A case holds the MDP pair and the theorem's objects: a reduction ``(phi, psi)``, an action map ``g`` and an
expert policy ``pi_y`` (Theorem 1, Theorem 2 =>), or a state map ``f``, an injective action map ``g`` and
``pi_y`` (Theorem 2 <=). Each hypothesis or conclusion a statement names (:data:`alignability.theorems.STATEMENTS`)
is a cached property of the case, computed from cached tables on the MDPs (``O_M``, ``Q* = V*``, ``R_M``), so the
checkers (:mod:`alignability.theorems`) and the audit's sweeps (:mod:`alignability.audit`) evaluate only what a
statement needs, each once. Eq. 1-3 are those of Definition 1; covering policies (Definition 5), unichain MDPs
(Definition 6) and Assumption 1 are in the paper's appendix.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import cached_property
from itertools import product
from typing import Any

from .alignments import (
    Objectives,
    Policy,
    alignment_from_reduction,
    checked_action_map,
    checked_reduction,
    checked_state_map,
    composite_policy,
    converse_construction,
    long_run_classes,
    memoized,
    objectives,
    optimally_reachable,
    policy_support,
    sigma_matches,
)
from .chains import policy_chain, recurrent_classes, stochastic_policy
from .maps import Reduction
from .mdp import FiniteMDP
from .predicates import (
    dummy_actions,
    dummy_states,
    has_dummy_state_and_action,
    is_covering,
    is_paper_unichain,
    is_standard_unichain,
)
from .solve import optimal_actions, optimality, reachable_along

__all__ = [
    "Case",
    "satisfies_assumption1",
    "plays_optimally",
    "reduction_equations",
    "supported_on_optimal",
    "theorem1_case",
    "theorem2_forward_case",
    "theorem2_converse_case",
]


def satisfies_assumption1(m: FiniteMDP) -> bool:
    """The paper's Assumption 1, literally: unichain in the paper's sense (every policy irreducible,
    every stochastic optimal policy ergodic) and a dummy state and a dummy action. No MDP satisfies it."""
    return memoized(m, "assumption1", None, lambda: has_dummy_state_and_action(m) and is_paper_unichain(m))


def _bool_table(rows) -> tuple[tuple[bool, ...], ...]:
    return tuple(tuple(bool(x) for x in row) for row in rows)


def _optimality(m: FiniteMDP) -> tuple[tuple[bool, ...], ...]:
    """``O_M`` as nested tuples of bools, cached on the MDP."""
    return memoized(m, "O", None, lambda: _bool_table(optimality(m)))


def _q_optimal(m: FiniteMDP) -> tuple[tuple[bool, ...], ...]:
    """``Q*(s, a) = V*(s)`` as nested tuples of bools, cached on the MDP."""
    return memoized(m, "Qopt", None, lambda: _bool_table(optimal_actions(m)))


def plays_optimally(m: FiniteMDP, support: Sequence[Sequence[int]]) -> bool:
    """A policy with these supports is optimal for ``J``: every action it plays at a state it reaches from
    ``supp(eta)`` is optimal there. The characterisation of :func:`is_optimal_policy`, on cached tables,
    for the sweeps (the tests check that both agree; memoised per support)."""

    def compute() -> bool:
        opt = _q_optimal(m)
        return all(opt[s][a] for s in reachable_along(m, support) for a in support[s])

    return memoized(m, "plays optimally", tuple(tuple(sorted(row)) for row in support), compute)


def reduction_equations(
    mx: FiniteMDP, my: FiniteMDP, phi: Sequence[int], psi: Sequence[int]
) -> tuple[bool, bool, bool]:
    """Whether ``(phi, psi)`` meets Eq. 1 (optimality), Eq. 2 (surjectivity) and Eq. 3 (dynamics), on
    cached tables, for the sweeps (the tests check agreement with :func:`check_reduction`)."""
    ox, oy = _optimality(mx), _optimality(my)
    eq1 = eq3 = True
    for s, row in enumerate(mx.transitions):
        for a, t in enumerate(row):
            if oy[phi[s]][psi[a]]:
                eq1 = eq1 and ox[s][a]
                eq3 = eq3 and my.transitions[phi[s]][psi[a]] == phi[t]
    states, actions = set(phi), set(psi)
    eq2 = all(s in states and a in actions for s, row in enumerate(oy) for a, o in enumerate(row) if o)
    return eq1, eq2, eq3


def supported_on_optimal(m: FiniteMDP, pi: Policy, states: Iterable[int]) -> bool:
    """``pi(a|s) > 0 => O_M(s, a) = 1`` for every ``s`` in ``states``."""
    o = _optimality(m)
    return all(o[s][a] for s in states for a, p in enumerate(pi[s]) if p)


def _covers_optimal(m: FiniteMDP, pi: Policy) -> bool:
    """``O_M(s, a) = 1 => pi(a|s) > 0`` (the covering condition without the optimality of ``pi``)."""
    o = _optimality(m)
    return all(pi[s][a] > 0 for s in range(m.n_states) for a in range(m.n_actions) if o[s][a])


def _optimal_recurrent_classes(m: FiniteMDP, pi: Policy) -> list[frozenset[int]]:
    """Recurrent classes of ``pi``'s chain that lie inside ``R_M``."""
    reach = optimally_reachable(m)
    return memoized(m, "classes", pi, lambda: [c for c in recurrent_classes(policy_chain(m, pi)) if c <= reach])


class Case:
    """Lazily evaluated hypotheses and conclusions of one instance, shared by the three checkers and the audit's
    sweeps (:mod:`alignability.audit`); :func:`theorem1_case` and friends build one."""

    def __init__(self, mx: FiniteMDP, my: FiniteMDP) -> None:
        self.mx, self.my = mx, my

    def value(self, name: str) -> bool:
        """A hypothesis or conclusion by name; ``"not NAME"`` negates (for the drop-one searches)."""
        if name.startswith("not "):
            return not self.value(name[4:])
        return bool(getattr(self, name))

    def but(self, **fields: Any) -> Case:
        """A copy with some objects replaced, keeping the values already computed (they must not
        depend on the replaced objects: the sweeps evaluate hypotheses level by level)."""
        out = object.__new__(type(self))
        out.__dict__ = {**self.__dict__, **fields}
        return out

    @cached_property
    def assumption1(self) -> bool:
        return satisfies_assumption1(self.mx) and satisfies_assumption1(self.my)

    @cached_property
    def standard_unichain(self) -> bool:
        """Both MDPs unichain in the standard sense (every deterministic policy: one recurrent class).
        Reported with every check, in no statement: it says whether a counterexample survives it."""
        return all(memoized(m, "unichain", None, lambda m=m: is_standard_unichain(m)) for m in (self.mx, self.my))


class _ReductionCase(Case):
    """A reduction ``(phi, psi)``, an action map ``g`` and an expert policy ``pi_y``."""

    def __init__(self, mx: FiniteMDP, my: FiniteMDP, reduction: Reduction, g: tuple[int, ...], pi_y: Policy):
        super().__init__(mx, my)
        self.phi, self.psi = reduction
        self.g, self.pi_y = g, pi_y

    @cached_property
    def equations(self) -> tuple[bool, bool, bool]:
        return reduction_equations(self.mx, self.my, self.phi, self.psi)

    @cached_property
    def reduction(self) -> bool:
        return all(self.equations)

    @cached_property
    def eq1_optimality(self) -> bool:
        return self.equations[0]

    @cached_property
    def eq2_surjectivity(self) -> bool:
        return self.equations[1]

    @cached_property
    def eq3_dynamics(self) -> bool:
        return self.equations[2]

    @cached_property
    def phi_onto_optimal_states(self) -> bool:
        """The state half of Eq. 2: every optimally reachable expert state has a preimage."""
        return optimally_reachable(self.my) <= set(self.phi)

    @cached_property
    def psi_onto_optimal_actions(self) -> bool:
        """The action half of Eq. 2: every expert action that is optimal somewhere has a preimage."""
        o = _optimality(self.my)
        return all(a in self.psi for a in range(self.my.n_actions) if any(row[a] for row in o))

    @cached_property
    def g_inverts_psi(self) -> bool:
        """``psi(g(a_y)) = a_y`` for every expert action that is optimal at some state (Theorem 1)."""
        o = _optimality(self.my)
        return all(self.psi[self.g[a]] == a for a in range(self.my.n_actions) if any(row[a] for row in o))

    @cached_property
    def pi_y_optimal(self) -> bool:
        return plays_optimally(self.my, policy_support(self.pi_y))

    @cached_property
    def pi_y_covering(self) -> bool:
        return memoized(self.my, "covering", self.pi_y, lambda: is_covering(self.my, self.pi_y))

    @cached_property
    def pi_y_optimal_on_R_y(self) -> bool:
        """``pi_y`` plays only ``O_y``-optimal actions at every optimally reachable expert state."""
        support = policy_support(self.pi_y)
        return memoized(
            self.my,
            "optimal on R_y",
            support,
            lambda: supported_on_optimal(self.my, self.pi_y, optimally_reachable(self.my)),
        )

    @cached_property
    def initial_into_R_y(self) -> bool:
        """``phi`` sends every initial self state to an optimally reachable expert state."""
        reach = optimally_reachable(self.my)
        return all(self.phi[s] in reach for s, p in enumerate(self.mx.initial) if p)

    @cached_property
    def single_optimal_class(self) -> bool:
        """Inside ``R_y``, ``pi_y``'s chain has exactly one recurrent class (for a covering ``pi_y``: the
        graph of optimal edges of ``M_y`` has one terminal strongly connected component)."""
        return len(_optimal_recurrent_classes(self.my, self.pi_y)) == 1

    @cached_property
    def pi_x(self) -> Policy:
        return composite_policy(self.phi, self.g, self.pi_y, self.mx.n_actions)

    @cached_property
    def pi_x_optimal(self) -> bool:
        return plays_optimally(self.mx, self.support_x_played)

    @cached_property
    def support_x_played(self) -> tuple[tuple[int, ...], ...]:
        """The supports of ``g . pi_y . phi``."""
        support_y = policy_support(self.pi_y)
        return tuple(tuple(sorted({self.g[a] for a in support_y[s]})) for s in self.phi)

    @cached_property
    def objectives(self) -> Objectives:
        return objectives(self.mx, self.my, self.phi, self.g, self.pi_y)

    @cached_property
    def objective1(self) -> bool:
        return self.pi_x_optimal

    @cached_property
    def objective2(self) -> bool:
        return sigma_matches(self.mx, self.my, self.phi, self.g, self.pi_y)


class _AlignmentCase(Case):
    """A state map ``f``, an action map ``g`` and an expert policy ``pi_y`` (Theorem 2, <=)."""

    def __init__(self, mx: FiniteMDP, my: FiniteMDP, f: tuple[int, ...], g: tuple[int, ...], pi_y: Policy):
        super().__init__(mx, my)
        self.f, self.g, self.pi_y = f, g, pi_y

    @cached_property
    def g_injective(self) -> bool:
        return len(set(self.g)) == len(self.g)

    @cached_property
    def pi_y_covering(self) -> bool:
        return memoized(self.my, "covering", self.pi_y, lambda: is_covering(self.my, self.pi_y))

    @cached_property
    def pi_y_covers_O_y(self) -> bool:
        return _covers_optimal(self.my, self.pi_y)

    @cached_property
    def pi_y_optimal(self) -> bool:
        return plays_optimally(self.my, policy_support(self.pi_y))

    @cached_property
    def objectives(self) -> Objectives:
        return objectives(self.mx, self.my, self.f, self.g, self.pi_y)

    @cached_property
    def objective1(self) -> bool:
        return plays_optimally(self.mx, self._played)

    @cached_property
    def objective2(self) -> bool:
        return sigma_matches(self.mx, self.my, self.f, self.g, self.pi_y)

    @cached_property
    def support_x(self) -> frozenset[int]:
        """``supp(sigma_xx)``: self states of positive long-run frequency under ``pi_x``."""
        return frozenset().union(*long_run_classes(self.mx, self._played))

    @cached_property
    def R_y_recurrent(self) -> bool:
        """Every optimally reachable expert state has positive long-run frequency under ``pi_y``."""
        return optimally_reachable(self.my) <= frozenset().union(*long_run_classes(self.my, policy_support(self.pi_y)))

    @cached_property
    def dummy_state(self) -> bool:
        return bool(memoized(self.my, "dummy states", None, lambda: dummy_states(self.my)))

    @cached_property
    def dummy_action(self) -> bool:
        return bool(memoized(self.my, "dummy actions", None, lambda: dummy_actions(self.my)))

    @cached_property
    def dummy_state_if_needed(self) -> bool:
        """A dummy expert state exists, or ``pi_x`` visits every self state in the long run."""
        return self.dummy_state or len(self.support_x) == self.mx.n_states

    @cached_property
    def dummy_action_if_needed(self) -> bool:
        """A dummy expert action exists, or ``g`` is onto the self actions."""
        return self.dummy_action or len(set(self.g)) == self.mx.n_actions

    @cached_property
    def _played(self) -> list[set[int]]:
        """The self actions ``pi_x`` plays at each self state."""
        support_y = policy_support(self.pi_y)
        return [{self.g[a] for a in support_y[s]} for s in self.f]

    def _constructed(self, psi_rule: str) -> Reduction:
        """:func:`reduction_from_alignment` on the cached ingredients."""
        kept = set().union(*self._played) if psi_rule == "paper" else set(self.g)
        d_states = memoized(self.my, "dummy states", None, lambda: dummy_states(self.my))
        d_actions = memoized(self.my, "dummy actions", None, lambda: dummy_actions(self.my))
        return converse_construction(self.f, self.g, self.support_x, kept, d_states, d_actions, self.mx.n_actions)

    def _is_reduction(self, phi: Sequence[int], psi: Sequence[int]) -> bool:
        return all(reduction_equations(self.mx, self.my, phi, psi))

    def _psi_inverts(self, psi: Sequence[int]) -> bool:
        return self.g_injective and all(psi[self.g[a]] == a for a in range(self.my.n_actions))

    @cached_property
    def constructed(self) -> Reduction:
        """The weakened statement's ``(phi, psi)``; only defined for an injective ``g``."""
        return self._constructed("image")

    @cached_property
    def paper_constructed(self) -> Reduction:
        return self._constructed("paper")

    @cached_property
    def constructed_is_reduction(self) -> bool:
        return self.g_injective and self._is_reduction(*self.constructed)

    @cached_property
    def psi_inverts_g(self) -> bool:
        return self._psi_inverts(self.constructed.psi)

    @cached_property
    def paper_construction_is_reduction(self) -> bool:
        return self.g_injective and self._is_reduction(*self.paper_constructed)

    @cached_property
    def paper_psi_inverts_g(self) -> bool:
        return self._psi_inverts(self.paper_constructed.psi)

    @cached_property
    def reduction_with_phi_equal_f(self) -> bool:
        """The paper's conclusion: some reduction has ``phi = f`` (everywhere) and ``psi . g = id``."""
        if not self.g_injective:
            return False  # no psi inverts a non-injective g
        fixed = dict(zip(self.g, range(self.my.n_actions)))
        free = [a for a in range(self.mx.n_actions) if a not in fixed]
        for choice in product(range(self.my.n_actions), repeat=len(free)):
            table = {**fixed, **dict(zip(free, choice))}
            if self._is_reduction(self.f, tuple(table[a] for a in range(self.mx.n_actions))):
                return True
        return False


def theorem1_case(mx: FiniteMDP, my: FiniteMDP, reduction: Any, g: Sequence[int], pi_y: Any) -> _ReductionCase:
    return _ReductionCase(
        mx, my, checked_reduction(mx, my, reduction), checked_action_map(mx, my, g), stochastic_policy(my, pi_y)
    )


def theorem2_forward_case(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], pi_y: Sequence[Any] | None = None
) -> _ReductionCase:
    red = checked_reduction(mx, my, reduction)
    _, g, policy = alignment_from_reduction(mx, my, red, pi_y)
    return _ReductionCase(mx, my, red, g, policy)


def theorem2_converse_case(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> _AlignmentCase:
    return _AlignmentCase(
        mx, my, checked_state_map(mx, my, f), checked_action_map(mx, my, g), stochastic_policy(my, pi_y)
    )
