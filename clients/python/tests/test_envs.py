"""The PettingZoo and Gymnasium environments pass their libraries' own checks."""

import warnings

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import soccer_client
from soccer_client import SoccerGymEnv, SoccerParallelEnv


def test_pettingzoo_parallel_api(server):
    env = SoccerParallelEnv(server, half_frames=400, window_decisions=40)
    parallel_api_test(env, num_cycles=100)
    obs, infos = env.reset(seed=3)
    assert set(obs) == {"GK", "D1", "D2", "F1", "F2"}
    assert env.state().shape == (76,)
    assert infos["GK"]["action_mask"].shape == (20,)
    env.close()


def test_action_masks_follow_frozen_robots(server):
    # at kickoff only the kicking team's robots may move: the other team's masks allow stop only
    env = SoccerParallelEnv(server, team="away", opponent="idle")
    _, infos = env.reset(seed=1)
    frozen = [a for a in env.agents if infos[a]["action_mask"].sum() == 1]
    for a in frozen:
        assert infos[a]["action_mask"][19] == 1
    free = [a for a in env.agents if infos[a]["action_mask"].sum() == 20]
    assert len(frozen) + len(free) == 5
    env.close()


def test_gymnasium_env_checker_and_registered_id(server):
    env = gymnasium.make(soccer_client.ENV_ID, server=server, half_frames=400)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    ours = [str(w.message) for w in caught if "gymnasium" in str(w.filename)]
    assert not ours, ours
    env.close()


def test_gymma_shape(server):
    env = SoccerGymEnv(server, half_frames=400, window_decisions=10)
    assert env.n_agents == 5 and env.state_size == 76
    assert len(env.observation_space) == 5 and env.action_space[0].n == 20
    obs, info = env.reset(seed=7)
    assert len(obs) == 5 and obs[0].shape == (46,) and obs[0].dtype == np.float32
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step([0, 0, 0, 0, 0])
        assert isinstance(reward, float)
        assert all(isinstance(v, (int, float, bool)) for v in info.values()), info
        steps += 1
        done = terminated or truncated
    assert steps <= 10
    if truncated:
        assert info["episode_limit"] is True
    assert env.get_state().shape == (76,)
    assert len(env.get_avail_actions()) == 5
    # the same seed gives the same episode start
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    env.close()
