"""The PettingZoo and Gymnasium environments pass their libraries' own checks, and keep the
contracts EPyMARL's gymma wrapper relies on."""

import os
import subprocess
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import soccer_client
from soccer_client import SoccerGymEnv, SoccerParallelEnv, local_server

EPYMARL_KEY = "soccer_client:soccer_client/Soccer-v1"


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
    assert env.n_agents == 5 and env.state_size == 5 * 46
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
    assert env.get_state().shape == (230,) and env.get_global_state().shape == (76,)
    assert len(env.get_avail_actions()) == 5
    # the same seed gives the same episode start
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    env.close()


def test_state_size_is_the_state_epymarls_gymma_builds(server):
    # gymma takes the state size from env.unwrapped.state_size but builds the state itself by
    # concatenating the (padded) observations of every agent
    from gymnasium.spaces import flatdim
    from gymnasium.wrappers import TimeLimit

    env = TimeLimit(gymnasium.make(EPYMARL_KEY, server=server, half_frames=400), 100)
    obs, _ = env.reset(seed=2)
    longest = max(env.observation_space, key=lambda x: x.shape)
    state = np.concatenate(obs, axis=0)
    u = env.unwrapped
    assert u.state_size == u.n_agents * flatdim(longest) == state.size == 230
    assert np.array_equal(u.get_state(), state.astype(np.float32))
    assert u.get_global_state().shape == (76,)
    env.close()
    g = SoccerGymEnv(server, global_state=True, half_frames=400)
    g.reset(seed=2)
    assert g.state_size == 76 and g.get_state().shape == (76,)
    g.close()


def test_the_module_form_id_and_SOCCER_SERVER_work_in_a_fresh_interpreter(server, python):
    # what EPyMARL does: gym.make(env_args.key) in a process that never imported the package,
    # the server named where sacred does not look
    code = (
        "import gymnasium as gym\n"
        f"e = gym.make({EPYMARL_KEY!r})\n"
        "o, _ = e.reset(seed=1)\n"
        "print(len(o), e.unwrapped.session.server)\n"
        "e.close()\n"
    )
    env = {**os.environ, "SOCCER_SERVER": server}
    out = subprocess.run([python, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["5", server]


def test_an_env_starts_a_server_of_its_own_when_none_answers(monkeypatch, env_server_bin):
    if local_server.answers(local_server.DEFAULT_SERVER):
        pytest.skip("a server answers on 127.0.0.1:50051")
    monkeypatch.delenv("SOCCER_SERVER", raising=False)
    monkeypatch.setenv("SOCCER_ENV_SERVER", str(env_server_bin))
    env = SoccerParallelEnv(half_frames=400)
    local = env.session.local
    assert local is not None and local.proc.poll() is None
    env.reset(seed=1)
    env.step({a: 0 for a in env.agents})
    env.close()
    assert local.proc.poll() is not None, "close() stops the server it started"


def test_no_server_and_no_binary_says_how_to_get_one(monkeypatch, tmp_path):
    if local_server.answers(local_server.DEFAULT_SERVER):
        pytest.skip("a server answers on 127.0.0.1:50051")
    for var in ("SOCCER_SERVER", "SOCCER_ENV_SERVER"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("SOCCER_BIN_DIR", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(local_server, "_candidates", lambda: [tmp_path / "env_server"])
    with pytest.raises(RuntimeError, match="cargo build --release -p env_server"):
        SoccerGymEnv()


def test_supersuit_turns_the_pettingzoo_env_into_a_vector_env(server):
    # the light check of a third-party library in the main suite; TorchRL trains on the env in
    # tests/test_torchrl.py (bash scripts/test_marl_libs.sh)
    import supersuit as ss

    env = SoccerParallelEnv(server, half_frames=400, window_decisions=20)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    obs, _ = vec.reset(seed=1)
    assert obs.shape == (5, 46)
    for _ in range(30):
        obs, rew, term, trunc, _ = vec.step(np.zeros(5, dtype=np.int64))
        assert obs.shape == (5, 46) and rew.shape == (5,) and np.isfinite(rew).all()
    vec.close()
