import json
import math
import os
import re
import tempfile
from collections import Counter
from fractions import Fraction
from pathlib import Path

import networkx as nx
import pytest
from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from mdp_strategies import mdps

from alignability import FiniteMDP, InvalidMDP, dump, load
from alignability.rationals import MAX_DIGITS, approximate, short_str, to_fraction

SETTINGS = settings(max_examples=200, derandomize=True, deadline=None)

VALID = {"transitions": [[0, 1], [1, 0]], "rewards": [[0, "1/2"], [1, 0]], "initial": [1, 0], "gamma": "9/10"}

json_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.sampled_from(["1/2", "0.3", "-1", "1/0", "nan", "inf", "1e3", " 2 ", "x"])
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=20,
)


@st.composite
def mutated_dicts(draw) -> dict:
    """A valid MDP dict with one value (a field, a row or an entry) replaced by arbitrary JSON, or a key
    dropped/added."""
    d = json.loads(json.dumps(draw(mdps(max_states=4, max_actions=3)).to_dict()))
    if draw(st.booleans()):
        d["states"] = [f"s{i}" for i in range(len(d["initial"]))]
    key = draw(st.sampled_from(sorted(d)))
    how = draw(st.sampled_from(["field", "row", "entry", "drop", "extra", "none"]))
    if how == "field":
        d[key] = draw(json_values)
    elif how in ("row", "entry") and isinstance(d[key], list) and d[key]:
        i = draw(st.integers(0, len(d[key]) - 1))
        if how == "entry" and isinstance(d[key][i], list) and d[key][i]:
            d[key][i][draw(st.integers(0, len(d[key][i]) - 1))] = draw(json_values)
        else:
            d[key][i] = draw(json_values)
    elif how == "drop":
        del d[key]
    elif how == "extra":
        d[draw(st.text(max_size=5))] = draw(json_values)
    return d


def build(value) -> FiniteMDP | None:
    """from_dict must give a FiniteMDP or raise InvalidMDP: any other exception fails the test."""
    try:
        m = FiniteMDP.from_dict(value)
    except InvalidMDP as err:
        assert str(err)
        return None
    assert FiniteMDP.from_dict(m.to_dict()) == m
    return m


def test_from_dict_on_arbitrary_json_gives_an_mdp_or_invalid_mdp():
    seen = Counter()

    @SETTINGS
    @given(json_values | st.dictionaries(st.sampled_from(sorted(VALID) + ["states", "x"]), json_values))
    def check(value):
        seen[build(value) is not None] += 1

    check()
    require_cases(seen, {False: 100})


def test_from_dict_on_mutated_mdps_gives_an_mdp_or_invalid_mdp():
    seen = Counter()

    @SETTINGS
    @given(mutated_dicts())
    def check(d):
        seen[build(d) is not None] += 1

    check()
    require_cases(seen, {True: 12, False: 68})


def test_load_on_arbitrary_files_gives_an_mdp_or_invalid_mdp():
    seen = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mdp.json"

        @SETTINGS
        @given(st.binary(max_size=60) | mutated_dicts().map(lambda d: json.dumps(d).encode()))
        def check(data):
            path.write_bytes(data)
            try:
                m = load(path)
            except InvalidMDP as err:
                assert str(path) in str(err)
                seen["invalid"] += 1
            else:
                assert m == FiniteMDP.from_dict(json.loads(data))
                seen["valid"] += 1

        check()
    require_cases(seen, {"valid": 10, "invalid": 70})


def replaced(**changes) -> dict:
    d = json.loads(json.dumps(VALID))
    d.update(changes)
    return d


