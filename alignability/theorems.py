"""Theorems 1 and 2 of the paper as exact, checkable statements.

Theorem 1: for a reduction ``(phi, psi)``, an optimal ``pi_y`` and ``g`` with ``psi(g(a)) = a`` on the actions
optimal somewhere in ``M_y``, ``g . pi_y . phi`` is optimal in ``M_x``. Theorem 2: a reduction gives ``(f, g,
covering pi_y)`` meeting objectives 1 and 2 (=>), and ``(f, injective g, covering pi_y)`` meeting both gives a
reduction (<=). The objects they talk about, and the proofs' constructions, are in :mod:`alignability.alignments`;
their hypotheses and conclusions on one instance in :mod:`alignability.theorem_cases`.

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
from typing import Any

from .alignments import Policy, Triple, optimally_reachable
from .mdp import FiniteMDP
from .rationals import fraction_to_json
from .theorem_cases import Case, theorem1_case, theorem2_converse_case, theorem2_forward_case

__all__ = [
    "Variant",
    "TheoremCheck",
    "STATEMENTS",
    "variants",
    "evaluate",
    "check_theorem1",
    "check_theorem2_forward",
    "check_theorem2_converse",
]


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


def variants(theorem: str) -> dict[str, Variant]:
    """The theorem's statements (:data:`STATEMENTS`) and, for each hypothesis ``h`` of the weakened statement,
    the *drop-one* variant ``"without h"``: all other hypotheses hold and ``h`` fails (a counterexample to it
    shows ``h`` is needed)."""
    out = dict(STATEMENTS[theorem])
    weak, paper = out["weakened"], out["paper"]
    for h in weak.hypotheses:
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
