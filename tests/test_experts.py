"""Expert quality on a few seeds, for every registered domain: it must beat a random policy everywhere, and
meet the stated return and success thresholds where this file states them (benchmarks/experts.py measures
the same on more episodes, against references)."""

import numpy as np
import pytest

from gama.domains import domains, get_domain

# Not the seeds the experts were tuned on (0-49). Domains with a threshold get 5 episodes (the pendulum's
# return depends strongly on its start); the others 3, to keep long-episode domains fast.
SEEDS = range(200, 205)
FEW_SEEDS = range(200, 203)
# domain -> (least mean return over SEEDS, least fraction of episodes ending with info["is_success"]).
THRESHOLDS = {
    "pen": (-200.0, 1.0),  # measured -142; SB3 SAC's published mean on Pendulum-v1 is -176
    "pen-perm": (-200.0, 1.0),
    "cart": (135.0, 1.0),  # measured 149 of at most 200
    "cart50": (135.0, 1.0),  # stepped at 0.05 s (pen<->cart50)
}


def _tasks(name: str) -> list[str]:
    """Two alignment tasks and one target task: enough to catch a task the expert ignores, and fast."""
    domain = get_domain(name)
    return list(domain.alignment_tasks)[:2] + list(domain.target_tasks)[:1]


def _episodes(name: str, task: str, policy_for, seeds=None) -> tuple[np.ndarray, list[bool | None]]:
    seeds = seeds if seeds is not None else (SEEDS if name in THRESHOLDS else FEW_SEEDS)
    domain = get_domain(name)
    env = domain.make(task)
    returns, successes = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        policy = policy_for(env, seed)
        total, done, info = 0.0, False, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
        successes.append(info.get("is_success"))
    return np.array(returns), successes


class _Random:
    def __init__(self, env, seed):
        self.space = env.action_space
        self.space.seed(seed)

    def act(self, observation):
        return self.space.sample()


def _expert(name, task):
    def make(env, seed):
        policy = get_domain(name).expert(task)
        policy.reset(seed=seed)
        return policy

    return make


CASES = [(name, task) for name in sorted(domains()) for task in _tasks(name)]


@pytest.mark.parametrize(("name", "task"), CASES)
def test_expert_beats_random_and_meets_its_threshold(name, task):
    expert_returns, successes = _episodes(name, task, _expert(name, task))
    random_returns, _ = _episodes(name, task, _Random)
    assert expert_returns.mean() > random_returns.mean() + 0.5 * abs(random_returns.mean()), (
        expert_returns,
        random_returns,
    )
    if name in THRESHOLDS:
        least_return, least_success = THRESHOLDS[name]
        assert expert_returns.mean() >= least_return, expert_returns
        assert np.mean([bool(s) for s in successes]) >= least_success, successes


def test_classic_thresholds_name_registered_domains():
    assert set(THRESHOLDS) <= set(domains())


def test_expert_is_deterministic():
    for name in sorted(domains()):
        task = _tasks(name)[0]
        first, _ = _episodes(name, task, _expert(name, task), seeds=(200,))
        second, _ = _episodes(name, task, _expert(name, task), seeds=(200,))
        np.testing.assert_array_equal(first, second)


def test_pendulum_expert_plans_with_the_environment_s_own_model():
    """The value table's reward and next state (as interpolation weights on its grid) match env.step."""
    from gama.envs.pendulum import PendulumEnv
    from gama.experts.pendulum import PendulumValueTable

    table = PendulumValueTable(target=0.2, n_theta=32, n_speed=17, n_actions=3, horizon=2)
    thetas = np.linspace(-np.pi, np.pi, 32, endpoint=False)
    speeds = np.linspace(-8, 8, 17)
    env = PendulumEnv(target=0.2)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        theta, speed, torque = rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8), rng.uniform(-2, 2)
        env.state = np.array([theta, speed])
        _, reward, *_ = env.step(np.array([torque], np.float32))
        model_reward, corners, weights = table.model(
            np.array([theta]), np.array([speed]), np.array([np.float32(torque)])
        )
        assert model_reward[0] == pytest.approx(reward, abs=1e-9)
        corner_theta, corner_speed = thetas[corners[0] // 17], speeds[corners[0] % 17]
        # the interpolation point, unwrapped next to the first corner, is the env's next state
        unwrapped = corner_theta[0] + (corner_theta - corner_theta[0] + np.pi) % (2 * np.pi) - np.pi
        point = np.array([weights[0] @ unwrapped, weights[0] @ corner_speed])
        new_theta, new_speed = env.state
        assert (point[0] - new_theta + np.pi) % (2 * np.pi) - np.pi == pytest.approx(0, abs=1e-9)
        assert point[1] == pytest.approx(new_speed, abs=1e-6)
