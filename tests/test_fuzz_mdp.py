"""Fuzz the finite-MDP readers with hostile input (issue 18): every input loads and round-trips, or is
refused with `InvalidMDP`, within a time bound per input.

The inputs aim at the known failure modes: numbers past and just within the digit bound (a 12-byte
``"1e100000000"`` once hung the reader; ``"1e-9999"`` once loaded and then could not be saved), spellings
outside the ASCII grammar, unprintable or look-alike names, and in files repeated keys, float literals
that overflow or underflow, and integer literals past Python's 4300-digit conversion limit.
"""

import json
import tempfile
import time
from collections import Counter
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

from cases import require_cases
from hypothesis import given, settings
from hypothesis import strategies as st
from mdp_strategies import mdps

from alignability import FiniteMDP, InvalidMDP, dump, load
from alignability.rationals import MAX_DIGITS, approximate, short_str

# every input is decided in well under 0.1 s of CPU; the bound catches a blow-up. CPU time, not wall time (nor
# hypothesis's deadline): on a loaded machine one input once took 2.5 s of wall time
PER_INPUT_S = 2.0
FUZZ = settings(max_examples=200, derandomize=True, deadline=None)

EXPONENTS = st.integers(-30, 30) | st.integers(MAX_DIGITS - 12, MAX_DIGITS + 3) | st.sampled_from([10**6, 10**8])
DIGIT_COUNTS = st.sampled_from([1, 2, 17, 4_300, 4_301, MAX_DIGITS - 1, MAX_DIGITS, MAX_DIGITS + 1])


@st.composite
def number_texts(draw) -> str:
    """A number as a string: mostly in the grammar (some past the bound), some just outside it."""
    kind = draw(st.sampled_from(["edge"] * 3 + ["decimal", "ratio", "digits", "foreign", "text"]))
    sign = draw(st.sampled_from(["", "-", "+"]))
    if kind == "edge":  # just within the bound or just past it
        exponent = draw(st.sampled_from([MAX_DIGITS - 1, MAX_DIGITS, 1 - MAX_DIGITS, -MAX_DIGITS]))
        return f"{sign}1e{exponent}"
    if kind == "decimal":
        exponent = draw(EXPONENTS) * draw(st.sampled_from([1, -1]))
        return f"{sign}{draw(st.integers(0, 999))}.{draw(st.integers(0, 99))}e{exponent}"
    if kind == "ratio":
        return f"{sign}{'7' * draw(DIGIT_COUNTS)}/{'3' * draw(DIGIT_COUNTS)}"
    if kind == "digits":
        return sign + "1" * draw(DIGIT_COUNTS)
    if kind == "foreign":  # look like numbers, are not in the grammar
        return draw(st.sampled_from(["\uff11/\uff13", "1_000", "\u0663", "1\u00a0", "\u20073", "0x10", "1/0", "1e"]))
    return draw(st.text(max_size=8))


def python_numbers() -> st.SearchStrategy:
    """Numbers as Python objects, ints and Fractions either side of the bound included."""
    big = DIGIT_COUNTS.map(lambda n: 10**n - 1)  # n nines: n digits
    return (
        st.integers(-(10**6), 10**6)
        | big
        | st.builds(Fraction, st.integers(-5, 5), big.map(lambda q: q + 1))  # 10**n: n + 1 digits
        | st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
        | st.sampled_from([True, None, [1], Fraction(1, 3)])
    )


NAMES = st.sampled_from(["", "a", "b", "\x00", "a\nb", "\ud800", "\u00e9", "e\u0301", "\u2028", "\t", "\u2192"])


@st.composite
def hostile_dicts(draw) -> dict:
    """A valid small MDP dict with some numbers or names replaced by hostile ones."""
    d = draw(mdps(max_states=3, max_actions=2)).to_dict()
    n, k = len(d["initial"]), len(d["rewards"][0])
    numbers = number_texts() | number_texts() | python_numbers()
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["rewards"] * 4 + ["initial", "gamma", "states", "actions"]))
        if where == "rewards":
            d["rewards"][draw(st.integers(0, n - 1))][draw(st.integers(0, k - 1))] = draw(numbers)
        elif where == "initial" and n >= 2 and draw(st.booleans()):  # sums to 1, 10,000-digit denominators
            d["initial"] = ["1e-9999", "9" * 9_999 + "/1" + "0" * 9_999] + [0] * (n - 2)
        elif where == "initial":
            d["initial"][draw(st.integers(0, n - 1))] = draw(numbers)
        elif where == "gamma":
            d["gamma"] = draw(numbers | st.sampled_from(["9" * 9_999 + "/1" + "0" * 9_999, "1e-9999", "1e-10000"]))
        else:
            size = n if where == "states" else k
            d[where] = [draw(NAMES) for _ in range(size)]
    return d


