"""The classic domains' ground truths, checked on simulated states, and the linear observation wrappers."""

import gymnasium as gym
import numpy as np
import pytest

from gama.domains import get_domain, get_pair
from gama.envs.cartpole import CartpoleSwingupEnv
from gama.envs.pendulum import PendulumEnv
from gama.envs.wrappers import LinearMap, LinearObservation, PermuteObservation
from gama.experts.linear import LinearObservationPolicy

P = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)


def _shared_rollout(pair_name: str, task: str, seed: int, steps: int = 200):
    """Self and expert domain observations along one rollout with the same seed and the same actions."""
    pair = get_pair(pair_name)
    env_x, env_y = get_domain(pair.self_domain).make(task), get_domain(pair.expert_domain).make(task)
    obs_x, _ = env_x.reset(seed=seed)
    obs_y, _ = env_y.reset(seed=seed)
    rng = np.random.default_rng(seed)
    xs, ys, rewards = [obs_x], [obs_y], []
    for _ in range(steps):
        action = rng.uniform(-2, 2, size=(1,)).astype(np.float32)
        obs_x, r_x, *_ = env_x.step(action)
        obs_y, r_y, *_ = env_y.step(action)
        xs.append(obs_x)
        ys.append(obs_y)
        rewards.append((r_x, r_y))
    return np.array(xs), np.array(ys), np.array(rewards)


@pytest.mark.parametrize("task", ["swingup", "swingup+0.2", "swingup-0.3"])
def test_permuted_pendulum_is_p_times_pendulum(task):
    truth = get_pair("pen-pen").ground_truth
    np.testing.assert_array_equal(truth.state_matrix, P)
    for seed in (0, 1):
        xs, ys, rewards = _shared_rollout("pen-pen", task, seed)
        assert np.ptp(xs, axis=0).min() > 0.1, "the rollout should move every observation entry"
        np.testing.assert_array_equal(truth.state_map(xs), ys[:, list(truth.state_dims)])
        np.testing.assert_array_equal(xs @ P.T, ys)
        np.testing.assert_array_equal(rewards[:, 0], rewards[:, 1])  # same system, same reward: f* is exact
    action = np.array([[0.7], [-1.5]])
    np.testing.assert_array_equal(truth.action_map(action), action)


def test_pendulum_swingup_is_gymnasium_pendulum_v1_bit_for_bit():
    ours, stock = get_domain("pen").make("swingup"), gym.make("Pendulum-v1")
    rng = np.random.default_rng(3)
    for seed in (0, 5):
        a, _ = ours.reset(seed=seed)
        b, _ = stock.reset(seed=seed)
        np.testing.assert_array_equal(a, b)
        for _ in range(200):
            action = rng.uniform(-3, 3, size=(1,)).astype(np.float32)
            a, r_a, term_a, trunc_a, _ = ours.step(action)
            b, r_b, term_b, trunc_b, _ = stock.step(action)
            np.testing.assert_array_equal(a, b)
            assert (r_a, term_a, trunc_a) == (r_b, term_b, trunc_b)
        assert trunc_a, "200-step time limit"


def test_pendulum_target_shifts_only_the_reward():
    upright, tilted = PendulumEnv(target=0.0), PendulumEnv(target=0.3)
    upright.reset(seed=2)
    tilted.reset(seed=2)
    upright.state = tilted.state = np.array([0.3, 0.0])
    obs_u, r_u, *_ = upright.step(np.zeros(1, np.float32))
    obs_t, r_t, *_ = tilted.step(np.zeros(1, np.float32))
    np.testing.assert_array_equal(obs_u, obs_t)
    assert r_t == 0.0 and r_u == pytest.approx(-0.09)
    with pytest.raises(ValueError, match="target"):
        PendulumEnv(target=0.5)  # 5 sin(0.5) > 2: no torque can hold it


def test_mirror_symmetry_named_in_the_notes_holds():
    """theta -> -theta, u -> -u maps pendulum (and cart-pole) trajectories to trajectories: the mirror maps
    in the ground-truth notes are reductions too, for the upright task."""
    for make, flip in ((PendulumEnv, np.array([1, -1, -1])), (CartpoleSwingupEnv, np.array([-1, -1, 1, -1, -1]))):
        env, mirror = make(), make()
        env.reset(seed=0)
        mirror.reset(seed=0)
        mirror.state = -env.state
        rng = np.random.default_rng(0)
        for _ in range(50):
            u = rng.uniform(-2, 2, size=(1,)).astype(np.float32)
            obs, reward, *_ = env.step(u)
            obs_m, reward_m, *_ = mirror.step(-u)
            np.testing.assert_allclose(obs_m, flip * obs, atol=1e-6)
            assert reward_m == pytest.approx(reward)


def test_pen_cart_ground_truth_keeps_pole_angle_and_velocity():
    truth = get_pair("pen-cart").ground_truth
    assert truth.state_dims == (2, 3, 4) and truth.action_map is None
    pen, cart = PendulumEnv(), CartpoleSwingupEnv()
    pen.reset(seed=0)
    cart.reset(seed=0)
    for theta, theta_dot in ((0.4, -1.0), (-2.5, 3.0), (np.pi, 0.2)):
        pen.state = np.array([theta, theta_dot])
        cart.state = np.array([0.3, -0.2, theta, theta_dot])
        mapped = truth.state_map(pen._get_obs()[None])
        np.testing.assert_allclose(mapped, cart._observation()[None, list(truth.state_dims)], atol=1e-6)