@pytest.mark.parametrize(
    "d, needle",
    [
        (replaced(transitions=[[0, 1], [0]]), r"transitions\[1\]: has 1 actions .* pad"),
        (replaced(transitions=[]), "transitions: is empty"),
        (replaced(transitions=[[], []]), r"transitions\[0\]: has no actions"),
        (
            replaced(transitions=[[0, 2], [1, 0]]),
            r"transitions\[0\]\[1\]: next state 2 is out of range; states are 0..1",
        ),
        (replaced(transitions=[[0, 1.0], [1, 0]]), r"transitions\[0\]\[1\]: .* write an int"),
        (replaced(transitions=[[0, True], [1, 0]]), r"transitions\[0\]\[1\]"),
        (replaced(rewards=[[0, 0]]), "rewards: shape 1x2 does not match transitions 2x2"),
        (replaced(rewards=[[0, math.nan], [0, 0]]), r"rewards\[0\]\[1\]: .* finite"),
        (replaced(rewards=[[0, 0], [math.inf, 0]]), r"rewards\[1\]\[0\]: .* finite"),
        (replaced(rewards=[[0, "abc"], [0, 0]]), r"rewards\[0\]\[1\]: cannot read 'abc'"),
        (replaced(rewards=[[0, None], [0, 0]]), r"rewards\[0\]\[1\]: got NoneType"),
        (replaced(initial=["3/2", "-1/2"]), r"initial\[1\]: -1/2 is negative"),
        (replaced(initial=["1/2", "1/3"]), "initial: sums to 5/6, not 1"),
        (replaced(initial=[1]), "initial: has 1 entries but there are 2 states"),
        (replaced(gamma=1), r"gamma: 1 is outside \(0, 1\)"),
        (replaced(gamma=0), r"gamma: 0 is outside"),
        (replaced(gamma="-1/2"), r"gamma: -1/2 is outside"),
        (replaced(states=["a", "a"]), r"states\[1\]: duplicate name 'a' \(also at index 0\)"),
        (replaced(actions=["x"]), "actions: has 1 names but the MDP has 2"),
        (replaced(states=["a", 3]), r"states\[1\]: 3 is not a string"),
        ({k: v for k, v in VALID.items() if k != "gamma"}, "missing key"),
        (replaced(extra=1), "unknown key.*'extra'"),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_input_names_field_index_and_fix(d, needle):
    with pytest.raises(InvalidMDP, match=needle):
        FiniteMDP.from_dict(d)


def test_load_reports_unreadable_files_clearly(tmp_path):
    with pytest.raises(InvalidMDP, match="no such file"):
        load(tmp_path / "missing.json")
    with pytest.raises(InvalidMDP, match="not a regular file"):
        load(tmp_path)  # a directory
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidMDP, match="not UTF-8"):
        load(tmp_path / "bin.json")
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InvalidMDP, match="nested too deeply"):
        load(tmp_path / "deep.json")
    (tmp_path / "long.json").write_text("[" + "1" * (MAX_DIGITS + 1) + "]")
    with pytest.raises(InvalidMDP, match=f"long.json: a JSON integer: .* more than {MAX_DIGITS} digits"):
        load(tmp_path / "long.json")
    (tmp_path / "bad.json").write_text('{"transitions": [[0]], "rewards": [[0]], "initial": [1], "gamma": 2}')
    with pytest.raises(InvalidMDP, match=r"bad.json: gamma: 2 is outside"):
        load(tmp_path / "bad.json")


def test_dump_and_load_round_trip_exactly(tmp_path):
    m = FiniteMDP.from_dict(replaced(rewards=[[0.1, "0.1"], ["-7/3", 10**30]], states=["a", "b"]))
    assert m.rewards[0][0] == Fraction(3602879701896397, 36028797018963968)  # a float is its binary value
    assert m.rewards[0][1] == Fraction(1, 10)
    dump(m, tmp_path / "m.json")
    assert load(tmp_path / "m.json") == m
    assert json.loads((tmp_path / "m.json").read_text())["rewards"][1] == ["-7/3", 10**30]
    assert not [p for p in os.listdir(tmp_path) if p != "m.json"]  # no temporary file left


def test_dump_never_writes_through_a_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("the user's own file")
    (tmp_path / f".m.json.tmp-{os.getpid()}").symlink_to(victim)  # the temporary name, planted
    (tmp_path / "n.json").symlink_to(victim)
    m = FiniteMDP.from_dict(replaced())
    for name in ("m.json", "n.json"):
        dump(m, tmp_path / name)
        assert load(tmp_path / name) == m and not (tmp_path / name).is_symlink()
    assert victim.read_text() == "the user's own file"


