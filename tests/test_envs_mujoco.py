"""MuJoCo domains: observation layouts, task tables, ground-truth maps, dynamics noise, determinism."""

import math
import os

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gama.domains import get_domain, get_pair
from gama.envs.reacher import ReacherEnv, corner_goals, third_person_matrix, wall_goals
from gama.envs.snake import SnakeEnv

REACHERS = ["reach2", "reach3", "reach2-tp1", "reach2-tp2", "reach2-noisy"]
SNAKES = ["snake3", "snake4"]


def rollout(env: gym.Env, seed: int, actions: np.ndarray) -> np.ndarray:
    observations = [env.reset(seed=seed)[0]]
    for action in actions:
        observations.append(env.step(action)[0])
    return np.array(observations)


def random_actions(env: gym.Env, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    return rng.uniform(low, high, size=(n, *env.action_space.shape)).astype(np.float32)


def test_registry_holds_the_mujoco_domains_and_pairs():
    for name in REACHERS + SNAKES:
        assert get_domain(name).name == name
    truths = {name: get_pair(name).ground_truth for name in ("reach2-reach2tp1", "reach2-reach2tp2", "reach2-dyn")}
    assert all(truth is not None and truth.state_matrix.shape == (6, 6) for truth in truths.values())
    assert get_pair("reach2-reach3").ground_truth is None
    assert get_pair("snake4-snake3").ground_truth is None
    assert (get_pair("snake4-snake3").self_domain, get_pair("snake4-snake3").expert_domain) == ("snake4", "snake3")
    assert get_pair("reach2-dyn").expert_domain == "reach2-noisy"


def test_goal_sets_are_exactly_the_papers():
    r = (0.15, 0.20, 0.25)
    wall = {(s * x, 0.0) for x in r for s in (1, -1)} | {(0.0, s * x) for x in r for s in (1, -1)}
    corner = {(sx * x / math.sqrt(2), sy * x / math.sqrt(2)) for x in r for sx in (1, -1) for sy in (1, -1)}
    assert set(wall_goals().values()) == wall and len(wall_goals()) == 12
    assert set(corner_goals().values()) == corner and len(corner_goals()) == 12
    domain = get_domain("reach2")
    assert {tuple(kw["goal"]) for kw in domain.alignment_tasks.values()} == wall
    assert all(kw["random_first_joint"] for kw in domain.alignment_tasks.values())
    target_goals = {tuple(kw["goal"]) for kw in domain.target_tasks.values() if "goal" in kw}
    assert target_goals == corner
    assert domain.target_tasks["push"]["task"] == "push" and domain.target_tasks["write"]["task"] == "write"


@pytest.mark.parametrize("n_links, segments", [(2, (0.15, 0.16)), (3, (0.1, 0.1, 0.11))])
def test_reacher_observation_is_joint_coordinates_velocities_goal(n_links, segments):
    env = ReacherEnv(n_links=n_links, goal=(0.0, -0.2))
    observations = rollout(env, 3, random_actions(env, 30))
    k = n_links
    assert observations.shape == (31, 3 * k + 2)
    points = np.concatenate([np.zeros((31, 1, 2)), observations[:, : 2 * k].reshape(31, k, 2)], axis=1)
    lengths = np.linalg.norm(np.diff(points, axis=1), axis=2)
    np.testing.assert_allclose(lengths, np.broadcast_to(segments, lengths.shape), atol=1e-9)
    np.testing.assert_allclose(observations[-1, 2 * k : 3 * k], env.data.qvel[:k])
    np.testing.assert_allclose(observations[:, -2:], np.broadcast_to((0.0, -0.2), (31, 2)))
    assert env.observation_space.shape == (3 * k + 2,) and env.action_space.shape == (k,)
    np.testing.assert_allclose(env.action_space.high, 0.5)


def test_reacher_physics_parameters():
    env = ReacherEnv(n_links=3)
    m = env.model
    assert m.opt.timestep == 0.01 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and env.frame_skip == 2
    np.testing.assert_allclose(m.actuator_gear[:, 0], 200.0)
    np.testing.assert_allclose(m.dof_armature[:3], 1.0)
    np.testing.assert_allclose(m.dof_damping[:3], 1.0)
    assert not m.jnt_limited[0]
    np.testing.assert_allclose(m.jnt_range[1:3], [[-0.9, 0.9], [-3.0, 3.0]])
    np.testing.assert_allclose(m.jnt_range[-2:], [[-0.37, 0.37], [-0.37, 0.37]])


def test_reach_reward_and_initial_states():
    env = ReacherEnv(goal=(0.2, 0.0))
    env.reset(seed=0)
    action = np.array([0.3, -0.2], dtype=np.float32)
    _, reward, terminated, truncated, info = env.step(action)
    expected = -np.linalg.norm(env.fingertip - np.array([0.2, 0.0])) - np.sum(action.astype(np.float64) ** 2)
    assert reward == pytest.approx(expected) and not terminated and not truncated
    assert info["distance"] == pytest.approx(np.linalg.norm(env.fingertip - (0.2, 0.0)))
    firsts = []
    for random_first_joint in (False, True):
        env = ReacherEnv(random_first_joint=random_first_joint)
        angles = []
        for seed in range(40):
            env.reset(seed=seed)
            angles.append(env.data.qpos[:2].copy())
            assert np.all(np.abs(env.data.qvel[:2]) <= 0.005)
        firsts.append(np.array(angles))
    assert np.all(np.abs(firsts[0]) <= 0.1)
    assert np.all(np.abs(firsts[1][:, 1]) <= 0.1) and np.all(np.abs(firsts[1][:, 0]) <= math.pi)
    assert np.ptp(firsts[1][:, 0]) > 4.0  # diverse starts for the alignment tasks


def test_gym_make_horizons():
    domain = get_domain("reach2")
    assert domain.make("wall-0.15-e").spec.max_episode_steps == 60
    assert domain.make("push").spec.max_episode_steps == 500
    assert domain.make("write").spec.max_episode_steps == 500
    assert get_domain("snake3").make("forward").spec.max_episode_steps == 1000


@pytest.mark.parametrize("pair_name, view", [("reach2-reach2tp1", "tp1"), ("reach2-reach2tp2", "tp2")])
def test_third_person_observation_is_the_exact_matrix_times_reach2s(pair_name, view):
    pair = get_pair(pair_name)
    task = "corner-0.20-nw"
    self_env = get_domain(pair.self_domain).make(task)
    expert_env = get_domain(pair.expert_domain).make(task)
    actions = random_actions(self_env, 40, seed=1)
    obs_x, obs_y = rollout(self_env, 5, actions), rollout(expert_env, 5, actions)
    matrix = third_person_matrix(view, 2)
    np.testing.assert_allclose(obs_y[:, :6], obs_x[:, :6] @ matrix.T, atol=1e-12)
    np.testing.assert_array_equal(obs_y[:, 6:], obs_x[:, 6:])  # the goal is passed through
    truth = pair.ground_truth
    assert truth.state_dims == tuple(range(6))
    np.testing.assert_array_equal(truth.state_matrix, matrix)
    np.testing.assert_allclose(truth.state_map(obs_x), obs_y[:, list(truth.state_dims)], atol=1e-12)
    np.testing.assert_array_equal(truth.action_map(actions), actions)
    assert np.ptp(obs_x[:, :4]) > 0.1  # the arm moved: the check covered more than one configuration


def test_third_person_matrices_on_the_papers_examples():
    tp1 = third_person_matrix("tp1", 2)
    tp2 = third_person_matrix("tp2", 2)
    state = np.array([1.0, 1.0, 1.0, 1.0, 0.3, -0.4])
    np.testing.assert_allclose(tp1 @ state, [1, math.cos(math.pi / 6), 1, math.cos(math.pi / 6), 0.3, -0.4])
    np.testing.assert_allclose(tp2 @ state, [-1, -1, -1, -1, 0.3, -0.4])
    np.testing.assert_allclose(third_person_matrix("tp1", 2, math.degrees(math.acos(0.7)))[:2, :2], np.diag([1, 0.7]))
    with pytest.raises(ValueError, match="view"):
        third_person_matrix("tp3")
    with pytest.raises(ValueError, match="tilt_degrees"):
        third_person_matrix("tp1", 2, 90.0)


def test_dynamics_noise_changes_only_the_expert_domains_transitions():
    self_env = get_domain("reach2").make("wall-0.20-n")
    noisy_env = get_domain("reach2-noisy").make("wall-0.20-n")
    quiet_env = gym.make("dail/Reacher2Noisy-v0", goal=(0.0, 0.2), random_first_joint=True, dynamics_noise=0.0)
    actions = random_actions(self_env, 20, seed=2)
    obs_x = rollout(self_env, 7, actions)
    obs_y = rollout(noisy_env, 7, actions)
    np.testing.assert_array_equal(obs_y[0], obs_x[0])  # same initial state distribution and seed
    assert np.all(np.abs(obs_y[1:, 4:6] - obs_x[1:, 4:6]).max(axis=1) > 1e-6)  # every transition perturbed
    np.testing.assert_array_equal(rollout(quiet_env, 7, actions), obs_x)  # noise is the only difference
    np.testing.assert_array_equal(rollout(noisy_env, 7, actions), obs_y)  # and it is seeded
    truth = get_pair("reach2-dyn").ground_truth
    np.testing.assert_array_equal(truth.state_map(obs_x), obs_x[:, :6])


def test_action_gain_saturates():
    plain, gained = ReacherEnv(), ReacherEnv(action_gain=10.0)
    plain.reset(seed=0), gained.reset(seed=0)
    plain.step(np.array([0.5, -0.5])), gained.step(np.array([0.05, -0.05]))
    np.testing.assert_allclose(gained.data.qpos, plain.data.qpos)


def test_push_and_write_rewards():
    env = ReacherEnv(task="push")
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs[-2:], (-0.2, 0.0))  # the destination (paper); "zero" is the code's option
    assert ReacherEnv(task="push", push_goal_slot="zero").reset(seed=0)[0][-2:].tolist() == [0.0, 0.0]
    _, reward, terminated, _, info = env.step(np.zeros(2))
    d = np.linalg.norm(env.box - np.array([-0.2, 0.0]))
    assert reward == pytest.approx(0.25 * -d) and info["distance"] == pytest.approx(d) and not terminated
    qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
    qpos[2:4] = (-0.19, -0.2)  # the box slides to within 0.05 of the destination
    env.set_state(qpos, qvel)
    _, reward, terminated, _, info = env.step(np.zeros(2))
    d = np.linalg.norm(env.box - np.array([-0.2, 0.0]))
    assert d < 0.05 and reward == pytest.approx(0.25 * (100 - d)) and terminated and info["is_success"]

    env = ReacherEnv(task="write", waypoints=[(0.3, 0.0), (0.0, 0.3)])
    obs, _ = env.reset(seed=0)  # the arm starts stretched along +x: the fingertip is near (0.31, 0)
    np.testing.assert_allclose(obs[-2:], (0.3, 0.0))
    obs, reward, terminated, _, info = env.step(np.zeros(2))
    assert reward == 100.0 and info["waypoints_reached"] == 1 and not terminated
    np.testing.assert_allclose(obs[-2:], (0.0, 0.3))  # the goal slot shows the next waypoint
    obs, reward, terminated, _, _ = env.step(np.zeros(2))
    assert reward == -1.0 and not terminated


