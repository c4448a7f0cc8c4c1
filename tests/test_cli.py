"""The ``alignability`` command line, run in-process through ``main``."""

import json
from importlib import resources

import pytest

from alignability.cli import COMMAND_MODULES, build_parser, main

DATA = resources.files("alignability") / "data"
X, Y = str(DATA / "figure2_x.json"), str(DATA / "figure2_y.json")
WX, WY = str(DATA / "figure2_wait_x.json"), str(DATA / "figure2_wait_y.json")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--help"])
    out = capsys.readouterr().out
    for name in ("solve", "check", "reductions", "joint", "alignable", "demo", "audit"):
        assert name in out
    assert "alignability.audit" in COMMAND_MODULES


def test_audit_runs_from_the_main_cli(capsys):
    code, out, _ = run(capsys, "audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--json")
    assert code == 0 and json.loads(out)["pairs"] == 1


def test_solve_table_and_json(capsys):
    code, out, _ = run(capsys, "solve", X)
    assert code == 0 and "blue red" in out and "10" in out
    code, out, _ = run(capsys, "solve", X, "--json")
    data = json.loads(out)
    assert data["values"] == [10, 10, 10, 10] and data["optimality"][0] == [True, True, False]


def test_check_accepts_names_and_reports_violations(capsys):
    code, out, _ = run(capsys, "check", X, Y, "--phi", "a,a,b,c", "--psi", "green,green,grey")
    assert code == 0 and out.startswith("yes")
    code, out, _ = run(capsys, "check", X, Y, "--phi", "0,1,1,2", "--psi", "0,0,1", "--json")
    data = json.loads(out)
    assert code == 1 and not data["reduction"]
    assert any(v["condition"] == "dynamics" and v["state_x"] == 3 and v["action_x"] == 1 for v in data["violations"])


def test_reductions_list_count_limit(capsys):
    code, out, _ = run(capsys, "reductions", X, Y)
    assert code == 0 and out.startswith("9 reductions") and "a a b c" in out
    code, out, _ = run(capsys, "reductions", X, Y, "--count", "--json")
    assert json.loads(out) == {"count": 9}
    code, out, _ = run(capsys, "reductions", X, Y, "--limit", "2", "--json")
    data = json.loads(out)
    assert len(data["reductions"]) == 2 and data["limit_reached"]
    code, out, _ = run(capsys, "reductions", X, X, "--permutations", "--count")
    assert code == 0 and out.startswith("2 permutations")  # identity and the swap of 1, 2 with blue, red


def test_joint_and_alignable(capsys):
    code, out, _ = run(capsys, "joint", X, Y, WX, WY, "--json")
    assert json.loads(out)["reductions"] == [{"phi": [0, 0, 1, 2], "psi": [0, 0, 1]}]
    code, out, _ = run(capsys, "alignable", Y, X, "--json")
    data = json.loads(out)
    assert data["alignable"] and data["direction"] == "y>=x"


def test_demo_prints_figure2_and_joint_example(capsys):
    code, out, _ = run(capsys, "demo")
    assert code == 0 and "All 9 reductions" in out and "<- Figure 2" in out and "shared by both" in out
    code, out, _ = run(capsys, "demo", "--json")
    data = json.loads(out)
    assert data["joint"]["counts"] == [9, 8] and len(data["joint"]["shared"]) == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["solve", "missing.json"], "no such file"),
        (["check", X, Y, "--phi", "a,a", "--psi", "0,0,1"], "--phi: has 2 entries"),
        (["check", X, Y, "--phi", "a,a,b,zz", "--psi", "0,0,1"], "--phi[3]: 'zz'"),
        (["check", X, Y, "--phi", "0,0,1,9", "--psi", "0,0,1"], "phi[3]: 9 is out of range"),
        (["joint", X, Y, WX], "pairs of files"),
        (["joint", X, Y, Y, Y], "pairs[1]"),
        (["reductions", X, Y, "--limit", "-1"], "--limit"),
    ],
)
def test_errors_are_one_line_with_exit_2(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err


def test_invalid_mdp_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"transitions": [[5]], "rewards": [[0]], "initial": [1], "gamma": "1/2"}))
    code, _, err = run(capsys, "solve", str(bad))
    assert code == 2 and "transitions[0][0]" in err


def test_python_dash_m_runs_the_cli():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "alignability", "--help"], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and "reductions" in done.stdout
