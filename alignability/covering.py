"""Counting independent choices that must cover a set (eq. 2, surjectivity), in closed form.

Given the images of the other states, the states of ``M_x`` without an optimal in-edge from another state
choose their images independently, each from its own candidates; a choice is part of a reduction iff the
images together cover the states of ``M_y`` that eq. 2 still asks for. By inclusion-exclusion the number of
such choices is ``sum over W ⊆ U of (-1)^|W| prod_s |d_s minus W|`` (``d_s`` the candidates, ``U`` the states
still to cover). It factorises over *blocks*: the states to cover and the candidate lists that share them
(the product splits along them, and a list without a state to cover is a constant factor). Within a
block only how many states of each *group* (the states held by the same lists) ``W`` takes matters.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Sequence
from itertools import product

__all__ = ["covering_count"]


def covering_count(domains: Sequence[Sequence[int]], cover: set[int], max_terms: int = 1_000_000) -> int | None:
    """How many ways to pick one value from each of ``domains`` so that every value of ``cover`` is picked;
    None where a block's sum has more than ``max_terms`` terms."""
    lists = Counter(tuple(d) for d in domains)  # equal lists, with their multiplicities
    holders: dict[int, list[int]] = defaultdict(list)  # value to cover -> the lists holding it
    kinds = list(lists)
    for i, d in enumerate(kinds):
        for t in d:
            if t in cover:
                holders[t].append(i)
    if len(holders) < len(cover):
        return 0
    parent = list(range(len(kinds)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for held in holders.values():
        for i in held[1:]:
            parent[root(i)] = root(held[0])
    total = 1
    blocks: dict[int, list[int]] = defaultdict(list)
    for i, d in enumerate(kinds):
        if any(t in cover for t in d):
            blocks[root(i)].append(i)
        else:
            total *= len(d) ** lists[d]
    groups: dict[int, Counter[tuple[int, ...]]] = defaultdict(Counter)
    for held in holders.values():
        groups[root(held[0])][tuple(held)] += 1
    for b, members in blocks.items():
        ways = _block(members, groups[b], kinds, lists, max_terms)
        if ways is None:
            return None
        total *= ways
    return total


def _block(
    members: list[int],
    groups: Counter[tuple[int, ...]],
    kinds: list[tuple[int, ...]],
    lists: Counter[tuple[int, ...]],
    max_terms: int,
) -> int | None:
    """The inclusion-exclusion sum of one block: ``groups`` maps the lists holding a value to how many values
    they hold alike."""
    held = list(groups)
    sizes = [groups[h] for h in held]
    if math.prod(n + 1 for n in sizes) > max_terms:
        return None
    total = 0
    for taken in product(*(range(n + 1) for n in sizes)):
        term = 1
        for n, w in zip(sizes, taken):
            term *= (-1) ** w * math.comb(n, w)
        removed = Counter()
        for h, w in zip(held, taken):
            for i in h:
                removed[i] += w
        for i in members:
            term *= (len(kinds[i]) - removed[i]) ** lists[kinds[i]]
        total += term
    return total
