"""Theorems 1 and 2 of the paper as exact, checkable statements.

The objects the theorems talk about, computed exactly for finite deterministic MDPs:

- the composite policy ``pi_x = g . pi_y . f`` (paper, section "Alignable MDPs");
- the co-domain execution process and its Cesàro triple distribution ``sigma_xy`` (Definition 4 and
  the equation after it), next to the expert's ``sigma_yy``;
- objective 1 (``pi_x`` is optimal for ``J`` from ``eta_x``) and objective 2 (``sigma_xy = sigma_yy``);
- the constructions in the proofs: a reduction gives ``(f, g, covering pi_y)`` (Theorem 2, =>), and
  ``(f, injective g, covering pi_y)`` meeting both objectives gives a reduction ``(phi, psi)`` with
  dummy states and actions (Theorem 2, <=).

A *checker* per theorem evaluates every hypothesis and conclusion on concrete objects and returns a
:class:`TheoremCheck`. Each theorem has *variants* (:data:`STATEMENTS`): the paper's statement, whose
Assumption 1 no MDP satisfies (see ``docs/theory.md``), and the weakened statement this module
proposes, whose hypotheses can hold. ``check.verdict(variant)`` is ``"certificate"`` (hypotheses and
conclusions hold), ``"counterexample"`` (hypotheses hold, a conclusion fails) or ``"vacuous"``.

Notation: ``R_M`` is the set of *optimally reachable* states (reachable from ``supp(eta)`` along
actions with ``Q* = V*``); ``O_M(s, a) = 1`` iff ``s`` is in ``R_M`` and ``a`` is optimal at ``s``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from itertools import product
from typing import Any

from .chains import policy_chain, recurrent_classes, stationary_distribution, stochastic_policy, triple_distribution
from .maps import Reduction
from .mdp import FiniteMDP
from .predicates import (
    covering_policy,
    dummy_actions,
    dummy_states,
    has_dummy_state_and_action,
    is_covering,
    is_paper_unichain,
    is_standard_unichain,
)
from .rationals import fraction_to_json
from .reductions import action_section
from .solve import is_optimal_policy, optimal_actions, optimal_reachable_states, optimality

__all__ = [
    "Policy",
    "Triple",
    "Objectives",
    "TheoremCheck",
    "Case",
    "STATEMENTS",
    "composite_policy",
    "state_distribution",
    "expert_distribution",
    "codomain_distribution",
    "objectives",
    "optimally_reachable",
    "alignment_from_reduction",
    "reduction_from_alignment",
    "satisfies_assumption1",
    "check_theorem1",
    "evaluate",
    "variants",
    "theorem1_case",
    "theorem2_forward_case",
    "theorem2_converse_case",
    "check_theorem2_forward",
    "check_theorem2_converse",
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


def _state_map(mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], name: str = "f") -> tuple[int, ...]:
    return _map(f, mx.n_states, my.n_states, name, "one expert state per self state")


def _action_map(mx: FiniteMDP, my: FiniteMDP, g: Sequence[int]) -> tuple[int, ...]:
    return _map(g, my.n_actions, mx.n_actions, "g", "one self action per expert action")


def _reduction(mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]]) -> Reduction:
    phi, psi = reduction
    return Reduction(
        _state_map(mx, my, phi, "reduction.phi"),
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


def _memo(m: FiniteMDP, name: str, key: Any, compute: Callable[[], Any]) -> Any:
    """The theorems' chain quantities, in the MDP's memo (:meth:`FiniteMDP.memo`): a sweep computes each once."""
    return m.memo(("theorems", name, key), compute)


def _mu(m: FiniteMDP, policy: Policy) -> tuple[Fraction, ...]:
    return _memo(m, "mu", policy, lambda: stationary_distribution(policy_chain(m, policy), m.initial))


def _sigma_yy(my: FiniteMDP, policy: Policy) -> Triple:
    return _memo(my, "sigma", policy, lambda: triple_distribution(my, policy))


def _sigma_xy(mx: FiniteMDP, f: tuple[int, ...], g: tuple[int, ...], policy_y: Policy) -> Triple:
    mu = _mu(mx, composite_policy(f, g, policy_y, mx.n_actions))
    sigma: Triple = {}
    for s, mass in enumerate(mu):
        if not mass:
            continue
        for a_y, p in enumerate(policy_y[f[s]]):
            if p:
                key = (f[s], a_y, f[mx.transitions[s][g[a_y]]])
                sigma[key] = sigma.get(key, Fraction(0)) + mass * p
    return sigma


def state_distribution(m: FiniteMDP, pi: Sequence[Any]) -> tuple[Fraction, ...]:
    """The Cesàro limit of ``Pr(s_t = s)`` when ``pi`` runs in ``m`` from ``m.initial`` (exists for every chain)."""
    return _mu(m, stochastic_policy(m, pi))


def expert_distribution(my: FiniteMDP, pi_y: Sequence[Any]) -> Triple:
    """``sigma_yy(s, a, s')``: the Cesàro triple distribution of ``pi_y`` in ``M_y`` (the paper's target)."""
    return dict(_sigma_yy(my, stochastic_policy(my, pi_y)))


def codomain_distribution(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> Triple:
    """``sigma_xy``: the Cesàro distribution of ``(f(s_t), a_y_t, f(s_{t+1}))`` of the co-domain process.

    The process (paper, Definition 4) runs ``g . pi_y . f`` in ``M_x`` and records the *sampled expert
    action* ``a_y_t``, so a non-injective ``g`` is handled as the definition says. Only triples of
    positive probability are listed.
    """
    return _sigma_xy(mx, _state_map(mx, my, f), _action_map(mx, my, g), stochastic_policy(my, pi_y))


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
    f, g = _state_map(mx, my, f), _action_map(mx, my, g)
    policy_y = stochastic_policy(my, pi_y)
    policy_x = composite_policy(f, g, policy_y, mx.n_actions)
    return Objectives(
        policy_x, is_optimal_policy(mx, policy_x), _sigma_xy(mx, f, g, policy_y), dict(_sigma_yy(my, policy_y))
    )


def optimally_reachable(m: FiniteMDP) -> frozenset[int]:
    """``R_M``: states reachable from ``supp(eta)`` along optimal actions (the rows where ``O_M`` has a 1)."""
    return _memo(m, "R", None, lambda: frozenset(int(s) for s, r in enumerate(optimal_reachable_states(m)) if r))


# -- the constructions in the proofs ---------------------------------------------------------------
def alignment_from_reduction(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], pi_y: Sequence[Any] | None = None
) -> tuple[tuple[int, ...], tuple[int, ...], Policy]:
    """Theorem 2 (=>), the proof's construction: ``f = phi``, ``g(a_y)`` the smallest action in
    ``psi^-1(a_y)`` (action 0 when empty), and ``pi_y`` a covering policy (default: :func:`covering_policy`)."""
    red = _reduction(mx, my, reduction)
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
    f, g = _state_map(mx, my, f), _action_map(mx, my, g)
    if len(set(g)) != len(g):
        raise ValueError(f"g: {g} is not injective; the converse construction needs an injective action map")
    policy_y = stochastic_policy(my, pi_y)
    policy_x = composite_policy(f, g, policy_y, mx.n_actions)
    mu = _mu(mx, policy_x)
    d_states, d_actions = dummy_states(my), dummy_actions(my)
    phi = tuple(f[s] if mu[s] or not d_states else d_states[0] for s in range(mx.n_states))
    kept = {a for row in policy_x for a, p in enumerate(row) if p} if psi_rule == "paper" else set(g)
    inverse = {a_x: a_y for a_y, a_x in enumerate(g)}
    fallback = d_actions[0] if d_actions else 0
    psi = tuple(inverse[a] if a in kept else fallback for a in range(mx.n_actions))
    return Reduction(phi, psi)


# -- hypotheses ------------------------------------------------------------------------------------
def satisfies_assumption1(m: FiniteMDP) -> bool:
    """The paper's Assumption 1, literally: unichain in the paper's sense (every policy irreducible,
    every stochastic optimal policy ergodic) and a dummy state and a dummy action. No MDP satisfies it."""
    return _memo(m, "assumption1", None, lambda: has_dummy_state_and_action(m) and is_paper_unichain(m))


def _bool_table(rows) -> tuple[tuple[bool, ...], ...]:
    return tuple(tuple(bool(x) for x in row) for row in rows)


def _optimality(m: FiniteMDP) -> tuple[tuple[bool, ...], ...]:
    """``O_M`` as nested tuples of bools, cached on the MDP."""
    return _memo(m, "O", None, lambda: _bool_table(optimality(m)))


def _q_optimal(m: FiniteMDP) -> tuple[tuple[bool, ...], ...]:
    """``Q*(s, a) = V*(s)`` as nested tuples of bools, cached on the MDP."""
    return _memo(m, "Qopt", None, lambda: _bool_table(optimal_actions(m)))


def _support(pi: Policy) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(a for a, p in enumerate(row) if p) for row in pi)


def _plays_optimally(m: FiniteMDP, support: Sequence[Sequence[int]]) -> bool:
    """A policy with these supports is optimal for ``J``: every action it plays at a state it reaches from
    ``supp(eta)`` is optimal there. The characterisation of :func:`is_optimal_policy`, on cached tables,
    for the sweeps (the tests check that both agree)."""
    opt = _q_optimal(m)
    seen = {s for s, p in enumerate(m.initial) if p}
    stack = list(seen)
    while stack:
        s = stack.pop()
        for a in support[s]:
            if not opt[s][a]:
                return False
            t = m.transitions[s][a]
            if t not in seen:
                seen.add(t)
                stack.append(t)
    return True


def _reduction_equations(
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


def _supported_on_optimal(m: FiniteMDP, pi: Policy, states: Iterable[int]) -> bool:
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
    return _memo(m, "classes", pi, lambda: [c for c in recurrent_classes(policy_chain(m, pi)) if c <= reach])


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
        return all(_memo(m, "unichain", None, lambda m=m: is_standard_unichain(m)) for m in (self.mx, self.my))


class _ReductionCase(Case):
    """A reduction ``(phi, psi)``, an action map ``g`` and an expert policy ``pi_y``."""

    def __init__(self, mx: FiniteMDP, my: FiniteMDP, reduction: Reduction, g: tuple[int, ...], pi_y: Policy):
        super().__init__(mx, my)
        self.phi, self.psi = reduction
        self.g, self.pi_y = g, pi_y

    @cached_property
    def equations(self) -> tuple[bool, bool, bool]:
        return _reduction_equations(self.mx, self.my, self.phi, self.psi)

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
        return _plays_optimally(self.my, _support(self.pi_y))

    @cached_property
    def pi_y_covering(self) -> bool:
        return _memo(self.my, "covering", self.pi_y, lambda: is_covering(self.my, self.pi_y))

    @cached_property
    def pi_y_optimal_on_R_y(self) -> bool:
        """``pi_y`` plays only ``O_y``-optimal actions at every optimally reachable expert state."""
        return _supported_on_optimal(self.my, self.pi_y, optimally_reachable(self.my))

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
        return _plays_optimally(self.mx, self.support_x_played)

    @cached_property
    def support_x_played(self) -> tuple[tuple[int, ...], ...]:
        """The supports of ``g . pi_y . phi``."""
        support_y = _support(self.pi_y)
        return tuple(tuple(sorted({self.g[a] for a in support_y[s]})) for s in self.phi)

    @cached_property
    def objectives(self) -> Objectives:
        return objectives(self.mx, self.my, self.phi, self.g, self.pi_y)

    @cached_property
    def objective1(self) -> bool:
        return self.pi_x_optimal

    @cached_property
    def objective2(self) -> bool:
        return _sigma_xy(self.mx, self.phi, self.g, self.pi_y) == _sigma_yy(self.my, self.pi_y)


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
        return _memo(self.my, "covering", self.pi_y, lambda: is_covering(self.my, self.pi_y))

    @cached_property
    def pi_y_covers_O_y(self) -> bool:
        return _covers_optimal(self.my, self.pi_y)

    @cached_property
    def pi_y_optimal(self) -> bool:
        return _plays_optimally(self.my, _support(self.pi_y))

    @cached_property
    def objectives(self) -> Objectives:
        return objectives(self.mx, self.my, self.f, self.g, self.pi_y)

    @cached_property
    def objective1(self) -> bool:
        support_y = _support(self.pi_y)
        return _plays_optimally(self.mx, [sorted({self.g[a] for a in support_y[s]}) for s in self.f])

    @cached_property
    def objective2(self) -> bool:
        return _sigma_xy(self.mx, self.f, self.g, self.pi_y) == _sigma_yy(self.my, self.pi_y)

    @cached_property
    def support_x(self) -> frozenset[int]:
        """``supp(sigma_xx)``: self states of positive long-run frequency under ``pi_x``."""
        policy = composite_policy(self.f, self.g, self.pi_y, self.mx.n_actions)
        return frozenset(s for s, p in enumerate(_mu(self.mx, policy)) if p)

    @cached_property
    def R_y_recurrent(self) -> bool:
        """Every optimally reachable expert state has positive long-run frequency under ``pi_y``."""
        mu = _mu(self.my, self.pi_y)
        return all(mu[s] for s in optimally_reachable(self.my))

    @cached_property
    def dummy_state(self) -> bool:
        return bool(dummy_states(self.my))

    @cached_property
    def dummy_action(self) -> bool:
        return bool(dummy_actions(self.my))

    @cached_property
    def dummy_state_if_needed(self) -> bool:
        """A dummy expert state exists, or ``pi_x`` visits every self state in the long run."""
        return self.dummy_state or len(self.support_x) == self.mx.n_states

    @cached_property
    def dummy_action_if_needed(self) -> bool:
        """A dummy expert action exists, or ``g`` is onto the self actions."""
        return self.dummy_action or len(set(self.g)) == self.mx.n_actions

    def _constructed(self, psi_rule: str) -> Reduction:
        return reduction_from_alignment(self.mx, self.my, self.f, self.g, self.pi_y, psi_rule)

    def _is_reduction(self, phi: Sequence[int], psi: Sequence[int]) -> bool:
        return all(_reduction_equations(self.mx, self.my, phi, psi))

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


# -- statements and checks -------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """One precise statement of a theorem: hypotheses (names of checked facts) and conclusions."""

    statement: str
    hypotheses: tuple[str, ...]
    conclusions: tuple[str, ...]


#: Every theorem's variants. Names are the fields of :class:`TheoremCheck` ``.hypotheses`` / ``.conclusions``.
STATEMENTS: dict[str, dict[str, Variant]] = {
    "theorem1": {
        "paper": Variant(
            "Assumption 1 for M_x and M_y, (phi, psi) a reduction, pi_y optimal, psi(g(a)) = a for every "
            "action a optimal somewhere in M_y  =>  g . pi_y . phi is optimal in M_x.",
            ("assumption1", "reduction", "pi_y_optimal", "g_inverts_psi"),
            ("pi_x_optimal",),
        ),
        "weakened": Variant(
            "Deterministic dynamics, (phi, psi) meets Eq. 1 and Eq. 3 (Eq. 2 not needed), psi(g(a)) = a for "
            "every action a optimal somewhere in M_y, pi_y plays only O_y-optimal actions on R_y (true for a "
            "covering policy), phi(supp eta_x) inside R_y  =>  g . pi_y . phi is optimal in M_x.",
            ("eq1_optimality", "eq3_dynamics", "g_inverts_psi", "pi_y_optimal_on_R_y", "initial_into_R_y"),
            ("pi_x_optimal",),
        ),
    },
    "theorem2-forward": {
        "paper": Variant(
            "Assumption 1 for M_x and M_y, (phi, psi) a reduction  =>  f = phi, g a section of psi and a "
            "covering pi_y meet objectives 1 and 2.",
            ("assumption1", "reduction", "pi_y_covering"),
            ("objective1", "objective2"),
        ),
        "weakened": Variant(
            "Deterministic dynamics, (phi, psi) meets Eq. 1, Eq. 3 and the action half of Eq. 2, phi(supp "
            "eta_x) inside R_y, pi_y covering, and inside R_y the chain of pi_y has a single recurrent class "
            "=>  f = phi, g a section of psi and pi_y meet objectives 1 and 2.",
            (
                "eq1_optimality",
                "eq3_dynamics",
                "psi_onto_optimal_actions",
                "initial_into_R_y",
                "pi_y_covering",
                "single_optimal_class",
            ),
            ("objective1", "objective2"),
        ),
    },
    "theorem2-converse": {
        "paper": Variant(
            "Assumption 1 for M_x and M_y, g injective, pi_y covering, objectives 1 and 2  =>  some reduction "
            "(phi, psi) has phi = f and psi(g(a)) = a for every expert action a.",
            ("assumption1", "g_injective", "pi_y_covering", "objective1", "objective2"),
            ("reduction_with_phi_equal_f",),
        ),
        "weakened": Variant(
            "Deterministic dynamics, g injective, pi_y(a|s) > 0 wherever O_y(s, a) = 1 (optimality of pi_y "
            "not needed), objectives 1 and 2, every state of R_y recurrent under pi_y, a dummy expert state "
            "unless pi_x visits every self state in the long run, a dummy expert action unless g is onto  =>  "
            "phi = f on supp(sigma_xx) (dummy elsewhere), psi = g^-1 on g(A_y) (dummy elsewhere) is a "
            "reduction and psi(g(a)) = a for every expert action a.",
            (
                "g_injective",
                "pi_y_covers_O_y",
                "objective1",
                "objective2",
                "R_y_recurrent",
                "dummy_state_if_needed",
                "dummy_action_if_needed",
            ),
            ("constructed_is_reduction", "psi_inverts_g"),
        ),
        "paper-conclusion": Variant(
            "The weakened hypotheses  =>  the paper's conclusion: some reduction has phi = f on every state.",
            (
                "g_injective",
                "pi_y_covers_O_y",
                "objective1",
                "objective2",
                "R_y_recurrent",
                "dummy_state_if_needed",
                "dummy_action_if_needed",
            ),
            ("reduction_with_phi_equal_f",),
        ),
        "paper-construction": Variant(
            "The weakened hypotheses  =>  the proof's own psi (g^-1 only on the actions pi_x plays) is a "
            "reduction inverting g on every expert action.",
            (
                "g_injective",
                "pi_y_covers_O_y",
                "objective1",
                "objective2",
                "R_y_recurrent",
                "dummy_state_if_needed",
                "dummy_action_if_needed",
            ),
            ("paper_construction_is_reduction", "paper_psi_inverts_g"),
        ),
    },
}


#: Hypotheses made of smaller ones (a reduction is Eq. 1 + Eq. 2 + Eq. 3, ...).
PARTS = {
    "reduction": ("eq1_optimality", "eq2_surjectivity", "eq3_dynamics"),
    "eq2_surjectivity": ("psi_onto_optimal_actions", "phi_onto_optimal_states"),
    "pi_y_covering": ("pi_y_optimal", "pi_y_covers_O_y"),
}


def _without(names: Iterable[str], dropped: str) -> list[str]:
    """``names`` with every hypothesis that contains ``dropped`` replaced by its other parts."""
    out: list[str] = []
    for n in names:
        if n == dropped:
            continue
        if n in PARTS and dropped in _closure(n):
            out += _without(PARTS[n], dropped)
        else:
            out.append(n)
    return out


def _closure(name: str) -> set[str]:
    return {name}.union(*(_closure(p) for p in PARTS.get(name, ())))


#: Hypotheses not dropped: the construction's own choice (Theorem 2 => picks a covering pi_y), and
#: injectivity of g (no psi has psi(g(a)) = a for all a when g is not injective, nor is g^-1 defined).
NOT_DROPPED = {"theorem2-forward": {"pi_y_covering"}, "theorem2-converse": {"g_injective"}}


def variants(theorem: str, drop_one: bool = True) -> dict[str, Variant]:
    """The theorem's statements (:data:`STATEMENTS`) and, with ``drop_one``, for each hypothesis ``h`` of
    the weakened statement the variant ``"without h"``: all other hypotheses hold and ``h`` fails (a
    counterexample to it shows ``h`` is needed)."""
    out = dict(STATEMENTS[theorem])
    weak, paper = out["weakened"], out["paper"]
    for h in weak.hypotheses if drop_one else ():
        if h in NOT_DROPPED.get(theorem, ()):
            continue
        kept = [x for x in weak.hypotheses if x != h]
        # the paper's own hypotheses too (all but Assumption 1 and what would contain h)
        kept += [x for x in _without(paper.hypotheses, h) if x != "assumption1" and x not in kept]
        out[f"without {h}"] = Variant(
            f"the weakened statement and the paper's hypotheses but Assumption 1, without: {h}",
            (*kept, f"not {h}"),
            weak.conclusions,
        )
    return out


def evaluate(case: Case, theorem: str, variant: str) -> str:
    """The verdict of one variant, evaluating only what it needs (hypotheses first, lazily)."""
    v = variants(theorem)[variant]
    if not all(case.value(h) for h in v.hypotheses):
        return "vacuous"
    return "certificate" if all(case.value(c) for c in v.conclusions) else "counterexample"


def _triple_json(sigma: Triple) -> list[list[Any]]:
    return [[s, a, t, fraction_to_json(p)] for (s, a, t), p in sorted(sigma.items())]


def _policy_json(pi: Policy) -> list[list[Any]]:
    return [[fraction_to_json(p) for p in row] for row in pi]


@dataclass(frozen=True)
class TheoremCheck:
    """Every hypothesis and conclusion of one theorem on concrete objects, with the computed values.

    ``verdict(variant)`` says what the objects prove about that variant; ``report(variant)`` is the
    JSON-ready certificate or counterexample (which hypotheses held, which conclusion failed, the witness).
    """

    theorem: str
    hypotheses: dict[str, bool]
    conclusions: dict[str, bool]
    values: dict[str, Any] = field(default_factory=dict)
    witness: dict[str, Any] = field(default_factory=dict)

    def _hypothesis(self, name: str) -> bool:
        return not self.hypotheses[name[4:]] if name.startswith("not ") else self.hypotheses[name]

    def verdict(self, variant: str = "weakened") -> str:
        """``"certificate"``, ``"counterexample"`` or ``"vacuous"`` for a variant of :func:`variants`."""
        v = variants(self.theorem)[variant]
        if not all(self._hypothesis(h) for h in v.hypotheses):
            return "vacuous"
        return "certificate" if all(self.conclusions[c] for c in v.conclusions) else "counterexample"

    def report(self, variant: str = "weakened") -> dict[str, Any]:
        v = variants(self.theorem)[variant]
        return {
            "theorem": self.theorem,
            "variant": variant,
            "statement": v.statement,
            "verdict": self.verdict(variant),
            "hypotheses": {h: self._hypothesis(h) for h in v.hypotheses},
            "conclusions": {c: self.conclusions[c] for c in v.conclusions},
            "values": self.values,
            "witness": self.witness,
        }

    def __bool__(self) -> bool:
        """False exactly when some variant is refuted by these objects."""
        return all(self.verdict(name) != "counterexample" for name in STATEMENTS[self.theorem])


def _check(case: Case, theorem: str, values: Callable[[], dict[str, Any]], witness: dict[str, Any]) -> TheoremCheck:
    names = {n for v in STATEMENTS[theorem].values() for n in v.hypotheses}
    names |= {n for v in variants(theorem).values() for n in v.hypotheses if not n.startswith("not ")}
    names.add("standard_unichain")
    outs = {n for v in STATEMENTS[theorem].values() for n in v.conclusions}
    return TheoremCheck(
        theorem,
        {n: case.value(n) for n in sorted(names)},
        {n: case.value(n) for n in sorted(outs)},
        values(),
        witness,
    )


def theorem1_case(mx: FiniteMDP, my: FiniteMDP, reduction: Any, g: Sequence[int], pi_y: Any) -> _ReductionCase:
    return _ReductionCase(mx, my, _reduction(mx, my, reduction), _action_map(mx, my, g), stochastic_policy(my, pi_y))


def theorem2_forward_case(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], pi_y: Sequence[Any] | None = None
) -> _ReductionCase:
    red = _reduction(mx, my, reduction)
    _, g, policy = alignment_from_reduction(mx, my, red, pi_y)
    return _ReductionCase(mx, my, red, g, policy)


def theorem2_converse_case(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> _AlignmentCase:
    return _AlignmentCase(mx, my, _state_map(mx, my, f), _action_map(mx, my, g), stochastic_policy(my, pi_y))


def check_theorem1(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], g: Sequence[int], pi_y: Sequence[Any]
) -> TheoremCheck:
    """Theorem 1 on ``(M_x, M_y, (phi, psi), g, pi_y)``: is ``g . pi_y . phi`` optimal in ``M_x``?"""
    case = theorem1_case(mx, my, reduction, g, pi_y)
    return _check(
        case,
        "theorem1",
        lambda: {"pi_x": _policy_json(case.pi_x), "R_y": sorted(optimally_reachable(my))},
        _witness(mx, my, reduction=(case.phi, case.psi), g=case.g, pi_y=case.pi_y),
    )


def check_theorem2_forward(
    mx: FiniteMDP, my: FiniteMDP, reduction: Sequence[Sequence[int]], pi_y: Sequence[Any] | None = None
) -> TheoremCheck:
    """Theorem 2 (=>): from a reduction build ``(f, g, pi_y)`` as the proof does; do both objectives hold?"""
    case = theorem2_forward_case(mx, my, reduction, pi_y)
    red, f, g, policy = (case.phi, case.psi), case.phi, case.g, case.pi_y
    return _check(
        case,
        "theorem2-forward",
        lambda: {
            "f": list(f),
            "g": list(g),
            "pi_x": _policy_json(case.pi_x),
            "sigma_xy": _triple_json(case.objectives.sigma_xy),
            "sigma_yy": _triple_json(case.objectives.sigma_yy),
        },
        _witness(mx, my, reduction=red, pi_y=policy),
    )


def check_theorem2_converse(
    mx: FiniteMDP, my: FiniteMDP, f: Sequence[int], g: Sequence[int], pi_y: Sequence[Any]
) -> TheoremCheck:
    """Theorem 2 (<=): from ``(f, g, pi_y)`` meeting both objectives, build ``(phi, psi)``; is it a reduction?"""
    case = theorem2_converse_case(mx, my, f, g, pi_y)

    def values() -> dict[str, Any]:
        out: dict[str, Any] = {
            "pi_x": _policy_json(case.objectives.policy),
            "sigma_xy": _triple_json(case.objectives.sigma_xy),
            "sigma_yy": _triple_json(case.objectives.sigma_yy),
            "support_x": sorted(case.support_x),
        }
        if case.g_injective:
            out["constructed"] = [list(case.constructed.phi), list(case.constructed.psi)]
            out["paper_constructed"] = [list(case.paper_constructed.phi), list(case.paper_constructed.psi)]
        return out

    return _check(case, "theorem2-converse", values, _witness(mx, my, f=case.f, g=case.g, pi_y=case.pi_y))


def _witness(mx: FiniteMDP, my: FiniteMDP, **objects: Any) -> dict[str, Any]:
    """The concrete objects, JSON-ready (MDPs as :meth:`FiniteMDP.to_dict`, policies as ``"p/q"`` rows)."""
    out: dict[str, Any] = {"mx": mx.to_dict(), "my": my.to_dict()}
    for name, obj in objects.items():
        if name == "pi_y":
            out[name] = _policy_json(obj)
        elif name == "reduction":
            out[name] = [list(obj[0]), list(obj[1])]
        else:
            out[name] = list(obj)
    return out
