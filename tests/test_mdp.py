from fractions import Fraction

import pytest

from alignability import FiniteMDP, InvalidMDP


def test_round_trip_dict():
    m = FiniteMDP([[1, 0], [0, 1]], [[0, "1/2"], [1, 0]], [1, 0], "9/10", ["a", "b"], ["x", "y"])
    assert FiniteMDP.from_dict(m.to_dict()) == m
    assert m.rewards[0][1] == Fraction(1, 2)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(transitions=[[0, 1], [0]]), "transitions[1]"),
        (dict(transitions=[[0, 2], [0, 1]]), "transitions[0][1]"),
        (dict(initial=[2, -1]), "initial[1]"),
        (dict(initial=["1/2", "1/3"]), "sums to"),
        (dict(gamma=1), "gamma"),
        (dict(rewards=[[0, float("nan")], [0, 0]]), "rewards[0][1]"),
    ],
)
def test_bad_input_names_the_field(kwargs, needle):
    base = dict(transitions=[[0, 1], [0, 1]], rewards=[[0, 0], [0, 0]], initial=[1, 0], gamma="1/2")
    base.update(kwargs)
    with pytest.raises(InvalidMDP, match=needle.replace("[", r"\[").replace("]", r"\]")):
        FiniteMDP(**base)