@settings(max_examples=60, derandomize=True, deadline=None)
@given(mdps(max_states=5, max_actions=3), st.booleans())
def test_networkx_round_trip(m, named):
    if named:
        m = FiniteMDP(
            m.transitions,
            m.rewards,
            m.initial,
            m.gamma,
            [f"s{i}" for i in range(m.n_states)],
            [f"a{i}" for i in range(m.n_actions)],
        )
    g = m.to_networkx()
    assert g.number_of_edges() == m.n_states * m.n_actions
    assert FiniteMDP.from_networkx(g) == m
    assert FiniteMDP.from_dict(json.loads(json.dumps(m.to_dict()))) == m


def test_from_networkx_errors():
    m = FiniteMDP.from_dict(VALID)
    g = m.to_networkx()
    with pytest.raises(InvalidMDP, match="gamma"):
        FiniteMDP.from_networkx(nx.MultiDiGraph(nx.MultiDiGraph(g.edges(keys=True, data=True))))
    bad = g.copy()
    bad.add_edge(0, 0, key=5, action=0, reward=0)
    with pytest.raises(InvalidMDP, match="action 0 leaves state 0 twice"):
        FiniteMDP.from_networkx(bad)
    bad = g.copy()
    bad.add_edge(0, 0, key=5, action="up", reward=0)
    with pytest.raises(InvalidMDP, match="'up' is not an action index"):
        FiniteMDP.from_networkx(bad)
    bad = nx.relabel_nodes(g, {0: "a"})
    with pytest.raises(InvalidMDP, match="0..S-1"):
        FiniteMDP.from_networkx(bad)
    bad = g.copy()
    bad.remove_edge(1, 0, key=1)
    with pytest.raises(InvalidMDP, match=r"graph node 1: has actions \[0\], expected 0..1"):
        FiniteMDP.from_networkx(bad)


# -- integrity: the size bound, exact output at every accepted size, the strict grammar (issue 18) -----

HUGE = [
    "1e100000000",
    "-1e-100000000",
    "1e10000",
    "1e-10000",
    "1" * 10_001,
    "1/1" + "0" * 10_000,
    "1" + "0" * 10_000 + ".5",
]


def short_id(value) -> str:
    return value if len(value) < 20 else f"{value[:6]}..({len(value)} chars)"


@pytest.mark.parametrize("text", HUGE, ids=short_id)
@pytest.mark.parametrize("field", ["rewards[2][0]", "initial[1]", "gamma"])
def test_a_number_past_the_digit_bound_is_refused_naming_field_and_bound(text, field):
    d = {"transitions": [[0], [1], [2]], "rewards": [[0], [0], [0]], "initial": [1, 0, 0], "gamma": "1/2"}
    if field == "gamma":
        d["gamma"] = text
    elif field == "initial[1]":
        d["initial"][1] = text
    else:
        d["rewards"][2][0] = text
    with pytest.raises(InvalidMDP, match=rf"^{re.escape(field)}: .* more than {MAX_DIGITS} digits"):
        FiniteMDP.from_dict(d)


N = MAX_DIGITS


@pytest.mark.parametrize(
    "too_big, within",
    [(10**N, 10**N - 1), (Fraction(1, 10**N), Fraction(1, 10**N - 1)), (-(10**N), 1 - 10**N)],
    ids=["10**N", "1/10**N", "-10**N"],
)
def test_python_numbers_obey_the_same_bound(too_big, within):
    with pytest.raises(InvalidMDP, match=rf"rewards\[0\]\[0\]: ~.* more than {N} digits"):
        FiniteMDP.from_dict(replaced(rewards=[[too_big, 0], [0, 0]]))
    assert FiniteMDP.from_dict(replaced(rewards=[[within, 0], [0, 0]])).rewards[0][0] == within  # N digits