def test_snake_layout_and_reward():
    for n_pods, domain in ((3, "snake3"), (4, "snake4")):
        env = get_domain(domain).make("forward").unwrapped
        assert env.observation_space.shape == (2 * n_pods + 2,) and env.action_space.shape == (n_pods - 1,)
        m = env.model
        assert m.opt.timestep == 0.01 and env.frame_skip == 4 and m.opt.viscosity == 0.1
        np.testing.assert_allclose(m.actuator_gear[:, 0], 150.0)
        np.testing.assert_allclose(np.degrees(m.jnt_range[3:]), np.broadcast_to([-100, 100], (n_pods - 1, 2)))
        assert list(m.jnt_type[:3]) == [mujoco.mjtJoint.mjJNT_SLIDE] * 2 + [mujoco.mjtJoint.mjJNT_HINGE]
        assert m.nu == n_pods - 1 and not m.jnt_limited[2]  # the head's rotation is free and unactuated
        env.reset(seed=0)
        action = np.full(n_pods - 1, 0.7)
        x_before = env.data.qpos[0]
        obs, reward, *_ = env.step(action)
        np.testing.assert_allclose(obs, np.concatenate([env.data.qpos[2:], env.data.qvel]))
        expected = (env.data.qpos[0] - x_before) / 0.04 - 0.0003 / n_pods * np.sum(action**2)
        assert reward == pytest.approx(expected)


