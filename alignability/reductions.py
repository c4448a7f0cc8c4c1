"""MDP reductions (paper, section "Alignable MDPs", Definition 1): checking, enumerating, counting.

A reduction from ``M_x`` to ``M_y`` is a pair of global maps ``phi: S_x -> S_y``, ``psi: A_x -> A_y``
such that, with ``O`` the optimality function (:func:`alignability.solve.optimality`),

- eq. 1 (optimality):   ``O_y(phi(s), psi(a)) = 1  =>  O_x(s, a) = 1``;
- eq. 2 (surjectivity): every state and every action of an ``O_y = 1`` pair has a preimage;
- eq. 3 (dynamics):     ``O_y(phi(s), psi(a)) = 1  =>  P_y(phi(s), psi(a)) = phi(P_x(s, a))``.

It is a *permutation* when ``phi`` and ``psi`` are bijections.

The search engine is :mod:`alignability.search`; this module is the public face: checking a candidate with
witnesses (:func:`check_reduction`), listing, counting, alignability.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .maps import InvalidReduction, Reduction, validate_map
from .mdp import FiniteMDP
from .search import Problem
from .solve import optimality

__all__ = [
    "Violation",
    "ReductionCheck",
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


@dataclass(frozen=True)
class Violation:
    """One failed condition of Definition 1, with its witness.

    ``condition`` is ``'optimality'`` (eq. 1), ``'surjectivity'`` (eq. 2) or ``'dynamics'`` (eq. 3);
    ``state_x``/``action_x`` is the offending pair of ``M_x`` (None for surjectivity) and
    ``state_y``/``action_y`` the pair of ``M_y`` it maps onto (or the state/action without a preimage).
    """

    condition: str
    state_x: int | None
    action_x: int | None
    state_y: int | None
    action_y: int | None
    detail: str

    def __str__(self) -> str:
        return self.detail


@dataclass(frozen=True)
class ReductionCheck:
    """The result of :func:`check_reduction`: truthy iff ``reduction`` is an MDP reduction."""

    reduction: Reduction
    violations: tuple[Violation, ...]
    n_states_y: int
    n_actions_y: int

    def __bool__(self) -> bool:
        return not self.violations

    @property
    def is_permutation(self) -> bool:
        """A reduction whose maps are bijections (Definition 1, last line)."""
        phi, psi = self.reduction
        return (
            bool(self)
            and len(set(phi)) == len(phi) == self.n_states_y
            and len(set(psi)) == len(psi) == self.n_actions_y
        )

    def __str__(self) -> str:
        if self:
            return "a permutation" if self.is_permutation else "a reduction"
        return "\n".join(str(v) for v in self.violations)


def check_reduction(mx: FiniteMDP, my: FiniteMDP, phi: Sequence[int], psi: Sequence[int]) -> ReductionCheck:
    """Check Definition 1 for ``(phi, psi)``; the result lists every violation with its witness."""
    phi = validate_map(phi, mx.n_states, my.n_states, "phi", "state")
    psi = validate_map(psi, mx.n_actions, my.n_actions, "psi", "action")
    ox, oy = optimality(mx), optimality(my)
    found: list[Violation] = []
    for s in range(mx.n_states):
        for a in range(mx.n_actions):
            sy, ay = phi[s], psi[a]
            if not oy[sy, ay]:
                continue
            where = (
                f"(s_x={mx.state_label(s)}, a_x={mx.action_label(a)}) -> "
                f"(s_y={my.state_label(sy)}, a_y={my.action_label(ay)})"
            )
            if not ox[s, a]:
                found.append(
                    Violation("optimality", s, a, sy, ay, f"optimality (eq. 1): O_y = 1 but O_x = 0 at {where}")
                )
            want, got = my.transitions[sy][ay], phi[mx.transitions[s][a]]
            if want != got:
                found.append(
                    Violation(
                        "dynamics",
                        s,
                        a,
                        sy,
                        ay,
                        f"dynamics (eq. 3): at {where}, P_y gives {my.state_label(want)} "
                        f"but phi(P_x) = {my.state_label(got)}",
                    )
                )
    hit_s, hit_a = set(phi), set(psi)
    for sy in np.flatnonzero(oy.any(axis=1)):
        if int(sy) not in hit_s:
            found.append(
                Violation(
                    "surjectivity",
                    None,
                    None,
                    int(sy),
                    None,
                    f"surjectivity (eq. 2): state {my.state_label(int(sy))} of M_y has an optimal pair "
                    "but no preimage under phi",
                )
            )
    for ay in np.flatnonzero(oy.any(axis=0)):
        if int(ay) not in hit_a:
            found.append(
                Violation(
                    "surjectivity",
                    None,
                    None,
                    None,
                    int(ay),
                    f"surjectivity (eq. 2): action {my.action_label(int(ay))} of M_y is optimal somewhere "
                    "but has no preimage under psi",
                )
            )
    return ReductionCheck(Reduction(phi, psi), tuple(found), my.n_states, my.n_actions)


# -- public API ----------------------------------------------------------------------------------


def reductions(mx: FiniteMDP, my: FiniteMDP) -> Iterator[Reduction]:
    """Every reduction from ``mx`` to ``my`` (Γ(M_x, M_y)), each exactly once, lazily."""
    return Problem([(mx, my)], bijective=False).solutions()


def permutations(mx: FiniteMDP, my: FiniteMDP) -> Iterator[Reduction]:
    """Every MDP permutation (bijective reduction) from ``mx`` to ``my``, each exactly once, lazily."""
    return Problem([(mx, my)], bijective=True).solutions()


def count_reductions(mx: FiniteMDP, my: FiniteMDP) -> int:
    """``|Γ(M_x, M_y)|``, counting interchangeable (twin) states in closed form instead of listing."""
    return Problem([(mx, my)], bijective=False).count()


def count_permutations(mx: FiniteMDP, my: FiniteMDP) -> int:
    """The number of MDP permutations from ``mx`` to ``my`` (see :func:`count_reductions`)."""
    return Problem([(mx, my)], bijective=True).count()


def joint_reductions(pairs: Sequence[tuple[FiniteMDP, FiniteMDP]]) -> Iterator[Reduction]:
    """Γ of a set of pairs (paper, section 3): the maps that are reductions for every pair at once,
    found by one search under all pairs' constraints (not by intersecting lists)."""
    return Problem(list(pairs), bijective=False).solutions()


