"""The ``alignability`` command line, run in-process through ``main``."""

import json
import os
import time
from importlib import resources

import pytest

from alignability.cli import build_parser, main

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


def test_audit_runs_from_the_main_cli(capsys):
    code, out, _ = run(capsys, "audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--json")
    assert code == 0 and json.loads(out)["certificate"]["pairs"] == 1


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
    code, out, _ = run(capsys, "joint", X, Y, WX, WY)
    assert out.startswith("1 reduction shared by 2 pairs\n")  # one, not "1 reductions"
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


# -- integrity (issue 18): option values, numbers of any accepted size, Ctrl-C -------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["audit", "--keep", "-5"], "argument --keep: must be >= 0, got -5"),
        (["audit", "--max-states", "0"], "argument --max-states: must be >= 1, got 0"),
        (["audit", "--census-states", "-1"], "argument --census-states: must be >= 1"),
        (["audit", "--census-actions", "two"], "argument --census-actions: expected a whole number >= 1, got 'two'"),
        (["audit", "--max-actions", "1e3"], "argument --max-actions: expected a whole number"),
        (["reductions", X, Y, "--limit", "1_000"], "argument --limit: expected a whole number >= 0, got '1_000'"),
        (["joint", X, Y, "--limit", "\uff15"], "argument --limit: expected a whole number"),  # a full-width 5
        (["joint", X, Y, "--limit", "9" * 5000], "argument --limit: expected a whole number"),
        (["check", X, Y, "--phi", "0,0,1,\uff12", "--psi", "0,0,1"], "--phi[3]: '\uff12' is neither an index"),
        (["solve"], "the following arguments are required: file"),
    ],
)
def test_bad_option_values_are_one_line_with_exit_2(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err and not out


def test_audit_accepts_keep_zero(capsys):
    code, out, _ = run(
        capsys, "audit", "--max-states", "1", "--max-actions", "1", "--census-states", "1", "--keep", "0"
    )
    assert code == 0 and "Assumption 1" in out


def mdp_file(tmp_path, name, rewards, gamma) -> str:
    """A file of self-loops with one action: state s earns rewards[s] forever, so V*(s) = rewards[s] / (1 - gamma)."""
    path = tmp_path / name
    path.write_text(
        json.dumps(
            {
                "transitions": [[s] for s in range(len(rewards))],
                "rewards": [[r] for r in rewards],
                "initial": [1] + [0] * (len(rewards) - 1),
                "gamma": gamma,
            }
        )
    )
    return str(path)


def test_solve_prints_values_of_any_accepted_size(tmp_path, capsys):
    path = mdp_file(tmp_path, "big.json", ["1e400", "1e-9999", "-3"], "1/2")
    code, out, _ = run(capsys, "solve", path)
    lines = out.splitlines()
    assert code == 0 and lines[0].endswith("gamma = 1/2")
    assert lines[2].split()[:3] == ["0", "~2e+400", "2e+400"]
    assert lines[3].split()[:3] == ["1", "~2e-9999", "2e-9999"]
    assert lines[4].split()[:3] == ["2", "-6", "-6"]
    code, out, _ = run(capsys, "solve", path, "--json")
    values = json.loads(out)["values"]
    assert values[0] == 2 * 10**400 and values[2] == -6
    assert values[1] == "1/5" + "0" * 9998  # exact: 2 / 10**9999

    dense = "9" * 9_999 + "/1" + "0" * 9_999  # 1 - 10**-9999
    path = mdp_file(tmp_path, "dense.json", ["1"], dense)
    code, out, _ = run(capsys, "solve", path)
    assert code == 0 and "gamma = ~1\n" in out and out.splitlines()[2].split()[:3] == ["0", "~1e+9999", "1e+9999"]
    code, out, _ = run(capsys, "solve", path, "--json")
    assert json.loads(out)["values"] == ["1" + "0" * 9_999]  # 10**9999: a string past 640 digits


def test_a_twelve_byte_number_is_refused_at_once(tmp_path):
    import subprocess
    import sys

    path = mdp_file(tmp_path, "hostile.json", ["0", "0", "1e100000000"], "1/2")
    done = subprocess.run(
        [sys.executable, "-m", "alignability", "solve", path], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "rewards[2][0]: '1e100000000' has more than 10000 digits" in done.stderr


# Ctrl-C's default handler, restored: a shell's background job (CI started with `&`) inherits SIGINT ignored.
READY = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from alignability.cli import main; print('ready', flush=True); sys.exit(main(sys.argv[1:]))"
)


def _mdp_file(path, transitions, rewards, gamma="1/2"):
    n = len(transitions)
    path.write_text(
        json.dumps({"transitions": transitions, "rewards": rewards, "initial": [1] + [0] * (n - 1), "gamma": gamma})
    )
    return str(path)


@pytest.mark.parametrize("command", ["reductions", "count over many actions", "solve", "audit"])
def test_ctrl_c_prints_one_line_and_exits_130(tmp_path, command):
    """Work that is long for a small file (12! * 3! reductions to list, 300! maps of 300 actions to count,
    200 states of 3,000-bit rewards to solve exactly, an audit) stops at Ctrl-C with one line."""
    import random
    import signal
    import subprocess
    import sys
    import time

    path, busy = tmp_path / "mdp.json", 1  # seconds of work before Ctrl-C
    if command == "reductions":
        argv = ["reductions", *[_mdp_file(path, [[s] * 3 for s in range(12)], [[0] * 3] * 12)] * 2]
    elif command == "count over many actions":
        argv = ["reductions", "--count", *[_mdp_file(path, [[0] * 300], [[0] * 300])] * 2]
    elif command == "solve":  # about 4 s to read the file and take the rewards' common denominator, then minutes
        rng = random.Random(0)
        big = [[f"{rng.getrandbits(3000)}/{rng.getrandbits(3000) | 1}" for _ in range(2)] for _ in range(200)]
        argv = ["solve", _mdp_file(path, [[rng.randrange(200), rng.randrange(200)] for _ in range(200)], big)]
        busy = 8
    else:
        argv = ["audit", "--max-states", "4", "--max-actions", "3"]
    proc = subprocess.Popen(
        [sys.executable, "-c", READY, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline() == "ready\n"
    time.sleep(busy)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, (proc.returncode, err)
    assert err == "alignability: interrupted; nothing was printed or saved\n" and not out


def test_a_special_file_is_refused_not_read(capsys, tmp_path):
    """A FIFO would block the read forever and a device never end it: both refused at once, in one line."""
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    started = time.monotonic()
    for argv in (["solve", str(fifo)], ["reductions", str(fifo), Y], ["solve", "/dev/zero"], ["solve", str(tmp_path)]):
        code, _, err = run(capsys, *argv)
        assert code == 2 and "not a regular file" in err and err.count("\n") == 1, (argv, err)
    assert time.monotonic() - started < 5


def test_a_chain_whose_exact_values_outgrow_memory_is_refused_in_one_line(tmp_path):
    """A 1.4 MB file, a chain of 10^5 states with gamma = 1/2: its exact values would take 600 MB (and a longer
    chain any machine's memory). The solver refuses past alignability.solve.MAX_EXACT_BITS, within seconds."""
    import subprocess
    import sys

    n = 10**5
    path = _mdp_file(tmp_path / "chain.json", [[min(s + 1, n - 1)] for s in range(n)], [[0]] * (n - 1) + [[1]])
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "alignability", "solve", path], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and not done.stdout, done.stderr
    assert "alignability: error: the exact values pass 1,073,741,824 bits" in done.stderr
    assert time.monotonic() - started < 60


def test_a_bad_map_entry_lists_few_of_many_names(capsys, tmp_path):
    """The error names M_y's actions it would accept, cut to one short line when there are thousands."""
    many = _mdp_file(tmp_path / "many.json", [[0] * 5000], [[0] * 5000])
    code, _, err = run(capsys, "check", many, many, "--phi", "0", "--psi", ",".join(["0"] * 4999 + ["x" * 10**5]))
    assert code == 2 and err.count("\n") == 1 and len(err) < 400, err[:400]
    assert "--psi[4999]: 'xxxx" in err and "is neither an index nor an action name of M_y (0, 1, 2," in err