@pytest.mark.parametrize("name", REACHERS + SNAKES)
def test_envs_pass_check_env_and_are_deterministic(name):
    domain = get_domain(name)
    task = next(iter(domain.alignment_tasks))
    env = domain.make(task)
    check_env(env.unwrapped, skip_render_check=True)
    actions = random_actions(env, 25, seed=3)
    first, second = rollout(env, 11, actions), rollout(domain.make(task), 11, actions)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(rollout(env, 12, actions)[0], first[0])
    assert len(domain.observation_labels) == env.observation_space.shape[0]
    assert len(domain.action_labels) == env.action_space.shape[0]
    assert set(domain.agent_dims) | set(domain.goal_dims) == set(range(env.observation_space.shape[0]))


@pytest.mark.parametrize("name, task", [("reach2-tp1", "push"), ("snake4", "forward")])
def test_rgb_array_rendering(name, task):
    env = get_domain(name).make(task, render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        frame = env.render()
    except (mujoco.FatalError, RuntimeError, ImportError, AttributeError) as error:  # no OpenGL context here
        pytest.skip(f"no headless OpenGL: {error}")
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="n_links"):
        ReacherEnv(n_links=4)
    with pytest.raises(ValueError, match="task"):
        ReacherEnv(task="draw")
    with pytest.raises(ValueError, match="goal"):
        ReacherEnv(goal=(0.5, 0.0))
    with pytest.raises(ValueError, match="dynamics_noise"):
        ReacherEnv(dynamics_noise=-1.0)
    with pytest.raises(ValueError, match="n_pods"):
        SnakeEnv(n_pods=1)
    env = ReacherEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_snake3_is_gymnasiums_swimmer():
    """snake3's generated model steps exactly like gymnasium's Swimmer asset, so Swimmer results compare."""
    path = os.path.join(os.path.dirname(gym.__file__), "envs", "mujoco", "assets", "swimmer.xml")
    if not os.path.exists(path):
        pytest.skip("gymnasium's Swimmer asset is not installed")
    swimmer = mujoco.MjModel.from_xml_path(path)
    env = SnakeEnv(3)
    env.reset(seed=0)
    data = mujoco.MjData(swimmer)
    data.qpos[:], data.qvel[:] = env.data.qpos, env.data.qvel
    for action in random_actions(env, 200, seed=4):
        env.step(action)
        data.ctrl[:] = action
        mujoco.mj_step(swimmer, data, nstep=4)
    np.testing.assert_array_equal(env.data.qpos, data.qpos)
    assert abs(env.data.qpos[0]) > 0.05  # it swam somewhere
