"""Exact optimal values, optimal actions and the paper's optimality function ``O_M``.

Values are computed by policy iteration in exact rational arithmetic. A float policy iteration
(sparse linear solves) proposes a policy; its values are then computed *exactly* from the
policy's functional graph and the Bellman optimality condition is checked exactly. Only when the
check fails does an exact improvement step run, so a float tie decided wrongly can cost time but
never a wrong answer.

The optimality function (paper, section "Alignable MDPs"): ``O_M(s, a) = 1`` iff some policy that
maximises ``J(pi) = E_eta[sum_t gamma^t R]`` has ``(s, a)`` in the support of its occupancy measure.
For a finite MDP this is exactly::

    O_M(s, a) = 1  <=>  Q*(s, a) = V*(s)  and  s is reachable from supp(eta) along edges
                         (s', a') with Q*(s', a') = V*(s').

Why: a policy is J-optimal iff it plays only Q*-optimal actions on the states it visits (a
suboptimal action at a visited state loses value with positive weight, since gamma > 0 gives
every visited state positive discounted mass), so the states it visits are reachable along optimal
edges and its support pairs are optimal pairs. Conversely the policy uniform over all optimal
actions is J-optimal and visits every such state with every optimal action.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .mdp import FiniteMDP

__all__ = [
    "policy_values",
    "optimal_values",
    "q_values",
    "optimal_actions",
    "optimality",
    "optimal_reachable_states",
]


def policy_values(m: FiniteMDP, policy: Sequence[int]) -> tuple[Fraction, ...]:
    """Exact values ``V^pi`` of a deterministic policy (``policy[s]`` an action index).

    The policy's successor map is a functional graph: every path ends in a cycle. A cycle
    ``c_0 .. c_{L-1}`` has ``V(c_0) = sum_k gamma^k r(c_k) / (1 - gamma^L)``; every other state
    follows from ``V(s) = r(s) + gamma V(next(s))``.
    """
    n, gamma = m.n_states, m.gamma
    if len(policy) != n:
        raise ValueError(f"policy: has {len(policy)} entries, the MDP has {n} states")
    succ = [m.transitions[s][policy[s]] for s in range(n)]
    reward = [m.rewards[s][policy[s]] for s in range(n)]
    values: list[Fraction | None] = [None] * n
    state_of = [0] * n  # 0 unvisited, 1 on the current path, 2 done
    for start in range(n):
        if state_of[start]:
            continue
        path, s = [], start
        while state_of[s] == 0:
            state_of[s] = 1
            path.append(s)
            s = succ[s]
        if state_of[s] == 1:  # the walk closed a new cycle at s
            split = path.index(s)
            path, cycle = path[:split], path[split:]
            total, weight = Fraction(0), Fraction(1)
            for c in cycle:
                total += weight * reward[c]
                weight *= gamma
            values[cycle[0]] = total / (1 - weight)
            for c in reversed(cycle[1:]):
                values[c] = reward[c] + gamma * values[succ[c]]
            for c in cycle:
                state_of[c] = 2
        for c in reversed(path):
            values[c] = reward[c] + gamma * values[succ[c]]
            state_of[c] = 2
    return tuple(values)  # type: ignore[arg-type]


def _float_policy(m: FiniteMDP, max_iter: int = 200) -> list[int]:
    """A (numerically) optimal deterministic policy by float policy iteration."""
    n = m.n_states
    nxt = m.next_state
    r = np.array([[float(x) for x in row] for row in m.rewards])
    g = float(m.gamma)
    policy = r.argmax(axis=1)
    rows = np.arange(n)
    for _ in range(max_iter):
        p = sp.csr_matrix((np.ones(n), (rows, nxt[rows, policy])), shape=(n, n))
        v = spla.spsolve((sp.identity(n, format="csr") - g * p).tocsc(), r[rows, policy])
        q = r + g * v[nxt]
        best = q.argmax(axis=1)
        keep = q[rows, policy] >= q[rows, best] - 1e-12 * (1 + np.abs(v))
        new = np.where(keep, policy, best)
        if np.array_equal(new, policy):
            break
        policy = new
    return [int(a) for a in policy]


def _exact_q(m: FiniteMDP, v: Sequence[Fraction]) -> tuple[tuple[Fraction, ...], ...]:
    g = m.gamma
    return tuple(tuple(r + g * v[t] for r, t in zip(rw, tr)) for rw, tr in zip(m.rewards, m.transitions))


def _solve(m: FiniteMDP) -> tuple[tuple[Fraction, ...], tuple[tuple[Fraction, ...], ...]]:
    """Exact (V*, Q*): float-proposed policy, then exact evaluation / improvement until optimal."""
    cached = m.__dict__.get("_alignability_solution")
    if cached is not None:
        return cached
    policy = _float_policy(m)
    while True:
        v = policy_values(m, policy)
        q = _exact_q(m, v)
        improved = False
        for s, row in enumerate(q):
            best = max(range(m.n_actions), key=row.__getitem__)
            if row[best] > v[s]:
                policy[s] = best
                improved = True
        if not improved:
            break
    m.__dict__["_alignability_solution"] = (v, q)  # FiniteMDP is immutable: caching is safe
    return v, q


def optimal_values(m: FiniteMDP) -> tuple[Fraction, ...]:
    """``V*(s)`` for every state, exact."""
    return _solve(m)[0]


def q_values(m: FiniteMDP) -> tuple[tuple[Fraction, ...], ...]:
    """``Q*(s, a) = R(s, a) + gamma V*(P(s, a))``, exact."""
    return _solve(m)[1]


def optimal_actions(m: FiniteMDP) -> np.ndarray:
    """Boolean (S, A) array: ``Q*(s, a) == V*(s)``, decided exactly."""
    v, q = _solve(m)
    return np.array([[qa == v[s] for qa in row] for s, row in enumerate(q)], dtype=bool)


def optimal_reachable_states(m: FiniteMDP) -> np.ndarray:
    """Boolean (S,) array: states reachable from ``supp(initial)`` along optimal actions."""
    opt = optimal_actions(m)
    seen = np.zeros(m.n_states, dtype=bool)
    queue = deque(s for s, p in enumerate(m.initial) if p > 0)
    seen[list(queue)] = True
    while queue:
        s = queue.popleft()
        for a in np.flatnonzero(opt[s]):
            t = m.transitions[s][a]
            if not seen[t]:
                seen[t] = True
                queue.append(t)
    return seen


def optimality(m: FiniteMDP) -> np.ndarray:
    """The paper's optimality function ``O_M`` as a boolean (S, A) array (see module docstring)."""
    return optimal_actions(m) & optimal_reachable_states(m)[:, None]