def count_joint_reductions(pairs: Sequence[tuple[FiniteMDP, FiniteMDP]]) -> int:
    """``|Γ({(M_x^i, M_y^i)})|``."""
    return Problem(list(pairs), bijective=False).count()


def reduces_to(mx: FiniteMDP, my: FiniteMDP) -> Reduction | None:
    """A witness of ``M_x >= M_y`` or None."""
    return next(reductions(mx, my), None)


def alignable(mx: FiniteMDP, my: FiniteMDP) -> tuple[str, Reduction] | None:
    """Definition 2: ``("x>=y", r)`` or ``("y>=x", r)`` with a witness ``r``, or None."""
    r = reduces_to(mx, my)
    if r is not None:
        return "x>=y", r
    r = reduces_to(my, mx)
    if r is not None:
        return "y>=x", r
    return None


def action_section(reduction: Reduction, n_actions_y: int) -> tuple[int, ...]:
    """An inverse action map ``g: A_y -> A_x`` with ``psi(g(a_y)) = a_y`` wherever ``psi`` hits
    ``a_y`` (the smallest preimage; ``0`` for an action without one), as Theorem 1 asks."""
    g = [0] * n_actions_y
    for ay in range(n_actions_y):
        pre = [a for a, b in enumerate(reduction.psi) if b == ay]
        if pre:
            g[ay] = pre[0]
    return tuple(g)


def adapt_policy(
    reduction: Reduction,
    g: Sequence[int],
    pi_y: Sequence[Sequence[Fraction]] | Sequence[int],
    n_states_x: int | None = None,
    n_actions_x: int | None = None,
) -> tuple[tuple[Fraction, ...], ...]:
    """The composite policy ``g . pi_y . phi`` of Theorem 1, as a stochastic policy of ``M_x``:
    ``pi_x(a_x | s_x) = sum of pi_y(a_y | phi(s_x)) over a_y with g(a_y) = a_x``.

    ``pi_y`` is stochastic (S_y x A_y rows of Fractions) or deterministic (S_y action indices).
    """
    phi, psi = reduction
    n_states_x = len(phi) if n_states_x is None else n_states_x
    n_actions_x = len(psi) if n_actions_x is None else n_actions_x
    if len(phi) != n_states_x:
        raise InvalidReduction(f"reduction.phi: has {len(phi)} entries but n_states_x = {n_states_x}")
    if len(psi) != n_actions_x:
        raise InvalidReduction(f"reduction.psi: has {len(psi)} entries but n_actions_x = {n_actions_x}")
    n_actions_y = len(g)
    if len(pi_y) == 0:
        raise InvalidReduction("pi_y: is empty; give one row (or action) per state of M_y")
    if isinstance(pi_y[0], (int, np.integer)):
        rows = []
        for s, a in enumerate(pi_y):
            if not 0 <= int(a) < n_actions_y:
                raise InvalidReduction(f"pi_y[{s}]: action {a} is out of range; M_y has actions 0..{n_actions_y - 1}")
            rows.append(tuple(Fraction(int(b == a)) for b in range(n_actions_y)))
        pi_y = rows
    for s, row in enumerate(pi_y):
        if len(row) != n_actions_y:
            raise InvalidReduction(f"pi_y[{s}]: has {len(row)} entries but g maps {n_actions_y} actions of M_y")
        if sum(row) != 1 or any(p < 0 for p in row):
            raise InvalidReduction(f"pi_y[{s}]: is not a probability distribution (exact sum {sum(row)})")
    for ay, ax in enumerate(g):
        if not 0 <= int(ax) < n_actions_x:
            raise InvalidReduction(f"g[{ay}]: {ax} is out of range; M_x has actions 0..{n_actions_x - 1}")
    for s, sy in enumerate(phi):
        if not 0 <= sy < len(pi_y):
            raise InvalidReduction(f"reduction.phi[{s}]: {sy} is out of range for pi_y's {len(pi_y)} states")
    out = []
    for s in range(n_states_x):
        row = [Fraction(0)] * n_actions_x
        for ay, p in enumerate(pi_y[phi[s]]):
            row[int(g[ay])] += Fraction(p)
        out.append(tuple(row))
    return tuple(out)
