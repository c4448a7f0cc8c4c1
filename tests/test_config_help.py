"""``gama align --help`` describes every flag: each :class:`GamaConfig` field carries its documentation where it is
declared (``metadata["help"]``), and the flag's help is that text followed by the default. The fields' names, order,
types and defaults, and every pair's resolved config, are pinned: checkpoints and Table 1's caches are fingerprinted
by them, so documenting a field must not change one."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys

import pytest

from gama.cli import build_parser
from gama.config import PAIR_DEFAULTS, QUICK_GAMA, GamaConfig
from gama.domains import pairs

# (name, annotation, default) of every GamaConfig field, in declaration order, as they were before the fields
# were documented.
FIELDS = [
    ("map_hidden", "tuple[int, ...]", (200, 200)),
    ("dynamics_hidden", "tuple[int, ...]", (200, 200)),
    ("discriminator_hidden", "tuple[int, ...]", (200, 200)),
    ("policy_hidden", "tuple[int, ...]", (300, 200)),
    ("batch_size", "int", 256),
    ("map_lr", "float", 0.0003),
    ("discriminator_lr", "float", 0.0003),
    ("model_lr", "float", 0.001),
    ("adversarial_weight", "float", 1.0),
    ("grad_penalty", "float", 0.0),
    ("map_average", "float", 0.999),
    ("lr_decay", "bool", True),
    ("model_lr_decay", "bool", True),
    ("select_after", "float", 0.5),
    ("align_patience", "int", 0),
    ("transition_features", "bool", False),
    ("discriminator_steps", "int", 1),
    ("demo_discriminator", "bool", False),
    ("batched_models", "bool", False),
    ("restarts", "int", 1),
    ("average_restarts_within", "float", 0.0),
    ("model_steps", "int", 3000),
    ("pretrain_steps", "int", 1000),
    ("align_steps", "int", 20000),
    ("inverse_steps", "int", 2000),
    ("eval_every", "int", 100),
    ("eval_size", "int", 1024),
    ("checkpoint_every", "int", 500),
    ("log_every", "int", 50),
]
DEFAULTS = {name: list(default) if isinstance(default, tuple) else default for name, _, default in FIELDS}
_REACHER = {
    "align_steps": 10000,
    "average_restarts_within": 0.25,
    "batched_models": True,
    "demo_discriminator": True,
    "discriminator_lr": 0.001,
    "grad_penalty": 10.0,
    "model_steps": 40000,
    "restarts": 2,
    "transition_features": True,
}
# Each registered pair's departures from DEFAULTS in GamaConfig.for_pair(pair).to_dict(), as they were before.
PAIR_DEPARTURES = {
    "pen-pen": {
        "align_steps": 10000,
        "average_restarts_within": 0.25,
        "demo_discriminator": True,
        "discriminator_steps": 3,
        "restarts": 2,
        "transition_features": True,
    },
    "pen-cart": {"demo_discriminator": True, "discriminator_steps": 3},
    "pen-cart50": {"demo_discriminator": True, "discriminator_steps": 3},
    "reach2-reach2tp1": _REACHER,
    "reach2-reach2tp2": _REACHER,
    "reach2-dyn": _REACHER,
    "reach2-reach3": _REACHER,
    "snake4-snake3": {},
}
_UNTRAINED = {"restarts", "average_restarts_within", "log_every", "checkpoint_every"}


def _align_parser() -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["align"]


def _config_actions() -> dict[str, argparse.Action]:
    return {a.dest: a for a in _align_parser()._actions if a.dest in {f.name for f in dataclasses.fields(GamaConfig)}}


def test_fields_keep_their_names_order_types_and_defaults():
    assert [(f.name, f.type, f.default) for f in dataclasses.fields(GamaConfig)] == FIELDS
    assert GamaConfig().to_dict() == DEFAULTS
    assert json.dumps(dataclasses.asdict(GamaConfig()), sort_keys=True) == json.dumps(DEFAULTS, sort_keys=True)
    assert GamaConfig().trained_dict() == {k: v for k, v in DEFAULTS.items() if k not in _UNTRAINED}


@pytest.mark.parametrize("pair", sorted(PAIR_DEPARTURES))
def test_every_pairs_config_is_unchanged(pair):
    assert pair in pairs()
    config = GamaConfig.for_pair(pair)
    expected = {**DEFAULTS, **PAIR_DEPARTURES[pair]}
    assert config.to_dict() == expected
    assert json.dumps(dataclasses.asdict(config), sort_keys=True) == json.dumps(expected, sort_keys=True)
    assert config.trained_dict() == {k: v for k, v in expected.items() if k not in _UNTRAINED}
    assert GamaConfig.for_pair(pair, **QUICK_GAMA).to_dict() == {**expected, **QUICK_GAMA}


def test_every_registered_pair_is_pinned():
    """A pair registered since needs its row in PAIR_DEPARTURES, so that its config is pinned too."""
    assert set(pairs()) == set(PAIR_DEPARTURES)


def test_every_field_is_documented_where_it_is_declared():
    for field in dataclasses.fields(GamaConfig):
        text = field.metadata.get("help")
        assert isinstance(text, str) and len(text.split()) >= 4, f"GamaConfig.{field.name} has no help text"
        assert not re.search(r"\bdefault\b", text), f"GamaConfig.{field.name}: the flag adds the default itself"


def test_each_config_flag_prints_its_fields_text_and_its_default():
    actions = _config_actions()
    assert set(actions) == {f.name for f in dataclasses.fields(GamaConfig)}
    for field in dataclasses.fields(GamaConfig):
        text = actions[field.name].help
        assert text.startswith(field.metadata["help"].replace("%", "%%")), field.name
        assert "(default: " in text, field.name
        for pair, adjusted in PAIR_DEFAULTS.items():
            if field.name in adjusted:
                assert pair in text.rsplit("(default: ", 1)[1], (field.name, pair)


def test_every_align_option_has_a_description_beyond_its_default():
    parser = _align_parser()
    for action in parser._actions:
        if action.help == argparse.SUPPRESS:  # a hidden alias, not in --help
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help, f"{name} has no help"
        described = re.sub(r"\(default:[^)]*\)|\bdefault:?\s+\S+", "", action.help)
        assert len(re.findall(r"[A-Za-z]{2,}", described)) >= 2, f"{name}'s help only gives a default: {action.help!r}"


def test_help_exits_0_and_shows_every_flag_with_its_text():
    out = subprocess.run(
        [sys.executable, "-m", "gama", "align", "--help"],
        capture_output=True,
        text=True,
        env={**os.environ, "COLUMNS": "100000"},
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert not out.stderr
    shown = " ".join(out.stdout.split())  # no wrapping at this width: only the layout's own whitespace
    for field in dataclasses.fields(GamaConfig):
        flag = "--" + field.name.replace("_", "-")
        assert re.search(re.escape(flag) + r"[ ,]", shown), f"{flag} missing from gama align --help"
        text = " ".join(field.metadata["help"].split())
        assert text in shown.split(flag, 1)[1], f"{flag}'s help text missing from gama align --help"
    for action in _align_parser()._actions:
        if action.help != argparse.SUPPRESS:
            for option in action.option_strings:
                assert option in out.stdout, option