class Outcomes(Counter):
    """Tallies what the generated inputs did, so each test can check its cases were not vacuous."""

    def decide(self, build, path: Path) -> None:
        """``build()`` gives a FiniteMDP that round-trips and prints, or raises InvalidMDP: tally which."""
        start = time.process_time()
        try:
            m = build()
        except InvalidMDP as err:
            message = str(err)
            assert message and "\n" not in message
            self["invalid"] += 1
            self["refused: over the digit bound"] += f"more than {MAX_DIGITS} digits" in message
        else:
            self["valid"] += 1
            self.check_round_trip(m, path)
        elapsed = time.process_time() - start
        assert elapsed < PER_INPUT_S, elapsed

    def check_round_trip(self, m: FiniteMDP, path: Path) -> None:
        d = m.to_dict()
        assert FiniteMDP.from_dict(d) == m
        assert FiniteMDP.from_dict(json.loads(json.dumps(d))) == m  # plain json reads what to_dict writes
        assert str(m).startswith("FiniteMDP(") and len(str(m)) < 160
        numbers = [m.gamma, *m.initial, *(r for row in m.rewards for r in row)]
        assert all(short_str(x) and approximate(x) for x in numbers)
        dump(m, path)
        first = path.read_bytes()
        assert load(path) == m
        dump(load(path), path)
        assert path.read_bytes() == first
        self["accepted: over 4300 digits"] += any(max(abs(x.numerator), x.denominator) >= 10**4300 for x in numbers)


def test_from_dict_on_hostile_dicts_gives_an_mdp_that_round_trips_or_invalid_mdp():
    seen = Outcomes()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.json"

        @FUZZ
        @given(hostile_dicts())
        def check(d):
            seen.decide(lambda: FiniteMDP.from_dict(d), path)

        check()
    require_cases(
        seen, {"valid": 25, "invalid": 59, "accepted: over 4300 digits": 10, "refused: over the digit bound": 7}
    )


def as_json(value):
    """A generated value as json can write it: big ints and Fractions as exact strings (json refuses ints
    past 4300 digits), the rest as is (NaN included: Python's json writes and reads the token)."""
    if isinstance(value, list):
        return [as_json(v) for v in value]
    if isinstance(value, Fraction) or (isinstance(value, int) and not isinstance(value, bool) and value >= 10**4000):
        value = Fraction(value)
        num, den = str(Decimal(value.numerator)), str(Decimal(value.denominator))
        return num if den == "1" else f"{num}/{den}"
    return value


RAW_LITERALS = st.sampled_from(["0", "1e-400", "0.0e-400", "1e400", "-2.5e308", "NaN", "Infinity", "1.5", "-0"]) | (
    st.sampled_from([4_301, MAX_DIGITS, MAX_DIGITS + 1]).map(lambda n: "1" * n)  # Python's limit, the bound, past it
)


@st.composite
def file_contents(draw) -> bytes:
    """Random bytes or text, or a hostile dict as JSON with one raw number literal spliced in for
    rewards[0][0] (floats that overflow or underflow, integers past 4300 digits) and maybe a repeated key."""
    kind = draw(st.sampled_from(["json"] * 6 + ["bytes", "text"]))
    if kind == "bytes":
        return draw(st.binary(max_size=40))
    if kind == "text":
        return draw(st.text(max_size=40)).encode()
    d = {key: as_json(value) for key, value in draw(hostile_dicts()).items()}
    d["rewards"][0][0] = "@raw@"
    text = json.dumps(d).replace('"@raw@"', draw(RAW_LITERALS))
    if draw(st.booleans()):
        text = text[:-1] + f', "{draw(st.sampled_from(["gamma", "rewards", "states", "x"]))}": "1/2"}}'
    return text.encode()


def test_load_on_hostile_files_gives_an_mdp_that_round_trips_or_invalid_mdp():
    seen = Outcomes()
    with tempfile.TemporaryDirectory() as tmp:
        source, copy = Path(tmp) / "in.json", Path(tmp) / "out.json"

        @FUZZ
        @given(file_contents())
        def check(data):
            source.write_bytes(data)
            seen.decide(lambda: load(source), copy)

        check()
    require_cases(
        seen, {"valid": 11, "invalid": 65, "accepted: over 4300 digits": 4, "refused: over the digit bound": 10}
    )
