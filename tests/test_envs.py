"""API, layout, determinism and rendering checks for every registered domain (whatever module registered it)."""

import os
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from gama.domains import domains, get_domain, pairs  # noqa: E402

DOMAINS = sorted(domains())
STEPS = 25  # enough to leave the initial state, few enough to keep the suite fast
STANDARD_WRAPPERS = (gym.wrappers.TimeLimit, gym.wrappers.OrderEnforcing, gym.wrappers.PassiveEnvChecker)


def _first_task(name: str) -> str:
    return next(iter(get_domain(name).alignment_tasks))


def _rollout(env: gym.Env, seed: int, steps: int = STEPS) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards under actions drawn from the action space seeded with ``seed``."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


def test_classic_domains_and_pairs_are_registered():
    assert {"pen", "pen-perm", "cart", "cart50"} <= set(DOMAINS)
    assert {"pen-pen", "pen-cart", "pen-cart50"} <= set(pairs())


@pytest.mark.parametrize("name", DOMAINS)
def test_layout_matches_the_spaces(name):
    domain = get_domain(name)
    env = domain.make(_first_task(name))
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    assert env.spec.max_episode_steps, "every domain needs a time limit"
    assert len(domain.observation_labels) == n_obs and len(domain.action_labels) == n_act
    dims = domain.agent_dims + domain.goal_dims
    assert len(set(dims)) == len(dims) and set(dims) <= set(range(n_obs)), "agent and goal dims must be disjoint"
    assert domain.agent_dims, "the state map needs agent dims"
    assert domain.expert is not None and domain.tasks


@pytest.mark.parametrize("name", DOMAINS)
def test_passes_gymnasium_check_env(name):
    env = get_domain(name).make(_first_task(name))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env warns about style (unbounded boxes, unnormalised actions)
        check_env(env.unwrapped)
        inner = env
        while isinstance(inner, STANDARD_WRAPPERS):
            inner = inner.env
        if inner is not env.unwrapped:  # a wrapper-defined domain: check what the wrappers make of it too
            check_env(inner, skip_render_check=True)


@pytest.mark.parametrize("name", DOMAINS)
def test_every_task_builds_and_steps(name):
    domain = get_domain(name)
    for task in domain.tasks:
        env = domain.make(task)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs), task
        obs, reward, *_ = env.step(env.action_space.sample())
        assert np.isfinite(obs).all() and np.isfinite(reward), task
    with pytest.raises(KeyError, match="no task"):
        domain.make("no-such-task")


@pytest.mark.parametrize("name", DOMAINS)
def test_deterministic_under_a_seed(name):
    domain = get_domain(name)
    task = _first_task(name)
    obs_a, rew_a = _rollout(domain.make(task), seed=7)
    obs_b, rew_b = _rollout(domain.make(task), seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = _rollout(domain.make(task), seed=8)
    assert not np.array_equal(obs_a[0], obs_c[0]), "a different seed should give a different initial state"


@pytest.mark.parametrize("name", DOMAINS)
def test_renders_rgb_array_headless(name):
    env = get_domain(name).make(_first_task(name), render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    env.close()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.min() < frame.max(), "the frame should show something"


@pytest.mark.parametrize("name", DOMAINS)
def test_expert_acts_inside_the_action_space(name):
    domain = get_domain(name)
    task = _first_task(name)
    env, expert = domain.make(task), domain.expert(task)
    obs, _ = env.reset(seed=0)
    expert.reset(seed=0)
    for _ in range(STEPS):
        action = expert.act(obs)
        assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))
        obs, *_ = env.step(action)


def test_gama_envs_lists_every_domain_and_pair(capsys):
    import json

    from gama.cli import main

    assert main(["envs", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [d["name"] for d in listed["domains"]] == DOMAINS
    for entry in listed["domains"]:
        domain = get_domain(entry["name"])
        assert [row["label"] for row in entry["observation"]] == list(domain.observation_labels)
        assert [row["index"] for row in entry["observation"] if row["role"] == "agent"] == sorted(domain.agent_dims)
        assert set(entry["alignment_tasks"]) == set(domain.alignment_tasks)
    assert {p["name"] for p in listed["pairs"]} == {p.name for p in pairs().values()}
    assert main(["envs", "--domains", "pen", "cart"]) == 0
    text = capsys.readouterr().out
    assert "pair pen-cart" in text and "pen-perm" not in text
    assert main(["envs", "--domains", "no-such-domain"]) == 2
    assert "gama envs: error: unknown domain(s) no-such-domain; known domains:" in capsys.readouterr().err
