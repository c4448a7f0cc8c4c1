"""Exact optimal values, optimal actions, optimal policies and the paper's optimality function ``O_M``.

**Solving.** Policy iteration whose every decision is exact. A float policy iteration proposes a
deterministic policy; its values are computed *exactly* from the policy's functional graph
(:func:`policy_values`); then each Bellman comparison ``Q(s, a)`` vs ``V(s)`` is
decided either by a float filter with a rigorous rounding-error bound (when the float gap is larger
than ``1e-14`` times the magnitudes involved, the sign is certain) or, for the near-ties the filter
cannot certify, by exact rational arithmetic. A strictly improving action found exactly triggers an
exact improvement step, so a float tie decided wrongly costs time, never a wrong answer.

**Optimal policies.** By the performance-difference identity
``J(pi) - J* = sum_s d_pi(s) sum_a pi(a|s) (Q*(s, a) - V*(s))``, with ``d_pi(s) = sum_t gamma^t Pr(s_t = s)``
and every term ``<= 0``, a (stochastic) policy maximises ``J(pi) = E_eta[sum_t gamma^t R]`` iff it
plays only ``Q*``-optimal actions at the states it visits (``d_pi(s) > 0``: reachable from
``supp(eta)`` along edges it plays, since ``gamma > 0``). :func:`is_optimal_policy` checks exactly this.

**The optimality function** (paper, Section 3): ``O_M(s, a) = 1`` iff some optimal policy has
``(s, a)`` in the support of its occupancy measure ``q_pi(s, a) = pi(a|s) d_pi(s)``. Exactly::

    O_M(s, a) = 1  <=>  Q*(s, a) = V*(s)  and  s is reachable from supp(eta) along optimal edges
                        (s', a', P(s', a')) with Q*(s', a') = V*(s').

(=>) An optimal ``pi`` with ``q_pi(s, a) > 0`` visits ``s`` and plays ``a`` there, so ``a`` is optimal at
``s``; the path by which it reaches ``s`` uses edges it plays at visited states, all optimal.
(<=) The policy uniform over the optimal actions at every state is optimal (it plays only optimal
actions) and visits every state reachable along optimal edges, playing each optimal action there.
A deterministic policy suffices too: follow a shortest optimal path from ``supp(eta)`` to ``s``, play
``a`` at ``s`` and any optimal action elsewhere; so the brute force over deterministic policies in the
tests computes the same function.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from fractions import Fraction
from typing import Any, TypeVar

import numpy as np

from .chains import InvalidPolicy, stochastic_policy
from .mdp import FiniteMDP
from .progress import Progress

__all__ = [
    "MAX_EXACT_BITS",
    "ExactSizeError",
    "policy_values",
    "optimal_values",
    "q_values",
    "optimal_actions",
    "optimality",
    "optimal_reachable_states",
    "reachable_along",
    "is_optimal_policy",
    "optimal_policy",
]

T = TypeVar("T")
# float filter margin: > 9x the worst-case relative rounding error of r + gamma * v (about 5 ulps)
MARGIN = 1e-14
TINY = 1e-300  # absolute slack for underflow

MAX_EXACT_BITS = 2**30
"""The most bits (numerators and denominators together, 128 MiB) the exact values of one policy may take.

