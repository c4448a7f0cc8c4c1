"""Markov chains of policies, exactly: transition matrices, classes, periods, Cesàro limits, occupancy.

A policy ``pi`` of a :class:`FiniteMDP` turns it into a Markov chain on states with
``P_pi[s][t] = sum_a pi(a|s) [P(s, a) = t]``. This module gives that chain's structure (recurrent
classes, transient states, periods) and its long-run quantities in exact rational arithmetic:

- the stationary distribution *from a given start*, defined as the Cesàro limit
  ``lim_T 1/T sum_{t<T} start P^t``. It exists for every finite chain, periodic ones included, and
  equals ``sum_C h_C mu_C`` where ``h_C`` is the probability of ever entering the recurrent class
  ``C`` and ``mu_C`` is the unique stationary distribution of ``C``;
- the discounted occupancy measure ``q_pi(s, a) = pi(a|s) sum_t gamma^t Pr(s_t = s)`` (the paper's
  section "Alignable MDPs"), solved from ``d (I - gamma P_pi) = eta``;
- the triple distribution ``sigma(s, a, s')``, the Cesàro limit of ``Pr(s_t = s, a_t = a, s_{t+1} = s')``
  (the paper's ``sigma^y_{pi_y}``), which is ``mu(s) pi(a|s) [s' = P(s, a)]``.

Policies: a *stochastic policy* is an S x A table of probabilities (rows sum to 1), a *deterministic
policy* a sequence of S action indices. Matrices are tuples of tuples of Fractions. The linear algebra
is dense Gaussian elimination over the rationals, meant for MDPs of up to a few hundred states.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .mdp import FiniteMDP
from .rationals import to_distribution

__all__ = [
    "InvalidPolicy",
    "stochastic_policy",
    "policy_chain",
    "recurrent_classes",
    "transient_states",
    "communicating_classes",
    "period",
    "is_irreducible",
    "is_ergodic",
    "stationary_distribution",
    "occupancy_measure",
    "triple_distribution",
]

Matrix = tuple[tuple[Fraction, ...], ...]


class InvalidPolicy(ValueError):
    """Raised for a malformed policy or transition matrix; the message names the entry and the fix."""


def stochastic_policy(m: FiniteMDP, pi: Sequence[Any]) -> Matrix:
    """``pi`` as an exact S x A table of probabilities; a deterministic policy becomes point masses."""
    n, k = m.n_states, m.n_actions
    if isinstance(pi, np.ndarray):
        pi = pi.tolist()
    if isinstance(pi, (str, bytes)) or not isinstance(pi, Sequence) or len(pi) != n:
        raise InvalidPolicy(f"policy: expected {n} entries (one per state), got {pi!r:.80}")
    if all(isinstance(a, (int, np.integer)) and not isinstance(a, bool) for a in pi):
        for s, a in enumerate(pi):
            if not 0 <= a < k:
                raise InvalidPolicy(f"policy[{s}]: action {a} is out of range; actions are 0..{k - 1}")
        return tuple(tuple(Fraction(int(a == b)) for b in range(k)) for a in pi)
    rows = []
    for s, row in enumerate(pi):
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) != k:
            raise InvalidPolicy(f"policy[{s}]: expected an action index or a row of {k} probabilities, got {row!r:.80}")
        rows.append(to_distribution(row, f"policy[{s}]", InvalidPolicy))
    return tuple(rows)


def policy_chain(m: FiniteMDP, pi: Sequence[Any]) -> Matrix:
    """The S x S transition matrix ``P_pi[s][t] = sum_a pi(a|s) [P(s, a) = t]`` of a policy."""
    n = m.n_states
    out = []
    for s, row in enumerate(stochastic_policy(m, pi)):
        probs = [Fraction(0)] * n
        for a, p in enumerate(row):
            probs[m.transitions[s][a]] += p
        out.append(tuple(probs))
    return tuple(out)


def _matrix(P: Sequence[Sequence[Any]]) -> Matrix:
    """Validate a square stochastic matrix and return it with Fraction entries."""
    if isinstance(P, np.ndarray):
        P = P.tolist()
    n = len(P)
    if n == 0:
        raise InvalidPolicy("chain: the transition matrix is empty; a chain needs at least one state")
    rows = []
    for s, row in enumerate(P):
        if len(row) != n:
            raise InvalidPolicy(f"chain[{s}]: has {len(row)} entries, expected {n} (a square matrix)")
        rows.append(to_distribution(row, f"chain[{s}]", InvalidPolicy))
    return tuple(rows)


def _successors(P: Matrix) -> list[list[int]]:
    return [[t for t, p in enumerate(row) if p] for row in P]


def communicating_classes(P: Sequence[Sequence[Any]]) -> list[frozenset[int]]:
    """The strongly connected components of the chain's support graph, ordered by smallest state."""
    succ = _successors(_matrix(P))
    n = len(succ)
    rows = [s for s, ts in enumerate(succ) for _ in ts]
    cols = [t for ts in succ for t in ts]
    graph = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=True, connection="strong")
    classes: dict[int, set[int]] = {}
    for s, label in enumerate(labels):
        classes.setdefault(int(label), set()).add(s)
    return sorted((frozenset(c) for c in classes.values()), key=min)