EXTREMES = [  # text, exact value, approximate()
    ("1e400", Fraction(10**400), "1e+400"),
    ("-1e5000", Fraction(-(10**5000)), "-1e+5000"),
    ("1e-9999", Fraction(1, 10**9999), "1e-9999"),
    ("1e9999", Fraction(10**9999), "1e+9999"),
    ("-7/" + "3" * MAX_DIGITS, Fraction(-21, 10**MAX_DIGITS - 1), "-2.1e-9999"),
    ("0." + "0" * 9_998 + "1", Fraction(1, 10**9999), "1e-9999"),
]
DENSE_GAMMA = "9" * 9_999 + "/1" + "0" * 9_999  # 1 - 10**-9999: as close to 1 as the bound allows


@pytest.mark.parametrize("text, value, approx", EXTREMES, ids=[short_id(e[0]) for e in EXTREMES])
def test_numbers_within_the_bound_round_trip_and_print(tmp_path, text, value, approx):
    m = FiniteMDP.from_dict(replaced(rewards=[[text, 0], [0, text]], gamma=DENSE_GAMMA))
    assert m.rewards[0][0] == m.rewards[1][1] == value and m.gamma == 1 - Fraction(1, 10**9999)
    assert FiniteMDP.from_dict(m.to_dict()) == m
    assert FiniteMDP.from_dict(json.loads(json.dumps(m.to_dict()))) == m
    dump(m, tmp_path / "m.json")
    assert load(tmp_path / "m.json") == m
    assert str(m) == "FiniteMDP(n_states=2, n_actions=2, gamma=~1)"
    assert approximate(value) == approx and short_str(value) == f"~{approx}"


@pytest.mark.parametrize(
    "value, text",
    [
        (Fraction(1, 3), "0.333333"),
        (Fraction(2, 3), "0.666667"),
        (Fraction(10), "10"),
        (Fraction(-5, 2), "-2.5"),
        (Fraction(1234567), "1.23457e+06"),
        (Fraction(1, 100000), "1e-05"),
        (Fraction(0), "0"),
        (Fraction(1, 10**4), "0.0001"),
    ],
)
def test_approximate_prints_like_percent_g_where_a_float_can(value, text):
    assert approximate(value) == text == f"{float(value):.6g}"


@pytest.mark.parametrize(
    "text", ["１/３", "1_000", "٣", "1\u00a0", "\u20073", "1/３", "0x10", "1e", "--1", "1/-3", "1.5/2", "1/0"]
)
def test_the_rational_grammar_is_ascii_and_strict(text):
    with pytest.raises(InvalidMDP, match=r"rewards\[0\]\[1\]: cannot read .*ASCII digits only"):
        FiniteMDP.from_dict(replaced(rewards=[[0, text], [0, 0]]))


@pytest.mark.parametrize(
    "text, value",
    [
        (" 2 ", 2),
        ("+3", 3),
        ("5.", 5),
        (".5", Fraction(1, 2)),
        ("5.E-1", Fraction(1, 2)),
        ("-0/7", 0),
        ("007/003", Fraction(7, 3)),
        ("0e99999999999", 0),
    ],
)
def test_the_rational_grammar_keeps_every_documented_spelling(text, value):
    assert to_fraction(text, "x") == value


def test_load_refuses_duplicate_keys_and_floats_that_are_not_their_literal(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(VALID)[:-1] + ', "gamma": "1/2"}')
    with pytest.raises(InvalidMDP, match="m.json: duplicate key 'gamma' in a JSON object"):
        load(path)
    for literal, how in [("1e-400", "underflows to 0"), ("1e400", "overflows"), ("-2.5e999", "overflows")]:
        path.write_text(json.dumps(replaced(rewards=[[0, 0], [0, 0]])).replace("[0, 0]]", f"[0, {literal}]]"))
        with pytest.raises(
            InvalidMDP, match=f"m.json: the JSON number {re.escape(literal)} {how} as a float; write it as a string"
        ):
            load(path)
    path.write_text(json.dumps(replaced(rewards=[[0, 0], [0, 0]])).replace("[0, 0]]", "[0, 0.0e-400]]"))
    assert load(path).rewards[1][1] == 0  # a zero written small is still zero
    path.write_text(json.dumps(replaced(rewards=[[0, 0], [0, 7]])).replace("7]]", f"1{'0' * 4999}]]"))  # > 4300 digits
    assert load(path).rewards[1][1] == 10**4999


