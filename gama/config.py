"""GAMA's hyperparameters (:class:`GamaConfig`) and the per-pair adjustments measured for each pair
(:data:`PAIR_DEFAULTS`); docs/gama.md says where every default comes from and why it departs from the paper."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from gama.domains import Pair, get_pair

__all__ = ["GamaConfig", "PAIR_DEFAULTS", "QUICK_GAMA"]

# Per-pair departures from GamaConfig's defaults, each measured (docs/experiments/gama-stability.md): the reachers'
# discriminators (8-dim states, 12 tasks) saturate without an R1 penalty, which slows the pendulums; their 12 expert
# policies need more fitting steps (3000 leaves ~250 per task; 40000 with the decayed rate, and without P_x, which the
# windows do not use, cost a third more than 20000 with it), which on the pendulum hurt; and one seed in five settles on
# the other elbow branch, which a second restart kept by GAMA loss avoids. Every pair's discriminators compare windows
# of the demonstrations themselves (so that the fitted models' errors do not separate real from fake); pen<->pen's and
# the reachers' see each later state as its scaled step (so that a velocity error shows against the step it should
# predict), which did not help pen<->cart. The pendulums' windows are three steps long (their maps' error is in the
# velocity, which one step of 0.05 s barely shows). pen<->pen's second restart replaces the one seed in five that
# plateaus high, by its GAMA loss. Where two restarts agree (0.016-0.045 apart, against about 1 for another branch),
# their mean map beat the kept one on 19 of the 20 reacher and pen<->pen seeds of Table 1's two data sets. pen<->pen's
# and the reachers' align stage is half the paper-sized 20000 steps, and the reachers fit their 12 policies as one
# batched model: on Table 1's 5 seeds their error stayed within a seed's spread of the longer stage's
# (docs/benchmarks.md, "Fewer alignment steps"), where pen<->cart's did not.
_SCALED_STEPS = {"demo_discriminator": True, "transition_features": True}
_RESTART_MEAN = {"restarts": 2, "average_restarts_within": 0.25}
_HALF_ALIGN = {"align_steps": 10000}
_REACHER = {
    "grad_penalty": 10.0,
    "discriminator_lr": 1e-3,
    "model_steps": 40000,
    "batched_models": True,
    **_RESTART_MEAN,
    **_SCALED_STEPS,
    **_HALF_ALIGN,
}
_DEMO_WINDOWS = {"discriminator_steps": 3, "demo_discriminator": True}
PAIR_DEFAULTS: dict[str, dict[str, Any]] = {
    "pen-pen": {**_DEMO_WINDOWS, **_SCALED_STEPS, **_RESTART_MEAN, **_HALF_ALIGN},
    "pen-cart": _DEMO_WINDOWS,
    "pen-cart50": _DEMO_WINDOWS,
    "reach2-reach2tp1": _REACHER,
    "reach2-reach2tp2": _REACHER,
    # the DAIL problems' other reacher pairs: the same 12 wall tasks and
    # 2-link self domain (docs/dail.md, "GAMA's settings for every pair")
    "reach2-dyn": _REACHER,
    "reach2-reach3": _REACHER,
}
# Fields that change no restart's training: how restarts are combined, and how often a run logs and checkpoints
# (a resumed run's weights do not depend on where it was checkpointed). A run directory stays resumable when they
# change.
_UNTRAINED_FIELDS = ("restarts", "average_restarts_within", "log_every", "checkpoint_every")


def _setting(default: Any, doc: str) -> Any:
    """A :class:`GamaConfig` field: its default and, as ``metadata["help"]``, what it does and why (``gama align
    --help`` prints that text for the field's flag, followed by the default)."""
    return dataclasses.field(default=default, metadata={"help": doc})


@dataclass(frozen=True)
class GamaConfig:
    """GAMA's hyperparameters; defaults follow the paper's appendix except where docs/gama.md says why not.

    Steps count minibatch updates. Like Algorithm 1's loop over tasks (with M = 1), step ``k`` of a
    stage uses alignment task ``k mod N``: one BC update of ``pi_y,Ti`` (with one of ``P_x``) in
    ``models``, and one discriminator update then one map update (1:1, as in the released code) in
    ``align``. Each field's ``dataclasses.fields(GamaConfig)[i].metadata["help"]`` says what it does (the text
    of its ``gama align`` flag); :data:`PAIR_DEFAULTS` holds each pair's departures from these defaults.
    """

    map_hidden: tuple[int, ...] = _setting(
        (200, 200),
        "hidden layer sizes of the state map f, the action map g and the inverse state map f^-1 (the paper's "
        'appendix, "GAMA model architecture")',
    )
    dynamics_hidden: tuple[int, ...] = _setting(
        (200, 200),
        "hidden layer sizes of the fitted self-domain dynamics model P_x(s, a) = s + net(s, a) (appendix); "
        "demo_discriminator's windows use no P_x, so it is then not fitted",
    )
    discriminator_hidden: tuple[int, ...] = _setting(
        (200, 200), "hidden layer sizes of each task's discriminator D_i (appendix; the released code had 64,64)"
    )
    policy_hidden: tuple[int, ...] = _setting(
        (300, 200), "hidden layer sizes of each task's fitted expert policy pi_y,Ti (appendix)"
    )
    batch_size: int = _setting(256, "transitions per minibatch, in each domain (as in the released code)")
    map_lr: float = _setting(
        3e-4,
        "Adam learning rate of f, g and f^-1; a measured departure (appendix: 1e-4; released code: 1e-5), "
        "see docs/gama.md",
    )
    discriminator_lr: float = _setting(
        3e-4, "Adam learning rate of the discriminators D_i; a measured departure (appendix: 1e-5), see docs/gama.md"
    )
    model_lr: float = _setting(
        1e-3,
        "Adam learning rate of the fitted models pi_y,Ti and P_x (the released code's rate for its dynamics model; a "
        "measured departure from the appendix's 1e-5, see docs/gama.md)",
    )
    adversarial_weight: float = _setting(
        1.0,
        "lambda, the adversarial term's weight in the maps' loss: lambda * generator BCE + BC (released code: "
        "1e-3; a measured departure, see docs/gama.md); >= 0",
    )
    grad_penalty: float = _setting(
        0.0,
        "weight of an R1 gradient penalty (Mescheder et al. 2018, on the real tuples) on the discriminators; "
        "0: none, as in the paper and the released code",
    )
    map_average: float = _setting(
        0.999,
        "decay, in [0, 1), of the exponential moving average of (f, g) that the GAMA-loss selection evaluates and "
        "the result keeps (0: the raw trained maps); not in the paper",
    )
    lr_decay: bool = _setting(
        True, "cosine decay of the map and discriminator learning rates to 0 over the align stage (not in the paper)"
    )
    model_lr_decay: bool = _setting(
        True,
        "cosine decay of the fitted models' learning rate to 0 over the models stage (not in the paper; measured, "
        "see docs/gama.md)",
    )
    select_after: float = _setting(
        0.5,
        "fraction, in [0, 1), of the align stage that passes before the lowest-GAMA-loss selection of (f, g) "
        "starts (the released code's model selection, delayed; not in the paper)",
    )
    align_patience: int = _setting(
        0,
        "an option: end the align stage once this many GAMA-loss evaluations since selection started have brought "
        "no new lowest one (0: never); the rates still decay over all align_steps, so a stopped run is the full "
        "run's prefix",
    )
    transition_features: bool = _setting(
        False,
        "an option: the discriminators see each later state s_t+1 as its step (s_t+1 - s_t), scaled by the "
        "expert steps' spread, instead of the state itself",
    )
    discriminator_steps: int = _setting(
        1,
        "an option: each D_i sees k >= 1 consecutive steps (s_0, a_0, ..., s_k), the fake window rolled out k "
        "steps through P_x; 1: the paper's (s, a, s')",
    )
    demo_discriminator: bool = _setting(
        False,
        "an option: each D_i compares f of k + 1 consecutive self demonstration states with k + 1 consecutive "
        "expert demonstration states (k: discriminator_steps), no fitted policy or P_x in the fake tuple",
    )
    batched_models: bool = _setting(
        False,
        "an option: the models stage updates every task at once (stacked networks, gama.batched): each "
        "pi_y,Ti gets the same updates as in Algorithm 1's loop, on its own minibatches (only the draws differ); "
        "P_x, where used, gets N times fewer on N times the data",
    )
    restarts: int = _setting(
        1,
        "independent alignments inside the seed (derived seeds), the one with the lowest GAMA loss kept (not in "
        "the paper; see docs/gama.md); a run directory stays resumable when it changes",
    )
    average_restarts_within: float = _setting(
        0.0,
        "restarts whose f is within this distance of the kept one's (mean l2 in the expert's standardised "
        "coordinates, on the evaluation states) are averaged with it, f^-1 refitted to the mean (0: the kept "
        "restart alone); see docs/gama.md",
    )
    model_steps: int = _setting(
        3000,
        'stage "models": behavioural-cloning updates of the expert policies pi_y,Ti (and of P_x, where used), '
        "step k on task k mod N",
    )
    pretrain_steps: int = _setting(
        1000,
        'stage "pretrain": updates of (f, g) by the BC term alone, |g(pi_y,Ti(f(s_x))) - a_x|^2, before any '
        "discriminator",
    )
    align_steps: int = _setting(
        20000,
        'stage "align": discriminator-then-map updates (1:1, Algorithm 1\'s loop); >= 1, since the result is '
        "this stage's lowest-GAMA-loss alignment",
    )
    inverse_steps: int = _setting(
        2000,
        'stage "inverse": updates of f^-1 towards the left inverse of the selected f, |f^-1(f(s_x)) - s_x|^2 '
        "(for GAMA-DA; 0: none)",
    )
    eval_every: int = _setting(
        100, "steps between GAMA-loss evaluations on the fixed evaluation batch (for the selection and the log)"
    )
    eval_size: int = _setting(1024, "self-domain states per task in the fixed GAMA-loss evaluation batch")
    checkpoint_every: int = _setting(
        500, "steps between checkpoints; changes no result, so not in the fingerprint (a run resumes when it changes)"
    )
    log_every: int = _setting(50, "steps between rows of log.csv; changes no result, so not in the fingerprint")

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name.endswith("_hidden"):
                if not value or any(int(h) < 1 for h in value):
                    raise ValueError(
                        f"GamaConfig.{field.name} must be a non-empty tuple of positive sizes, got {value!r}"
                    )
                object.__setattr__(self, field.name, tuple(int(h) for h in value))
            elif isinstance(value, bool):
                continue
            elif field.name in ("map_average", "select_after"):
                if not 0.0 <= value < 1.0:
                    raise ValueError(f"GamaConfig.{field.name} must be in [0, 1), got {value}")
            elif field.name == "align_steps":
                if int(value) < 1:
                    raise ValueError(
                        f"GamaConfig.align_steps must be >= 1, got {value}: the result is the align stage's "
                        "lowest-GAMA-loss alignment, so a run without that stage has none"
                    )
            elif field.name.endswith("_steps") or field.name == "align_patience":
                if int(value) < 0:
                    raise ValueError(f"GamaConfig.{field.name} must be >= 0, got {value}")
            elif isinstance(field.default, float):
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"GamaConfig.{field.name} must be a finite number >= 0, got {value}")
                object.__setattr__(self, field.name, float(value))
            elif value < 1:
                raise ValueError(f"GamaConfig.{field.name} must be >= 1, got {value}")

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def for_pair(cls, pair: str | Pair, **overrides: Any) -> GamaConfig:
        """The defaults with the pair's measured adjustments (:data:`PAIR_DEFAULTS`), then ``overrides``."""
        return cls(**{**PAIR_DEFAULTS.get(get_pair(pair).name, {}), **overrides})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GamaConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown GamaConfig fields {unknown}; known fields: {sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    def trained_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the fields that change no restart's training (how restarts are combined, how
        often the run logs and checkpoints), so a run directory stays usable when they change."""
        return trained_config(self.to_dict())

    @property
    def stage_steps(self) -> dict[str, int]:
        return {
            "models": self.model_steps,
            "pretrain": self.pretrain_steps,
            "align": self.align_steps,
            "inverse": self.inverse_steps,
        }


def trained_config(config: dict[str, Any]) -> dict[str, Any]:
    """A config dict without the fields that change no restart's training (:meth:`GamaConfig.trained_dict`)."""
    return {k: v for k, v in config.items() if k not in _UNTRAINED_FIELDS}


# A short run to try GAMA out (`gama align --quick`, and `gama table1 --quick` without f^-1): about 1.5 minutes on
# pen<->pen's quick task set on a 2-core CPU, far from Table 1's accuracy.
QUICK_GAMA: dict[str, Any] = {
    "model_steps": 1000,
    "pretrain_steps": 500,
    "align_steps": 3000,
    "inverse_steps": 500,
    "restarts": 1,
    "discriminator_steps": 1,
}