@pytest.mark.parametrize("start", [0.2, -0.2, np.pi - 0.3])
def test_pen_and_pole_share_the_angle_convention(start):
    """Left alone from the same angle, both poles move the same way: the identity map respects the sign."""
    pen, cart = PendulumEnv(), CartpoleSwingupEnv()
    pen.reset(seed=0)
    cart.reset(seed=0)
    pen.state = np.array([start, 0.0])
    cart.state = np.array([0.0, 0.0, start, 0.0])
    for _ in range(5):
        pen.step(np.zeros(1, np.float32))
        cart.step(np.zeros(1, np.float32))
    assert np.sign(pen.state[1]) == np.sign(cart.state[3]) != 0


def test_pen_cart_ground_truth_is_not_a_per_step_reduction():
    """The two control steps differ (0.05 s against 0.02 s), so from matched states one step moves the
    pendulum's angle 2.5x as far as the pole's: no transition of the pendulum maps, under the identity on the
    pole, to a transition of the cart-pole (docs/environments.md, "Time-step caveat")."""

    def one_step_angles(cart_tau: float) -> tuple[float, float]:
        pen, cart = PendulumEnv(), CartpoleSwingupEnv(tau=cart_tau)
        pen.reset(seed=0)
        cart.reset(seed=0)
        pen.state = np.array([0.0, 2.0])
        cart.state = np.array([0.0, 0.0, 0.0, 2.0])
        pen.step(np.zeros(1, np.float32))
        cart.step(np.zeros(1, np.float32))
        return pen.state[0], cart.state[2]

    assert PendulumEnv().dt == 0.05 and get_domain("cart").make("swingup").unwrapped.tau == 0.02
    pen_angle, cart_angle = one_step_angles(0.02)
    assert pen_angle == pytest.approx(2.5 * cart_angle, rel=0.02)
    # pen<->cart50's cart-pole steps at the pendulum's 0.05 s: the same matched step moves both angles alike.
    assert get_domain("cart50").make("swingup").unwrapped.tau == 0.05
    assert np.allclose(one_step_angles(0.05), pen_angle, rtol=0.02)
    with pytest.raises(ValueError, match="tau"):
        CartpoleSwingupEnv(tau=0.0)


def test_cartpole_physics_conserves_energy_and_momentum_without_force():
    """The equations of motion (no friction) conserve energy and horizontal momentum: checked with a small step."""
    env = CartpoleSwingupEnv()
    env.reset(seed=0)
    env.tau = 1e-4
    m, big_m, length, g = env.pole_mass, env.cart_mass, env.half_length, env.gravity

    def energy_and_momentum(state):
        _, x_dot, theta, theta_dot = state
        vx, vy = x_dot - length * np.cos(theta) * theta_dot, -length * np.sin(theta) * theta_dot
        kinetic = 0.5 * big_m * x_dot**2 + 0.5 * m * (vx**2 + vy**2) + 0.5 * (m * length**2 / 3) * theta_dot**2
        return kinetic + m * g * length * np.cos(theta), big_m * x_dot + m * vx

    env.state = np.array([0.0, 0.0, 0.3, 0.0])
    start = energy_and_momentum(env.state)
    for _ in range(10_000):
        env.step(np.zeros(1, np.float32))
    assert abs(env.state[2] - 0.3) > 1, "the pole should have fallen"
    np.testing.assert_allclose(energy_and_momentum(env.state), start, atol=1e-2)


def test_cartpole_leaving_the_track_ends_with_the_crash_reward():
    env = get_domain("cart").make("swingup")
    env.reset(seed=0)
    for _ in range(200):
        _, reward, terminated, truncated, _ = env.step(np.array([20.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and reward == -100.0


def test_linear_observation_wrapper_bounds_inverse_and_errors():
    matrix = np.array([[2.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    env = LinearObservation(PendulumEnv(), matrix, offset=[1.0, 0.0, 0.0])
    np.testing.assert_array_equal(env.observation_space.low, [-2.0, -8.0, -1.0])
    np.testing.assert_array_equal(env.observation_space.high, [4.0, 8.0, 1.0])
    obs, _ = env.reset(seed=0)
    inner = env.unwrapped._get_obs()
    np.testing.assert_allclose(obs, matrix @ inner + [1, 0, 0], rtol=1e-6)
    np.testing.assert_allclose(env.inverse(obs), inner, atol=1e-6)
    with pytest.raises(ValueError, match="invertible"):
        LinearObservation(PendulumEnv(), np.ones((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        LinearObservation(PendulumEnv(), np.eye(2))
    with pytest.raises(ValueError, match="permutation"):
        PermuteObservation(PendulumEnv(), (0, 0, 1))
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(batch, 3\)"):
        LinearMap(np.eye(3))(np.zeros((4, 5)))


def test_unbounded_entries_stay_unbounded_and_policies_see_the_base_observation():
    env = PermuteObservation(CartpoleSwingupEnv(), (4, 2, 3, 0, 1))
    assert np.isinf(env.observation_space.high[[0, 3, 4]]).all() and (env.observation_space.high[[1, 2]] == 1).all()

    class Recorder:
        def reset(self, seed=None):
            pass

        def act(self, observation):
            self.seen = observation
            return np.zeros(1, np.float32)

    recorder = Recorder()
    policy = LinearObservationPolicy(recorder, env.matrix)
    obs, _ = env.reset(seed=1)
    policy.act(obs)
    np.testing.assert_allclose(recorder.seen, env.unwrapped._observation(), atol=1e-6)
