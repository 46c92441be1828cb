"""A Gymnasium multi-agent env in the shape EPyMARL's `gymma` wrapper expects."""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from soccer_client.session import TeamSession


class SoccerGymEnv(gym.Env):
    """Five robots of one team as a Tuple of observations and a Tuple of discrete actions.

    `step(list of 5 ids) -> (obs tuple, team total reward, terminated, truncated, info)`;
    an episode is one training window, `info["episode_limit"]` is set when it was cut by its
    decision limit or half time. Every info value is a number, as EPyMARL logs them.

    The state: EPyMARL's `gymma` wrapper builds it itself by concatenating the five
    observations and reads its size from `state_size`, so by default `state_size` is
    5 × 46 = 230 and `get_state()` is that concatenation. `global_state=True` makes them the
    server's 76-value global state instead (for code that calls `get_state()` itself);
    `get_global_state()` gives it either way. Action masks: `get_avail_actions()`.

    `server=None` takes `$SOCCER_SERVER`, a server on 127.0.0.1:50051, or starts a local one.
    """

    metadata = {"render_modes": []}

    def __init__(self, server: Optional[str] = None, global_state: bool = False, **session):
        self.session = TeamSession(server, **session)
        s = self.session
        self.n_agents = s.n_agents
        self.global_state = global_state
        self.state_size = s.state_dim if global_state else s.n_agents * s.obs_dim
        obs = spaces.Box(s.obs_low, s.obs_high, dtype=np.float32)
        self.observation_space = spaces.Tuple([obs] * s.n_agents)
        self.action_space = spaces.Tuple([spaces.Discrete(s.n_actions)] * s.n_agents)
        self._last = None

    def _info(self, w, truncated: bool = False) -> dict:
        info = {
            "team_reward": float(w.team_reward),
            "score_mine": int(w.score_mine),
            "score_theirs": int(w.score_theirs),
            "game_over": int(w.game_over),
        }
        for i, slot in enumerate(self.session.slots):
            info[f"reward_{slot}"] = float(w.robot_reward[i]) if w.robot_reward else 0.0
        if truncated:
            info["episode_limit"] = True
        return info

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict] = None
    ) -> Tuple[Tuple[np.ndarray, ...], dict]:
        super().reset(seed=seed)
        if seed is not None:
            w = self.session.start(seed)
        else:
            w = self.session.next_window(int(self.np_random.integers(2**63)))
        self._last = w
        return tuple(self.session.obs(w)), self._info(w)

    def step(
        self, actions: Sequence[int]
    ) -> Tuple[Tuple[np.ndarray, ...], float, bool, bool, dict]:
        ids = [int(a) for a in actions]
        if len(ids) != self.n_agents:
            raise ValueError(f"{len(ids)} actions for {self.n_agents} agents")
        w = self.session.step(ids)
        self._last = w
        truncated = bool(w.truncated)
        return (
            tuple(self.session.obs(w)),
            float(w.total_reward),
            bool(w.terminated),
            truncated,
            self._info(w, truncated),
        )

    def get_state(self) -> np.ndarray:
        if self.global_state:
            return self.session.state(self._last)
        return np.concatenate(self.session.obs(self._last)).astype(np.float32)

    def get_global_state(self) -> np.ndarray:
        return self.session.state(self._last)

    def get_avail_actions(self) -> List[List[Any]]:
        return [m.tolist() for m in self.session.action_masks(self._last)]

    def close(self) -> None:
        self.session.close()
