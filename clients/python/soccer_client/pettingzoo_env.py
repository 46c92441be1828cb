"""A PettingZoo ParallelEnv: one agent per robot of the team this client drives."""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from soccer_client.session import TeamSession


class SoccerParallelEnv(ParallelEnv):
    """Robots GK, D1, D2, F1, F2 of one team against a built-in opponent on a soccer.v1 server.

    An episode is one training window. Rewards are each robot's role reward; `infos[agent]`
    holds `action_mask` (only "stop" while the rules freeze the robot), the team and total
    rewards and the score. `state()` is the global state in this team's view. `server=None`
    takes `$SOCCER_SERVER`, a server on 127.0.0.1:50051, or starts a local one.
    """

    metadata = {"name": "soccer_v1", "render_modes": [], "is_parallelizable": True}

    def __init__(self, server: Optional[str] = None, **session):
        self.session = TeamSession(server, **session)
        s = self.session
        self.possible_agents = list(s.slots)
        self.agents: list = []
        self._obs_space = spaces.Box(s.obs_low, s.obs_high, dtype=np.float32)
        self._act_space = spaces.Discrete(s.n_actions)
        self.state_space = spaces.Box(s.state_low, s.state_high, dtype=np.float32)
        self.render_mode = None
        self._rng = np.random.default_rng()
        self._last = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space

    def _views(self, w):
        s = self.session
        obs = dict(zip(self.possible_agents, s.obs(w)))
        masks = s.action_masks(w)
        infos = {
            a: {
                "action_mask": masks[i],
                "team_reward": float(w.team_reward),
                "total_reward": float(w.total_reward),
                "score_mine": int(w.score_mine),
                "score_theirs": int(w.score_theirs),
            }
            for i, a in enumerate(self.possible_agents)
        }
        return obs, infos

    def reset(
        self, seed: Optional[int] = None, options: Optional[dict] = None
    ) -> Tuple[Dict[str, np.ndarray], Dict[str, dict]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            w = self.session.start(seed)
        else:
            w = self.session.next_window(int(self._rng.integers(2**63)))
        self._last = w
        self.agents = list(self.possible_agents)
        return self._views(w)

    def step(self, actions: Dict[str, int]) -> Tuple[Dict[str, Any], ...]:
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        s = self.session
        ids = [int(actions.get(a, s.stop_action)) for a in self.possible_agents]
        w = s.step(ids)
        self._last = w
        obs, infos = self._views(w)
        rewards = {a: float(w.robot_reward[i]) for i, a in enumerate(self.possible_agents)}
        terms = {a: bool(w.terminated) for a in self.possible_agents}
        truncs = {a: bool(w.truncated) for a in self.possible_agents}
        if w.terminated or w.truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        if self._last is None:
            raise RuntimeError("call reset() first")
        return self.session.state(self._last)

    def render(self) -> None:
        return None

    def close(self) -> None:
        self.session.close()