def recurrent_classes(P: Sequence[Sequence[Any]]) -> list[frozenset[int]]:
    """The closed communicating classes (no probability leaves them), ordered by smallest state."""
    succ = _successors(_matrix(P))
    return [c for c in communicating_classes(P) if all(t in c for s in c for t in succ[s])]


def transient_states(P: Sequence[Sequence[Any]]) -> frozenset[int]:
    """States in no recurrent class: the chain leaves them for good with probability 1."""
    recurrent = set().union(*recurrent_classes(P))
    return frozenset(range(len(P))) - recurrent


def period(P: Sequence[Sequence[Any]], states: Iterable[int] | None = None) -> int:
    """The period (gcd of cycle lengths) of a communicating class; ``states=None`` means all states.

    Computed from BFS levels ``l`` from one state: the gcd of ``l(u) + 1 - l(v)`` over the class's
    edges ``u -> v``.
    """
    succ = _successors(_matrix(P))
    cls = set(range(len(succ))) if states is None else set(states)
    if not cls or not cls <= set(range(len(succ))):
        raise InvalidPolicy(f"states: {sorted(cls)} is not a non-empty set of states 0..{len(succ) - 1}")
    root = min(cls)
    level = {root: 0}
    queue = deque([root])
    g = 0
    while queue:
        u = queue.popleft()
        for v in succ[u]:
            if v not in cls:
                continue
            if v not in level:
                level[v] = level[u] + 1
                queue.append(v)
            else:
                g = math.gcd(g, level[u] + 1 - level[v])
    if len(level) != len(cls) or g == 0 or any(root not in _reach(succ, s, cls) for s in cls):
        raise InvalidPolicy(f"states: {sorted(cls)} is not a communicating class with a cycle; period undefined")
    return g


def _reach(succ: list[list[int]], start: int, within: set[int]) -> set[int]:
    seen, stack = {start}, [start]
    while stack:
        for v in succ[stack.pop()]:
            if v in within and v not in seen:
                seen.add(v)
                stack.append(v)
    return seen


def is_irreducible(P: Sequence[Sequence[Any]]) -> bool:
    """Every state reaches every state."""
    return len(communicating_classes(P)) == 1


def is_ergodic(P: Sequence[Sequence[Any]]) -> bool:
    """Irreducible and aperiodic (period 1), the paper's definition of ergodic."""
    return is_irreducible(P) and period(P) == 1


def _solve(a: list[list[Fraction]], b: list[Fraction]) -> list[Fraction]:
    """Solve the non-singular system ``a x = b`` exactly (Gaussian elimination over the rationals)."""
    n = len(b)
    rows = [list(r) + [v] for r, v in zip(a, b)]
    for col in range(n):
        pivot = next(r for r in range(col, n) if rows[r][col])
        rows[col], rows[pivot] = rows[pivot], rows[col]
        top = rows[col]
        inv = 1 / top[col]
        for r in range(n):
            if r != col and rows[r][col]:
                f = rows[r][col] * inv
                rows[r] = [x - f * y for x, y in zip(rows[r], top)]
    return [rows[i][n] / rows[i][i] for i in range(n)]