Exact values can be far larger than the file that defines them: with ``gamma = p/q``, a value ``L`` steps
from its cycle has a denominator up to ``q**L``, so a 1.4 MB chain of 10^5 states with ``gamma = 1/2``
has 5 * 10^9 bits of values (600 MB), and a longer chain would exhaust any machine's memory. Past this
bound the solver stops with :class:`ExactSizeError` instead; raise it here for a larger machine."""


class ExactSizeError(ValueError):
    """The exact values of an MDP would take more than :data:`MAX_EXACT_BITS`: refused, not run out of memory."""


def _cached(m: FiniteMDP, key: str, compute: Callable[[], T]) -> T:
    """The solver's facts, in the MDP's memo (:meth:`FiniteMDP.memo`)."""
    return m.memo(("solve", key), compute)


def policy_values(m: FiniteMDP, policy: Sequence[int]) -> tuple[Fraction, ...]:
    """Exact values ``V^pi`` of a deterministic policy (``policy[s]`` an action index).

    The policy's successor map is a functional graph: every path ends in a cycle. A cycle
    ``c_0 .. c_{L-1}`` has ``V(c_0) = sum_k gamma^k r(c_k) / (1 - gamma^L)``; every other state
    follows from ``V(s) = r(s) + gamma V(next(s))``.
    """
    n, k = m.n_states, m.n_actions
    if len(policy) != n:
        raise InvalidPolicy(f"policy: has {len(policy)} entries, the MDP has {n} states")
    for s, a in enumerate(policy):
        if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not 0 <= a < k:
            raise InvalidPolicy(f"policy[{s}]: {a!r} is not an action index 0..{k - 1}")
    values: list[Fraction | None] = [None] * n
    with Progress("exact values", unit="state") as progress:
        _evaluate(m, [int(a) for a in policy], values, range(n), progress)
    return tuple(values)  # type: ignore[arg-type]


def _integer_rewards(m: FiniteMDP) -> tuple[int, list[list[int]]]:
    """``(L, rho)`` with ``R(s, a) = rho[s][a] / L``: ``L`` is the lcm of the reward denominators."""
    lcm = math.lcm(*{r.denominator for row in m.rewards for r in row})
    if lcm == 1:
        return 1, [[r.numerator for r in row] for row in m.rewards]
    return lcm, [[r.numerator * (lcm // r.denominator) for r in row] for row in m.rewards]


def _reduced(num: int, den: int) -> Fraction:
    """The Fraction ``num/den`` for ``num/den`` already in lowest terms with ``den > 0``.

    Skips the gcd that ``Fraction(num, den)`` would recompute (the dominant cost of large solves);
    callers guarantee lowest terms, which the tests check against normalised Fractions.
    """
    f = object.__new__(Fraction)
    f._numerator, f._denominator = num, den  # type: ignore[attr-defined]
    return f


def _evaluate(
    m: FiniteMDP, policy: Sequence[int], values: list[Fraction | None], todo: Iterable[int], progress: Progress
) -> None:
    """Fill ``values[s]`` for ``s`` in ``todo``; the other entries must already hold their exact values
    and their policy paths must avoid ``todo``. Counts each value in ``progress``; :class:`ExactSizeError`
    once the values filled pass :data:`MAX_EXACT_BITS`.

    Cycle values are computed with Fractions. Along the trees hanging off the cycles, with
    ``gamma = p/q``, ``R(s) = rho/L`` and ``V(t) = a/b`` in lowest terms,
    ``V(s) = R(s) + gamma V(t) = N / D`` with ``N = rho q b + p L a`` and ``D = L q b``. Since
    ``N = p L a (mod b)`` and ``gcd(a, b) = 1``, ``gcd(N, b) = gcd(p L, b)``; and ``gcd(N, D)`` divides
    ``G = gcd(p L, b) gcd(N, L q)``, so ``gcd(N, D) = gcd(N mod G, D mod G, G)``: only remainders by
    small numbers, instead of a gcd of two large integers per state.
    """
    p, q = m.gamma.numerator, m.gamma.denominator
    lcm, rho = _cached(m, "integer rewards", lambda: _integer_rewards(m))
    pl, lq = p * lcm, lcm * q
    succ = [m.transitions[s][a] for s, a in enumerate(policy)]
    state_of = [2] * len(policy)  # 0 to do, 1 on the current path, 2 done
    todo = list(todo)
    for s in todo:
        state_of[s] = 0
    size = 0  # bits of the values filled so far

    def filled(c: int) -> None:
        nonlocal size
        state_of[c] = 2
        size += values[c].numerator.bit_length() + values[c].denominator.bit_length()  # type: ignore[union-attr]
        progress.update()
        if size > MAX_EXACT_BITS:
            raise ExactSizeError(_too_large(m, sum(state_of[s] == 2 for s in todo), len(todo)))

    for start in todo:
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
                total += weight * m.rewards[c][policy[c]]
                weight *= m.gamma
            values[cycle[0]] = total / (1 - weight)
            filled(cycle[0])
            for c in reversed(cycle[1:]):
                values[c] = m.rewards[c][policy[c]] + m.gamma * values[succ[c]]
                filled(c)
        for c in reversed(path):
            v = values[succ[c]]
            a, b = v.numerator, v.denominator  # type: ignore[union-attr]
            num, den = rho[c][policy[c]] * q * b + pl * a, lq * b
            g = math.gcd(pl, b % pl) * math.gcd(num % lq, lq)
            if g > 1:
                g = math.gcd(num % g, den % g, g)
                num, den = num // g, den // g
            values[c] = _reduced(num, den)
            filled(c)


def _too_large(m: FiniteMDP, done: int, todo: int) -> str:
    digits = int(m.gamma.denominator.bit_length() * math.log10(2)) + 1
    return (
        f"the exact values pass {MAX_EXACT_BITS:,} bits (about {int(MAX_EXACT_BITS * math.log10(2)):,} digits) after "
        f"{done:,} of {todo:,} states: with gamma = p/q (here q has about {digits:,} digits), a value L steps from "
        "a cycle has a denominator up to q**L; give the MDP shorter paths or a gamma with fewer digits, or raise "
        "alignability.solve.MAX_EXACT_BITS on a machine with more memory"
    )


def _ancestors(m: FiniteMDP, policy: Sequence[int], changed: Iterable[int]) -> list[int]:
    """States whose policy path passes through a state in ``changed`` (the states whose value may change)."""
    preds: list[list[int]] = [[] for _ in policy]
    for s, a in enumerate(policy):
        preds[m.transitions[s][a]].append(s)
    seen = set(changed)
    stack = list(seen)
    while stack:
        for p in preds[stack.pop()]:
            if p not in seen:
                seen.add(p)
                stack.append(p)
    return sorted(seen)


def _float_rewards(m: FiniteMDP) -> np.ndarray | None:
    """Rewards as floats (correctly rounded), or None when one is too large (then everything runs exactly)."""
    lcm, rho = _cached(m, "integer rewards", lambda: _integer_rewards(m))
    try:  # float(int) is correctly rounded; a ratio needs int true division, also correctly rounded
        r = np.array(rho, dtype=float) if lcm == 1 else _to_floats(x for row in m.rewards for x in row)
    except OverflowError:
        return None
    if r is None or np.abs(r).max() >= 1e300:
        return None
    return r.reshape(m.n_states, m.n_actions)


def _to_floats(values: Iterable[Fraction]) -> np.ndarray | None:
    """Correctly rounded floats (int true division is), or None on overflow."""
    try:
        return np.array([x.numerator / x.denominator for x in values], dtype=float)
    except OverflowError:
        return None


def _float_policy_values(succ: np.ndarray, reward: np.ndarray, g: float) -> np.ndarray:
    """Float ``V^pi`` of a deterministic policy by pointer jumping: after ``k`` rounds
    ``v(s) = sum_{i < 2^k} g^i r(succ^i(s))``; stop when the tail ``g^(2^k) |V|`` is negligible."""
    v, jump, weight = reward.copy(), succ.copy(), g
    while weight > 1e-18 * (1 - g):
        v = v + weight * v[jump]
        jump = jump[jump]
        weight *= weight
    return v


def _float_policy(m: FiniteMDP, r: np.ndarray, max_iter: int = 200) -> list[int]:
    """A (numerically) optimal deterministic policy by float policy iteration: only a proposal."""
    nxt = m.next_state
    g = float(m.gamma)
    policy = r.argmax(axis=1)
    rows = np.arange(m.n_states)
    for _ in range(max_iter):
        v = _float_policy_values(nxt[rows, policy], r[rows, policy], g)
        q = r + g * v[nxt]
        best = q.argmax(axis=1)
        keep = q[rows, policy] >= q[rows, best] - 1e-12 * (1 + np.abs(v))
        new = np.where(keep, policy, best)
        if np.array_equal(new, policy):
            break
        policy = new
    return [int(a) for a in policy]


def _certainly_below(m: FiniteMDP, r: np.ndarray | None, vf: np.ndarray | None) -> np.ndarray:
    """Boolean (S, A): pairs where ``r(s, a) + gamma v(P(s, a)) < v(s)`` is certain from floats.

    ``vf`` holds the correctly rounded ``float(v)``; each float operation adds one rounding, so the float
    ``q`` is within about 5 ulps of ``|r| + |gamma v|`` of the exact one; ``MARGIN`` is far above that.
    Pairs not certified here are decided exactly by the caller.
    """
    if r is None or vf is None:
        return np.zeros((m.n_states, m.n_actions), dtype=bool)
    future = float(m.gamma) * vf[m.next_state]
    q = r + future
    q_err = MARGIN * (np.abs(r) + np.abs(future)) + TINY
    v_err = MARGIN * np.abs(vf) + TINY
    with np.errstate(invalid="ignore", over="ignore"):
        return np.isfinite(q_err) & np.isfinite(v_err)[:, None] & (q + q_err < (vf - v_err)[:, None])


def _exact_q(m: FiniteMDP, v: Sequence[Fraction], s: int, a: int) -> Fraction:
    return m.rewards[s][a] + m.gamma * v[m.transitions[s][a]]


def _sign_of_advantage(m: FiniteMDP, v: Sequence[Fraction], policy: Sequence[int], s: int, a: int) -> int:
    """The sign of ``Q(s, a) - V(s)`` under the values ``v`` of ``policy``, exactly.

    With equal rewards it is the sign of ``V(P(s, a)) - V(P(s, policy[s]))`` (gamma > 0): a comparison,
    cheaper than rational additions.
    """
    p = policy[s]
    if m.rewards[s][a] == m.rewards[s][p]:
        x, y = v[m.transitions[s][a]], v[m.transitions[s][p]]
    else:
        x, y = _exact_q(m, v, s, a), v[s]
    return (x > y) - (x < y)


def _solve(m: FiniteMDP) -> tuple[tuple[Fraction, ...], np.ndarray]:
    """Exact ``V*`` and the exact (S, A) mask ``Q*(s, a) == V*(s)``, by exactly checked policy iteration."""
    n = m.n_states
    # floats only where gamma is a normal float below 1 (so its float has a small relative error)
    r = _float_rewards(m) if 1e-300 < float(m.gamma) < 1 else None
    if r is not None:
        policy = _float_policy(m, r)
    else:  # exact greedy start: the reward-maximising action
        policy = [max(range(m.n_actions), key=row.__getitem__) for row in m.rewards]
    values: list[Fraction | None] = [None] * n
    todo: Sequence[int] = range(n)
    vf: np.ndarray | None = np.zeros(n)
    with Progress("solving exactly") as progress:
        for rounds in itertools.count(1):  # each round improves the policy strictly: they end
            progress.update(0, round=rounds)
            _evaluate(m, policy, values, todo, progress)
            update = _to_floats(values[s] for s in todo)  # type: ignore[misc]
            if update is None or vf is None:
                vf = None
            else:
                vf[list(todo)] = update
            opt = ~_certainly_below(m, r, vf)
            better: dict[int, int] = {}
            for s, a in zip(*np.nonzero(opt)):
                s, a = int(s), int(a)
                if a == policy[s]:
                    continue
                sign = _sign_of_advantage(m, values, policy, s, a)  # type: ignore[arg-type]
                progress.update()
                opt[s, a] = sign == 0
                if sign > 0 and (s not in better or _exact_q(m, values, s, a) > _exact_q(m, values, s, better[s])):
                    better[s] = a
            if not better:
                return tuple(values), _read_only(opt)  # type: ignore[arg-type]
            for s, a in better.items():
                policy[s] = a
            todo = _ancestors(m, policy, better)


def _solution(m: FiniteMDP) -> tuple[tuple[Fraction, ...], np.ndarray]:
    return _cached(m, "solution", lambda: _solve(m))


def optimal_values(m: FiniteMDP) -> tuple[Fraction, ...]:
    """``V*(s)`` for every state, exact."""
    return _solution(m)[0]


def q_values(m: FiniteMDP) -> tuple[tuple[Fraction, ...], ...]:
    """``Q*(s, a) = R(s, a) + gamma V*(P(s, a))``, exact."""
    v = optimal_values(m)
    return _cached(
        m, "q", lambda: tuple(tuple(_exact_q(m, v, s, a) for a in range(m.n_actions)) for s in range(m.n_states))
    )


def optimal_actions(m: FiniteMDP) -> np.ndarray:
    """Boolean (S, A) array (read-only): ``Q*(s, a) == V*(s)``, decided exactly."""
    return _solution(m)[1]


def optimal_policy(m: FiniteMDP) -> tuple[int, ...]:
    """A deterministic policy optimal from every state: the first optimal action of each state."""
    return tuple(int(np.argmax(row)) for row in optimal_actions(m))


def reachable_along(
    m: FiniteMDP, actions: Sequence[Iterable[int]], sources: Iterable[int] | None = None
) -> frozenset[int]:
    """The states reachable from ``sources`` (default ``supp(initial)``) along the actions ``actions[s]`` at each
    state ``s``: with a policy's supports, the states it can visit."""
    seen = {s for s, p in enumerate(m.initial) if p > 0} if sources is None else set(sources)
    queue = deque(seen)
    while queue:
        s = queue.popleft()
        for a in actions[s]:
            t = m.transitions[s][a]
            if t not in seen:
                seen.add(t)
                queue.append(t)
    return frozenset(seen)


