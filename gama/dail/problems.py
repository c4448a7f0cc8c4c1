"""The paper's six DAIL problems (section 6 and the appendix "Environments and DAIL tasks") as validated data.

A :class:`Problem` names a pair (self and expert domains), the order in which its alignment tasks are taken
(the first N of :data:`WALL_ORDER` for N alignment tasks, so that the task sets of the alignment-complexity curve
are nested) and its target tasks. Every target task is scored by :func:`task_score` on the episode's last
``info``: reach and push score 1 for a success and 0 otherwise, write scores the fraction of its vertices
reached; :func:`normalised` turns a score into the paper's scale (0 = a uniform-random policy, 1 = the self
domain's expert).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gama.domains import get_pair
from gama.envs.reacher import WRITE_WAYPOINTS
from gama.errors import UnknownName, UsageError

__all__ = [
    "WALL_ORDER",
    "CRITERIA",
    "Problem",
    "PROBLEMS",
    "get_problem",
    "sanity_problem",
    "task_kind",
    "task_score",
    "normalised",
]

# The 12 wall goals in the order alignment tasks are added. Every block of four covers the four directions
# (e, w, n, s); the first block already covers the three radii; over the three blocks each direction takes each
# radius once. So N = 1 is one goal, N = 2 two opposite goals, N = 4 every direction and radius, N = 12 all.
WALL_ORDER: tuple[str, ...] = (
    "wall-0.20-e",
    "wall-0.20-w",
    "wall-0.15-n",
    "wall-0.25-s",
    "wall-0.25-e",
    "wall-0.15-w",
    "wall-0.20-n",
    "wall-0.15-s",
    "wall-0.15-e",
    "wall-0.25-w",
    "wall-0.25-n",
    "wall-0.20-s",
)
_CORNERS = tuple(f"corner-{r}-{d}" for r in ("0.15", "0.20", "0.25") for d in ("ne", "nw", "sw", "se"))


@dataclass(frozen=True)
class Problem:
    """One DAIL problem: align ``pair`` on the first N of ``alignment_order``, then imitate on ``targets``.

    Attributes:
        name: the paper's name, e.g. ``"D-R2R"``.
        pair: the registered pair (self domain first): its domains must both have every task named here.
        alignment_order: alignment tasks in the order they are added (N tasks = the first N).
        targets: the target tasks, scored by :func:`task_score`.
        description: one line for ``gama problems``.
    """

    name: str
    pair: str
    alignment_order: tuple[str, ...]
    targets: tuple[str, ...]
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "alignment_order", tuple(self.alignment_order))
        object.__setattr__(self, "targets", tuple(self.targets))
        pair = get_pair(self.pair)
        x, y = pair.domains
        for field, tasks, table in (
            ("alignment_order", self.alignment_order, "alignment_tasks"),
            ("targets", self.targets, "target_tasks"),
        ):
            if not tasks:
                raise UsageError(f"problem {self.name!r}: {field} names no task")
            if len(set(tasks)) != len(tasks):
                raise UsageError(f"problem {self.name!r}: {field} names a task twice: {list(tasks)}")
            for domain in (x, y):
                missing = [t for t in tasks if t not in getattr(domain, table)]
                if missing:
                    raise UsageError(
                        f"problem {self.name!r}: domain {domain.name!r} has no {table[:-6]} task "
                        f"{missing[0]!r}; choose from: {', '.join(getattr(domain, table))}"
                    )

    @property
    def self_domain(self) -> str:
        return get_pair(self.pair).self_domain

    @property
    def expert_domain(self) -> str:
        return get_pair(self.pair).expert_domain

    def alignment_tasks(self, n: int) -> tuple[str, ...]:
        """The first ``n`` alignment tasks (the paper's N), nested in ``n``."""
        if not 1 <= n <= len(self.alignment_order):
            raise UsageError(
                f"problem {self.name!r} has {len(self.alignment_order)} alignment tasks; N must be in "
                f"1..{len(self.alignment_order)}, got {n}"
            )
        return self.alignment_order[:n]

    def to_dict(self) -> dict[str, Any]:
        """The problem as JSON-ready data, with its domains and each target's success criterion spelled out."""
        return {
            "name": self.name,
            "pair": self.pair,
            "self_domain": self.self_domain,
            "expert_domain": self.expert_domain,
            "alignment_order": list(self.alignment_order),
            "targets": list(self.targets),
            "description": self.description,
            "success": {kind: CRITERIA[kind] for kind in dict.fromkeys(task_kind(t) for t in self.targets)},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Problem:
        """The inverse of :meth:`to_dict`; the derived entries (domains, criteria) must agree with the pair's."""
        fields = ("name", "pair", "alignment_order", "targets", "description")
        derived = ("self_domain", "expert_domain", "success")
        unknown = sorted(set(data) - set(fields) - set(derived))
        if unknown:
            raise UsageError(f"unknown problem fields {unknown}; known fields: {list(fields + derived)}")
        missing = [f for f in fields[:4] if f not in data]
        if missing:
            raise UsageError(f"a problem needs the fields {list(fields[:4])}; missing {missing}")
        problem = cls(**{f: data[f] for f in fields if f in data})
        wrong = [f for f in derived if f in data and data[f] != problem.to_dict()[f]]
        if wrong:
            raise UsageError(
                f"problem {problem.name!r}: {wrong[0]} is {data[wrong[0]]!r}, but pair {problem.pair!r} "
                f"gives {problem.to_dict()[wrong[0]]!r}"
            )
        return problem


_R2R, _R2P = "the 12 corner goals (12 new reach targets)", "push the block to the destination"
PROBLEMS: dict[str, Problem] = {
    p.name: p
    for p in (
        Problem("D-R2R", "reach2-dyn", WALL_ORDER, _CORNERS, f"dynamics: reach2 <- reach2 with noisy dynamics; {_R2R}"),
        Problem(
            "D-R2P", "reach2-dyn", WALL_ORDER, ("push",), f"dynamics: reach2 <- reach2 with noisy dynamics; {_R2P}"
        ),
        Problem("E-R2R", "reach2-reach3", WALL_ORDER, _CORNERS, f"embodiment: reach2 <- reach3; {_R2R}"),
        Problem("E-R2P", "reach2-reach3", WALL_ORDER, ("push",), f"embodiment: reach2 <- reach3; {_R2P}"),
        Problem(
            "V-R2R", "reach2-reach2tp1", WALL_ORDER, _CORNERS, f"viewpoint: reach2 <- 30-degree third person; {_R2R}"
        ),
        Problem(
            "V-R2W",
            "reach2-reach2tp2",
            WALL_ORDER,
            ("write",),
            "viewpoint: reach2 <- 180-degree third person; trace the letters' 7 vertices",
        ),
    )
}


def get_problem(name: str) -> Problem:
    if name not in PROBLEMS:
        raise UnknownName(f"unknown problem {name!r}; known problems: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]


CRITERIA: dict[str, str] = {
    "reach": "1 if the fingertip ends the episode within 0.05 of the goal (the env's info['is_success']), else 0",
    "push": "1 if the block comes within 0.05 of the destination (the episode then ends; info['is_success']), else 0",
    "write": f"the fraction of the {len(WRITE_WAYPOINTS)} vertices reached in order within 0.075 "
    "(info['waypoints_reached'] / 7) within the 500-step horizon",
}


def sanity_problem(name: str) -> str:
    """The first problem with ``name``'s self domain and target tasks: SAC on the true reward (the transfer
    baselines' sanity row) sees neither the expert domain nor its demonstrations, so on all those problems it is
    one run and one scoring, kept under this name (D-R2R for the three reach problems, D-R2P for push)."""
    same = (get_problem(name).self_domain, get_problem(name).targets)
    return next(p.name for p in PROBLEMS.values() if (p.self_domain, p.targets) == same)


def task_kind(task: str) -> str:
    """``"push"``, ``"write"`` or ``"reach"`` (every other reacher task is a goal to reach)."""
    return task if task in ("push", "write") else "reach"


def task_score(task: str, last_info: Mapping[str, Any]) -> float:
    """The target task's success measure in [0, 1] from the episode's last ``info`` (:data:`CRITERIA`)."""
    if task_kind(task) == "write":
        return float(last_info["waypoints_reached"]) / len(WRITE_WAYPOINTS)
    return float(bool(last_info["is_success"]))


def normalised(score: float, random_score: float, expert_score: float) -> float:
    """``(score - random) / (expert - random)``: 0 is the uniform-random policy, 1 the self expert; NaN where the
    expert is no better than random (the scale is then undefined)."""
    if not expert_score > random_score:
        return float("nan")
    return (score - random_score) / (expert_score - random_score)