def _class_stationary(P: Matrix, cls: Sequence[int]) -> list[Fraction]:
    """The unique ``mu`` on an irreducible closed class with ``mu P = mu`` and ``sum mu = 1``."""
    k = len(cls)
    # columns of (P_C - I)^T, with the last equation replaced by the normalisation sum(mu) = 1
    a = [[P[cls[j]][cls[i]] - (i == j) for j in range(k)] for i in range(k)]
    a[-1] = [Fraction(1)] * k
    return _solve(a, [Fraction(0)] * (k - 1) + [Fraction(1)])


def _distribution(start: int | Sequence[Any], n: int) -> list[Fraction]:
    if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
        if not 0 <= start < n:
            raise InvalidPolicy(f"start: state {start} is out of range; states are 0..{n - 1}")
        return [Fraction(int(s == start)) for s in range(n)]
    if isinstance(start, (str, bytes)) or not isinstance(start, Sequence) or len(start) != n:
        raise InvalidPolicy(f"start: expected a state index or {n} probabilities, got {start!r:.80}")
    return list(to_distribution(start, "start", InvalidPolicy))


def stationary_distribution(P: Sequence[Sequence[Any]], start: int | Sequence[Any]) -> tuple[Fraction, ...]:
    """The Cesàro limit ``lim_T 1/T sum_{t<T} start P^t``, exact; defined for periodic chains too.

    ``start`` is a state index or a distribution. The limit is ``sum_C h_C mu_C`` over recurrent classes
    ``C``: ``h_C`` is the start mass in ``C`` plus the mass absorbed into ``C`` from the transient states
    (``y R``, with ``y (I - Q) = start_T`` the expected visits to transient states).
    """
    P = _matrix(P)
    n = len(P)
    dist = _distribution(start, n)
    transient = sorted(transient_states(P))
    visits = [Fraction(0)] * n
    if transient:
        # y (I - Q) = start_T, i.e. (I - Q)^T y = start_T
        a = [[(i == j) - P[transient[j]][transient[i]] for j in range(len(transient))] for i in range(len(transient))]
        for s, y in zip(transient, _solve(a, [dist[s] for s in transient])):
            visits[s] = y
    out = [Fraction(0)] * n
    for cls in recurrent_classes(P):
        members = sorted(cls)
        mass = sum(dist[s] for s in members) + sum(visits[s] * P[s][t] for s in transient for t in members)
        if mass:
            for s, mu in zip(members, _class_stationary(P, members)):
                out[s] = mass * mu
    return tuple(out)


def occupancy_measure(m: FiniteMDP, pi: Sequence[Any]) -> Matrix:
    """``q_pi(s, a) = pi(a|s) sum_t gamma^t Pr(s_t = s)`` from ``m.initial`` (unnormalised: sums to 1/(1-gamma))."""
    policy = stochastic_policy(m, pi)
    P = policy_chain(m, policy)
    n, g = m.n_states, m.gamma
    # d (I - gamma P) = eta, i.e. (I - gamma P)^T d = eta
    d = _solve([[(i == j) - g * P[j][i] for j in range(n)] for i in range(n)], list(m.initial))
    return tuple(tuple(d[s] * p for p in row) for s, row in enumerate(policy))


def triple_distribution(
    m: FiniteMDP, pi: Sequence[Any], start: int | Sequence[Any] | None = None
) -> dict[tuple[int, int, int], Fraction]:
    """``sigma(s, a, s')``: the Cesàro limit of ``Pr(s_t = s, a_t = a, s_{t+1} = s')`` (paper, Section 4).

    Equal to ``mu(s) pi(a|s) [s' = P(s, a)]`` with ``mu`` the Cesàro stationary distribution from
    ``start`` (default ``m.initial``). Only triples of positive probability are listed.
    """
    policy = stochastic_policy(m, pi)
    mu = stationary_distribution(policy_chain(m, policy), m.initial if start is None else start)
    return {
        (s, a, m.transitions[s][a]): mu[s] * p for s, row in enumerate(policy) for a, p in enumerate(row) if mu[s] and p
    }
