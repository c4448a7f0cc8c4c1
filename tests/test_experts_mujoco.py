"""Expert quality on a few seeds: reach within 0.05, push the block home, write every vertex, swim."""

import numpy as np
import pytest

from gama.domains import get_domain
from gama.envs.reacher import ARMS
from gama.experts.reacher import jacobian, joint_angles

REACH_TASKS = ["wall-0.15-e", "wall-0.25-s", "wall-0.20-w", "corner-0.25-nw", "corner-0.15-se", "corner-0.20-sw"]


def episode(domain_name: str, task: str, seed: int, policy=None):
    domain = get_domain(domain_name)
    env = domain.make(task)
    policy = domain.expert(task) if policy is None else policy
    policy.reset(seed)
    obs, info = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total, steps, done = total + reward, steps + 1, terminated or truncated
    return total, steps, info


class RandomPolicy:
    def __init__(self, space):
        self.space = space

    def reset(self, seed=None):
        self.space.seed(seed)

    def act(self, obs):
        return self.space.sample()


@pytest.mark.parametrize("name", ["reach2", "reach3", "reach2-tp1", "reach2-tp2", "reach2-noisy"])
def test_reach_experts_end_on_the_goal_and_beat_random(name):
    results = [episode(name, task, seed) for task in REACH_TASKS for seed in (0, 1)]
    success = np.mean([info["is_success"] for *_, info in results])
    assert success >= (0.9 if name == "reach3" else 1.0)
    space = get_domain(name).make(REACH_TASKS[0]).action_space
    random = [episode(name, task, 0, RandomPolicy(space))[0] for task in REACH_TASKS]
    assert np.mean([r for r, *_ in results]) > np.mean(random) + 10.0


@pytest.mark.parametrize("name", ["reach2", "reach3", "reach2-noisy"])
def test_push_expert_brings_the_block_home(name):
    for seed in (0, 1):
        total, steps, info = episode(name, "push", seed)
        assert info["is_success"] and steps < 300 and total > 10.0


@pytest.mark.parametrize("name", ["reach2", "reach2-tp2", "reach3"])
def test_write_expert_reaches_every_vertex_quickly(name):
    total, steps, info = episode(name, "write", 0)
    assert info["waypoints_reached"] == 7 and info["is_success"] and steps < 100
    assert total == 7 * 100 - (steps - 7)  # +100 per vertex, -1 per other step


@pytest.mark.parametrize("name, task", [("snake3", "forward"), ("snake4", "forward"), ("snake3", "backward")])
def test_snake_cpg_swims(name, task):
    total, steps, info = episode(name, task, 0)
    assert steps == 1000 and info["forward_distance"] > 10.0 and total > 250.0
    space = get_domain(name).make(task).action_space
    _, _, random_info = episode(name, task, 0, RandomPolicy(space))
    assert abs(random_info["forward_distance"]) < 1.0


def test_third_person_expert_acts_like_the_first_person_one():
    """The tp experts undo their view exactly: on the same states they choose the same actions."""
    self_domain, expert_domain = get_domain("reach2"), get_domain("reach2-tp1")
    env_x, env_y = self_domain.make("corner-0.20-ne"), expert_domain.make("corner-0.20-ne")
    pi_x, pi_y = self_domain.expert("corner-0.20-ne"), expert_domain.expert("corner-0.20-ne")
    obs_x, _ = env_x.reset(seed=4)
    obs_y, _ = env_y.reset(seed=4)
    for _ in range(30):
        a_x, a_y = pi_x.act(obs_x), pi_y.act(obs_y)
        np.testing.assert_allclose(a_x, a_y, atol=1e-6)
        obs_x, *_ = env_x.step(a_x)
        obs_y, *_ = env_y.step(a_x)


@pytest.mark.parametrize("n_links", [2, 3])
def test_kinematics_helpers_match_finite_differences(n_links):
    arm = ARMS[n_links]
    rng = np.random.default_rng(0)
    for _ in range(10):
        relative = rng.uniform(-1.5, 1.5, size=n_links)

        def tip(q):
            absolute = np.cumsum(q)
            return np.sum(np.array(arm.segments)[:, None] * np.stack([np.cos(absolute), np.sin(absolute)], 1), 0)

        absolute = np.cumsum(relative)
        steps = np.array(arm.segments)[:, None] * np.stack([np.cos(absolute), np.sin(absolute)], 1)
        recovered, recovered_absolute = joint_angles(np.cumsum(steps, axis=0))
        np.testing.assert_allclose(recovered, relative, atol=1e-12)
        numeric = np.stack([(tip(relative + e) - tip(relative - e)) / 2e-6 for e in np.eye(n_links) * 1e-6], 1)
        np.testing.assert_allclose(jacobian(arm, recovered_absolute), numeric, atol=1e-6)
