"""GAMA's hyperparameters (:class:`GamaConfig`) and the per-pair adjustments measured for each pair
(:data:`PAIR_DEFAULTS`); docs/gama.md says where every default comes from and why it departs from the paper."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from gama.domains import Pair, get_pair

__all__ = ["GamaConfig", "PAIR_DEFAULTS", "QUICK_GAMA"]

# Per-pair departures from GamaConfig's defaults, each measured (docs/gama.md, "Stability"): the reachers'
# discriminators (8-dim states, 12 tasks) saturate without an R1 penalty, which slows the pendulums; their 12 expert
# policies need more fitting steps (3000 leaves ~250 per task; 40000 with the decayed rate, and without P_x, which the
# windows do not use, cost a third more than 20000 with it), which on the pendulum hurt; and one seed in five settles on
# the other elbow branch, which a second restart kept by GAMA loss avoids. Every pair's discriminators compare windows
# of the demonstrations themselves (so that the fitted models' errors do not separate real from fake); pen<->pen's and
# the reachers' see each later state as its scaled step (so that a velocity error shows against the step it should
# predict), which did not help pen<->cart. The pendulums' windows are three steps long (their maps' error is in the
# velocity, which one step of 0.05 s barely shows). pen<->pen's second restart replaces the one seed in five that
# plateaus high, by its GAMA loss. Where two restarts agree (0.016-0.045 apart, against about 1 for another branch),
# their mean map beat the kept one on 19 of the 20 reacher and pen<->pen seeds of Table 1's two data sets.
# pen<->pen's and the reachers' align stage is half the paper-sized 20000 steps, and the reachers fit their 12 policies
# as one batched model: on Table 1's 5 seeds their error stayed within a seed's spread of the longer stage's
# (docs/benchmarks.md, "Fewer alignment steps"), where pen<->cart's did not.
_SCALED_STEPS = {"demo_discriminator": True, "transition_features": True}
_RESTART_MEAN = {"restarts": 2, "average_restarts_within": 0.25}
_HALF_ALIGN = {"align_steps": 10000}
_REACHER = {"grad_penalty": 10.0, "discriminator_lr": 1e-3, "model_steps": 40000, "batched_models": True,
            **_RESTART_MEAN, **_SCALED_STEPS, **_HALF_ALIGN}  # fmt: skip
_DEMO_WINDOWS = {"discriminator_steps": 3, "demo_discriminator": True}
PAIR_DEFAULTS: dict[str, dict[str, Any]] = {"pen-pen": {**_DEMO_WINDOWS, **_SCALED_STEPS, **_RESTART_MEAN, **_HALF_ALIGN},
                                            "pen-cart": _DEMO_WINDOWS, "pen-cart50": _DEMO_WINDOWS,
                                            "reach2-reach2tp1": _REACHER, "reach2-reach2tp2": _REACHER,
                                            # the DAIL problems' other reacher pairs: the same 12 wall tasks and
                                            # 2-link self domain (docs/dail.md, "GAMA's settings for every pair")
                                            "reach2-dyn": _REACHER, "reach2-reach3": _REACHER}  # fmt: skip
# What a run saved before a field existed did, where that is not the field's default: such a run is not
# mistaken for one made with the new default (a resumed checkpoint or a Table 1 cache would mix the two).
_BEFORE_FIELD: dict[str, Any] = {"model_lr_decay": False}
# Fields that change no restart's training: how restarts are combined, and how often a run logs and checkpoints
# (a resumed run's weights do not depend on where it was checkpointed). A run directory stays resumable when they change.
_UNTRAINED_FIELDS = ("restarts", "average_restarts_within", "log_every", "checkpoint_every")


@dataclass(frozen=True)
class GamaConfig:
    """GAMA's hyperparameters; defaults follow the paper's appendix except where docs/gama.md says why not.

    Steps count minibatch updates. Like Algorithm 1's loop over tasks (with M = 1), step ``k`` of a
    stage uses alignment task ``k mod N``: one BC update of ``pi_y,Ti`` (with one of ``P_x``) in
    ``models``, and one discriminator update then one map update (1:1, as in the released code) in
    ``align``.
    """

    map_hidden: tuple[int, ...] = (200, 200)  # f, g, f^-1 (appendix)
    dynamics_hidden: tuple[int, ...] = (200, 200)  # P_x (appendix)
    discriminator_hidden: tuple[int, ...] = (200, 200)  # D_i (appendix; the released code had (64, 64))
    policy_hidden: tuple[int, ...] = (300, 200)  # pi_y,Ti (appendix)
    batch_size: int = 256  # transitions per minibatch, each domain (the released code's 256)
    map_lr: float = 3e-4  # departure (appendix: 1e-4; released code: 1e-5), see docs
    discriminator_lr: float = 3e-4  # departure (appendix: 1e-5), see docs
    model_lr: float = 1e-3  # pi_y,Ti and P_x (the released code's dynamics rate; departure, see docs)
    adversarial_weight: float = 1.0  # lambda: generator loss = lambda * BCE + BC (released code: 1e-3), see docs
    grad_penalty: float = 0.0  # R1 penalty weight on the discriminators (0: none, as in the paper)
    map_average: float = 0.999  # EMA decay of (f, g) used for selection and the result (0: the raw maps)
    lr_decay: bool = True  # cosine decay of the map and discriminator rates over the align stage
    model_lr_decay: bool = True  # cosine decay of the fitted models' rate over the models stage, see docs
    select_after: float = 0.5  # fraction of the align stage before the lowest-GAMA-loss selection starts
    # option: the align stage ends once this many GAMA-loss evaluations since selection started have brought no new
    # lowest one (0: never); its rates still decay over all align_steps, so a stopped run is the full run's prefix
    align_patience: int = 0
    match_action_noise: bool = False  # option: fake actions get the expert data's BC residual noise
    transition_features: bool = False  # option: D sees each later state s_t+1 as its step (s_t+1 - s_t) / its scale
    shared_discriminator: bool = False  # option: one discriminator for all tasks, told the task (one-hot)
    shared_policy: bool = False  # option: one fitted expert policy pi_y for all tasks, told the task (one-hot)
    discriminator_steps: int = 1  # option: D sees k consecutive steps (s_0, a_0, ..., s_k); 1: (s, a, s')
    demo_discriminator: bool = False  # option: D compares f(self demo states s_0..s_k) with expert demo states
    # option: every step updates all N tasks at once (stacked networks, gama.batched_steps), a step counting as N of
    # Algorithm 1's one-task steps, so each task gets the same number of updates and the maps N times fewer, on N
    # times the data; a departure, see docs/gama.md ("Batched tasks")
    batched_tasks: bool = False
    # option: the models stage alone as batched_tasks does it: each pi_y,Ti gets the same updates as in the loop, on
    # its own minibatches (only the draws differ); P_x, where used, gets N times fewer on N times the data
    batched_models: bool = False
    restarts: int = 1  # independent runs (derived seeds); the one with the lowest GAMA loss is kept, see docs
    average_restarts_within: float = 0.0  # restarts whose f is this near the kept one's are averaged with it, see docs
    model_steps: int = 3000  # stage "models": BC updates of the expert policies pi_y,Ti (and of P_x), task k mod N
    pretrain_steps: int = 1000  # stage "pretrain": updates of (f, g) by the BC term alone, before any discriminator
    align_steps: int = 20000  # stage "align": discriminator-then-map updates (Algorithm 1's loop); >= 1
    inverse_steps: int = 2000  # stage "inverse": updates of f^-1 towards the selected f (for GAMA-DA; 0: none)
    eval_every: int = 100  # steps between GAMA-loss evaluations on the fixed batch (selection and the log)
    eval_size: int = 1024  # self states per task in that fixed evaluation batch
    checkpoint_every: int = 500  # steps between checkpoints (changes no result, so not in the fingerprint)
    log_every: int = 50  # steps between rows of log.csv (changes no result)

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
        if self.batched_tasks and (self.shared_policy or self.shared_discriminator):
            raise ValueError(
                "GamaConfig.batched_tasks stacks one network per task, which shared_policy and shared_discriminator "
                "replace by one shared network: turn one of them off"
            )
        if self.batched_models and self.shared_policy:
            raise ValueError(
                "GamaConfig.batched_models stacks one policy per task, which shared_policy replaces by one shared "
                "policy: turn one of them off"
            )
        if self.demo_discriminator and self.match_action_noise:
            raise ValueError(
                "GamaConfig.match_action_noise needs fake actions, which demo_discriminator's tuples do not have: "
                "turn one of them off"
            )

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def for_pair(cls, pair: str | Pair, **overrides: Any) -> GamaConfig:
        """The defaults with the pair's measured adjustments (:data:`PAIR_DEFAULTS`), then ``overrides``; a
        ``shared_policy`` override drops the pair's ``batched_models`` (which stacks the per-task policies it replaces)."""
        defaults = dict(PAIR_DEFAULTS.get(get_pair(pair).name, {}))
        if overrides.get("shared_policy"):
            defaults.pop("batched_models", None)
        return cls(**{**defaults, **overrides})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GamaConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown GamaConfig fields {unknown}; known fields: {sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    @classmethod
    def saved_with_defaults(cls, saved: Any) -> Any:
        """A config dict saved by an earlier run with the options added since at what the run did (their
        defaults, or :data:`_BEFORE_FIELD` where the default changed what a run does), to compare with
        :meth:`to_dict`; anything else (an unknown field, not a dict) is returned as it is, so it compares unequal."""
        with contextlib.suppress(TypeError, ValueError, AttributeError):
            return cls.from_dict({**_BEFORE_FIELD, **saved}).to_dict()
        return saved

    def trained_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the fields that change no restart's training (how restarts are combined, how
        often the run logs and checkpoints), so a run directory stays usable when they change."""
        return trained_config(self.to_dict())

    @property
    def stage_steps(self) -> dict[str, int]:
        return {"models": self.model_steps, "pretrain": self.pretrain_steps, "align": self.align_steps,
                "inverse": self.inverse_steps}  # fmt: skip


def trained_config(config: dict[str, Any]) -> dict[str, Any]:
    """A config dict without the fields that change no restart's training (:meth:`GamaConfig.trained_dict`)."""
    return {k: v for k, v in config.items() if k not in _UNTRAINED_FIELDS}


# A short run to try GAMA out (`gama align --quick`, and `gama table1 --quick` without f^-1): about 1.5 minutes on
# pen<->pen's quick task set on a 2-core CPU, far from Table 1's accuracy.
QUICK_GAMA: dict[str, Any] = {"model_steps": 1000, "pretrain_steps": 500, "align_steps": 3000, "inverse_steps": 500,
                              "restarts": 1, "discriminator_steps": 1}  # fmt: skip
