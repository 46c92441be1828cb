"""One team of one match on a server, seen as training windows: what both environments share."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from soccer_client.client import SoccerClient
from soccer_client.local_server import resolve
from soccer_client.v1 import soccer_pb2 as pb


class TeamSession:
    """Drives `team` ("home" or "away") of a one-world match against a built-in `opponent`.

    An episode is one training window (the server's `window_decisions` decisions, cut short
    by a goal or half time); the game goes on across windows and a new game starts when it is
    over. A seeded reset starts a new match, so that the same seed gives the same episode.
    `server=None` takes `$SOCCER_SERVER`, a server on 127.0.0.1:50051, or starts a local one
    (`soccer_client.local_server`), stopped by `close()`.
    """

    def __init__(
        self,
        server: Optional[str] = None,
        *,
        team: str = "home",
        opponent: str = "scripted",
        frame_skip: int = 0,
        half_frames: int = 0,
        window_decisions: int = 0,
        auth_token: Optional[str] = None,
        robot_model: str = "",
    ):
        if team not in ("home", "away"):
            raise ValueError(f"team={team!r}: 'home' or 'away'")
        if opponent not in ("scripted", "random", "idle"):
            raise ValueError(f"opponent={opponent!r}: 'scripted', 'random' or 'idle'")
        self.server, self.local = resolve(server)
        self.client = SoccerClient(self.server, auth_token=auth_token)
        self.spec = self.client.spec()
        self.team = team
        self.opponent = opponent
        self.match_opts = dict(
            frame_skip=frame_skip,
            half_frames=half_frames,
            window_decisions=window_decisions,
            robot_model=robot_model,
        )
        self.n_agents = self.spec.robots_per_team
        self.slots = list(self.spec.slot_names)
        self.obs_dim = self.spec.obs_dim
        self.state_dim = self.spec.state_dim
        self.n_actions = len(self.spec.actions)
        self.stop_action = next(a.id for a in self.spec.actions if a.name == "stop")
        # the layout's ranges are where values normally lie: the spaces allow each range's width
        # again on both sides, and observations are clipped into them (values that far out
        # do not occur in play)
        def bounds(fields):
            lo = np.array([f.low for f in fields], dtype=np.float32)
            hi = np.array([f.high for f in fields], dtype=np.float32)
            w = np.maximum(hi - lo, 1.0)
            return lo - w, hi + w

        self.obs_low, self.obs_high = bounds(self.spec.observation)
        self.state_low, self.state_high = bounds(self.spec.state)
        self.match_id: Optional[str] = None
        self.token = ""
        self.owner = ""
        self.last: Optional[pb.WorldStep] = None

    # --- matches --------------------------------------------------------------------------

    def _close_match(self) -> None:
        if self.match_id is not None:
            try:
                self.client.close_match(self.match_id, self.owner)
            except Exception:  # noqa: BLE001 - the match may have idled out on the server
                pass
            self.match_id = None

    def start(self, seed: int) -> pb.WorldStep:
        """A new match seeded by `seed`; its first window."""
        self._close_match()
        drivers = {"home": "client", "away": "client"}
        drivers["away" if self.team == "home" else "home"] = self.opponent
        m = self.client.create_match(seed=seed, worlds=1, **drivers, **self.match_opts)
        self.match_id = m.match_id
        self.token = m.home_token if self.team == "home" else m.away_token
        self.owner = m.owner_token
        self.last = self._reset()
        return self.last

    def _reset(self) -> pb.WorldStep:
        """A new game (the owner's Reset); this team's first view of it."""
        first = self.client.reset(self.match_id, self.owner).worlds[0]
        if self.team == "home":
            return first
        return self.client.observe(self.match_id, self.token).worlds[0]

    def next_window(self, seed: int) -> pb.WorldStep:
        """The next window of the current game, or of a new game once it is over."""
        if self.match_id is None:
            return self.start(seed)
        if self.last is not None and self.last.game_over:
            self.last = self._reset()
        else:
            self.last = self.client.observe(self.match_id, self.token).worlds[0]
        return self.last

    def step(self, actions: Sequence[int]) -> pb.WorldStep:
        if self.match_id is None:
            raise RuntimeError("call reset() before step()")
        self.last = self.client.step(self.match_id, self.token, [list(actions)]).worlds[0]
        return self.last

    def close(self) -> None:
        self._close_match()
        self.client.close()
        if self.local is not None:
            self.local.stop()
            self.local = None

    # --- views of a world step --------------------------------------------------------------

    def obs(self, w: pb.WorldStep) -> list:
        o = np.asarray(w.obs, dtype=np.float32).reshape(self.n_agents, self.obs_dim)
        o = np.clip(o, self.obs_low, self.obs_high)
        return [o[i].copy() for i in range(self.n_agents)]

    def state(self, w: pb.WorldStep) -> np.ndarray:
        return np.clip(np.asarray(w.state, dtype=np.float32), self.state_low, self.state_high)

    def action_masks(self, w: pb.WorldStep) -> list:
        """1 for each allowed action: every action, or only "stop" for a frozen robot."""
        masks = []
        for slot in range(self.n_agents):
            m = np.ones(self.n_actions, dtype=np.int8)
            if slot < len(w.active) and not w.active[slot]:
                m[:] = 0
                m[self.stop_action] = 1
            masks.append(m)
        return masks