def _reachable(m: FiniteMDP, allowed: np.ndarray) -> np.ndarray:
    """Boolean (S,): states reachable from ``supp(initial)`` along pairs ``(s, a)`` with ``allowed[s, a]``."""
    return np.isin(np.arange(m.n_states), list(reachable_along(m, [np.flatnonzero(row) for row in allowed])))


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def optimal_reachable_states(m: FiniteMDP) -> np.ndarray:
    """Boolean (S,) array (read-only): states reachable from ``supp(initial)`` along optimal actions."""
    return _cached(m, "optimal reachable", lambda: _read_only(_reachable(m, optimal_actions(m))))


def optimality(m: FiniteMDP) -> np.ndarray:
    """The paper's optimality function ``O_M`` as a boolean (S, A) array (read-only; module docstring)."""
    return _cached(m, "optimality", lambda: _read_only(optimal_actions(m) & optimal_reachable_states(m)[:, None]))


def is_optimal_policy(m: FiniteMDP, pi: Sequence[Any]) -> bool:
    """Whether ``pi`` (stochastic or deterministic) maximises ``J(pi)`` from ``m.initial``, exactly.

    True iff every action ``pi`` plays with positive probability at a state it visits is optimal
    (performance-difference identity, module docstring). Off-path states are unconstrained.
    """
    support = np.array([[p > 0 for p in row] for row in stochastic_policy(m, pi)], dtype=bool)
    visited = _reachable(m, support)
    return bool(np.all(optimal_actions(m)[visited] | ~support[visited]))
