"""The Figure 3 pictures (gama.stick_figures, gama.mapping_figure, ``gama maps``): every domain draws a real
observation as lines that sit where the physics puts the body, and the command writes a PNG or refuses in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from gama import cli
from gama.datasets import load_task_set
from gama.domains import domains, get_domain
from gama.envs.cartpole import CartpoleSwingupEnv
from gama.envs.pendulum import PendulumEnv
from gama.envs.reacher import ReacherEnv
from gama.envs.snake import SnakeEnv
from gama.mapping_figure import draw, episode_states


def _reacher(env: ReacherEnv, obs: np.ndarray) -> list[np.ndarray]:
    k = env.arm.n_links  # the arm as observed (a third-person view's coordinates included): origin, c_1..c_k
    return [np.concatenate([np.zeros((1, 2)), obs[: 2 * k].reshape(k, 2)])]


def _pendulum(env: PendulumEnv, obs: np.ndarray) -> list[np.ndarray]:
    theta = env.state[0]  # the simulator's angle, not the observation: the layout is what is tested
    return [np.array([[0.0, 0.0], [-env.l * np.sin(theta), env.l * np.cos(theta)]])]


def _cart_pole(env: CartpoleSwingupEnv, obs: np.ndarray) -> list[np.ndarray]:
    x, _, theta, _ = env.state
    pole = [[x, 0.0], [x - 2 * env.half_length * np.sin(theta), 2 * env.half_length * np.cos(theta)]]
    return [np.array(pole)]  # the cart's box is not checked: it is decoration around (x, 0)


def _snake(env: SnakeEnv, obs: np.ndarray) -> list[np.ndarray]:
    data, model = env.data, env.model
    head = model.body("head").id
    last = model.body(f"pod{env.n_pods - 1}").id
    front = data.xpos[head] + data.xmat[head].reshape(3, 3) @ [1.5, 0, 0]  # the head capsule's fromto
    joints = [data.xpos[model.body(f"pod{i}").id] for i in range(1, env.n_pods)]
    tail = data.xpos[last] + data.xmat[last].reshape(3, 3) @ [-1.0, 0, 0]
    return [(np.array([front, *joints, tail]) - data.xpos[head])[:, :2]]


# Where each environment's body is, from the simulator (or, for a reacher, the observation's own coordinates).
EXPECTED = {ReacherEnv: _reacher, PendulumEnv: _pendulum, CartpoleSwingupEnv: _cart_pole, SnakeEnv: _snake}


def test_every_domain_has_a_stick_figure():
    assert [name for name, d in domains().items() if d.stick_figure is None] == []


@pytest.mark.parametrize("name", sorted(domains()))
def test_the_drawn_lines_sit_where_the_body_is(name):
    domain = get_domain(name)
    env = domain.make(next(iter(domain.alignment_tasks)))
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(7):  # away from the reset pose (a snake starts nearly straight)
        obs, *_ = env.step(env.action_space.sample())
    expected = EXPECTED[type(env.unwrapped)](env.unwrapped, obs)
    lines = draw(Figure().add_subplot(), domain.stick_figure(obs), "k")
    body = [line.get_xydata() for line in lines if line.get_gid() == "body"]
    np.testing.assert_allclose(body[: len(expected)], expected, atol=1e-5)  # observations are float32
    if domain.goal_dims:
        marks = [line.get_xydata() for line in lines if line.get_gid() == "marks"]
        np.testing.assert_array_equal(marks, [obs[list(domain.goal_dims)][None]])
    env.close()


def test_an_inconsistent_observation_is_drawn_as_given_and_flagged():
    ax = Figure().add_subplot()
    lines = draw(ax, get_domain("pen").stick_figure(np.array([3.0, 0.0, 0.0])), "k")  # cos 3: a pole of length 3
    np.testing.assert_array_equal(lines[0].get_xydata(), [[0.0, 0.0], [0.0, 3.0]])
    assert any("leaves the view" in text.get_text() for text in ax.texts)


def test_columns_run_from_the_first_to_the_last_step(pen_pen_root: Path):
    task_set = load_task_set("pen-pen", root=pen_pen_root)
    steps, states = episode_states(task_set, columns=5)
    observations = task_set.alignment[task_set.tasks[0]][0][0].observations
    assert steps[0] == 0 and steps[-1] == len(observations) - 1 and np.all(np.diff(steps) >= 0)
    np.testing.assert_array_equal(states, observations[steps])


def test_the_command_writes_a_png(pen_pen_root: Path, pen_pen_run: Path, tmp_path: Path, capsys):
    out = tmp_path / "maps" / "pen-pen.png"
    argv = [
        "maps",
        "pen-pen",
        "--alignment",
        str(pen_pen_run),
        "--root",
        str(pen_pen_root),
        "--baselines",
        "random",
        "--columns",
        "3",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    assert f"wrote {out}" in captured.out and "fitting Random" in captured.err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["maps", "pen-pen", "--alignment", "no/such/run"], "no/such/run"),
        (["maps", "pen-cart", "--alignment", "{alignment}"], "'pen-pen', not of 'pen-cart'"),
        (["maps", "pen-pen", "--alignment", "{alignment}", "--root", "{root}", "--task", "nope"], "no alignment task"),
    ],
)
def test_a_mistake_is_one_line_and_exit_2(argv, needle, pen_pen_root: Path, pen_pen_run: Path, capsys):
    status = cli.main([a.format(alignment=pen_pen_run, root=pen_pen_root) for a in argv])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert err.startswith("gama maps: error: ")