@pytest.mark.parametrize(
    "names, needle",
    [
        (["a", ""], r"states\[1\]: is empty"),
        (["a\x00", "b"], r"states\[0\]: 'a\\x00' contains '\\x00'"),
        (["a", "b\nc"], r"states\[1\]: .* contains '\\n'"),
        (["\ud800", "b"], r"states\[0\]: .* contains '\\ud800'"),
        (["a\u2028", "b"], r"states\[0\]: .* contains"),
        (["a\u202eb", "b"], r"states\[0\]: 'a\\u202eb' contains '\\u202e' \(a bidi control or zero-width"),
        (["a", "\u2066b\u2069"], r"states\[1\]: .* contains '\\u2066'"),
        (["a\u200bb", "ab"], r"states\[0\]: .* contains '\\u200b'"),
        (["a\u200db", "b"], r"states\[0\]: .* contains '\\u200d'"),
        (["\ufeffa", "b"], r"states\[0\]: .* contains '\\ufeff'"),
        (["a", " "], r"states\[1\]: ' ' is only whitespace"),
        (["a", "\u3000\u00a0"], r"states\[1\]: .* is only whitespace"),
        (["a", "b" * 201], r"states\[1\]: 'b{79}\.\.\. is 201 characters long; names are at most 200"),
        (
            ["\u00e9", "e\u0301"],
            r"states\[1\]: duplicate name .* \(also at index 0, equal after Unicode NFC normalisation\)",
        ),
    ],
)
def test_names_are_nonempty_printable_lines_unique_after_nfc(names, needle):
    with pytest.raises(InvalidMDP, match=needle):
        FiniteMDP.from_dict(replaced(states=names))
    assert FiniteMDP.from_dict(replaced(states=["\u00e9", "e"], actions=["\u2192", "\U0001f600"])).state_names == (
        "é",
        "e",
    )


_HOSTILE = "x\n\u202e\x1b[2J" * 1_000_000  # 8 M characters: newlines, a bidi override, a terminal escape


@pytest.mark.parametrize(
    "build",
    [
        lambda: FiniteMDP.from_dict(replaced(states=[_HOSTILE, "b"])),
        lambda: FiniteMDP.from_dict(replaced(states=["a", "b"], actions=["x", "\u202e" + "y" * 10_000_000])),
        lambda: FiniteMDP.from_dict(replaced(states=[1, "b"])),
        lambda: FiniteMDP.from_dict({**replaced(), _HOSTILE: 1}),
        lambda: FiniteMDP.from_dict(replaced(gamma=_HOSTILE)),
        lambda: FiniteMDP.from_dict(replaced(rewards=[[0, _HOSTILE], [0, 0]])),
        lambda: FiniteMDP.from_dict(replaced(initial=[[_HOSTILE], 0])),
        lambda: FiniteMDP.from_dict(replaced(transitions=[_HOSTILE, [0, 1]])),
    ],
)
def test_refusals_quoting_input_are_one_bounded_line(build):
    """A message quotes at most a few hundred characters of the input, escaped: no line break, terminal escape or
    bidi control of the input reaches the terminal, and a huge name or value does not make a huge message."""
    with pytest.raises(InvalidMDP) as err:
        build()
    message = str(err.value)
    assert len(message) < 600 and message.isprintable(), message[:1000]


def test_a_duplicate_key_in_a_file_is_quoted_on_one_bounded_line(tmp_path):
    path = tmp_path / "m.json"
    key = json.dumps("k\n\u202e" * 1_000_000)
    path.write_text(json.dumps(VALID)[:-1] + f", {key}: 1, {key}: 2}}")
    with pytest.raises(InvalidMDP, match="duplicate key") as err:
        load(path)
    assert len(str(err.value)) < 600 and str(err.value).isprintable()
