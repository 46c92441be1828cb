"""A scripted Python team that joins a match as an opponent.

    python -m soccer_client.opponent --server ADDR --match ID --team away --token T [--kind reference]

It plays every world of the match until all its games are over (with --until-closed: until
the match is closed, as a trainer's opponent). `--kind scripted` (the default): forwards chase
the ball and kick toward the goal, defenders and the goalkeeper hold their role's position
until the ball comes near; it reads the observation layout by name from GetSpec, so it needs
nothing but the server. It is not the server's built-in scripted team, which drives with raw
wheel commands from the world's state (docs/evaluation.md, the reference team, measures the
two against each other). `--kind reference`: the reference team (soccer_client.reference), the
twin of the server's built-in reference team, action for action. Exits 0 after the last game,
1 with the server's words when a call is refused.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING, List, Optional, Sequence

import grpc

from soccer_client.client import SoccerClient, SoccerError
from soccer_client.reference import ReferenceTeam

if TYPE_CHECKING:
    from soccer_client.v1 import soccer_pb2 as pb

DIAGONAL_M = 9.080886  # the field's diagonal: distances in the observation are over it


class ScriptedTeam:
    def __init__(self, spec: "pb.Spec"):
        self.idx = {f.name: f.index for f in spec.observation}
        self.n = spec.robots_per_team
        self.obs_dim = spec.obs_dim
        self.roles = list(spec.slot_roles)
        self.stop = next(a.id for a in spec.actions if a.name == "stop")
        self.moves = [a for a in spec.actions if a.kick_speed == 0 and a.id != self.stop]
        self.kicks = [a for a in spec.actions if a.kick_speed > 0]

    def _nearest(self, choices, left: float, right: float) -> int:
        return min(choices, key=lambda a: (a.left - left) ** 2 + (a.right - right) ** 2).id

    def _drive(self, bearing: float, speed: float = 1.0):
        fwd = speed * max(0.0, math.cos(bearing))
        turn = max(-1.0, min(1.0, bearing / (math.pi / 2)))
        return fwd - 0.6 * turn, fwd + 0.6 * turn

    def robot(self, o: Sequence[float], slot: int) -> int:
        g = lambda name: o[self.idx[name]]  # noqa: E731
        if g("self.active") < 0.5:
            return self.stop
        ball_d = g("ball.distance") * DIAGONAL_M
        ball_b = g("ball.bearing") * math.pi
        goal_b = g("goal.bearing") * math.pi
        role = self.roles[slot]
        if role != "forward" and ball_d > 1.2:
            target_d = g("target.distance") * DIAGONAL_M
            if target_d < 0.1:
                left, right = self._drive(ball_b, speed=0.0)
                if abs(ball_b) < 0.3:
                    return self.stop
            else:
                left, right = self._drive(g("target.bearing") * math.pi)
            return self._nearest(self.moves, left, right)
        if ball_d < 0.3 and abs(ball_b) < 0.35 and abs(goal_b) < 0.7 and self.kicks:
            return self._nearest(self.kicks, 1.0, 1.0)
        left, right = self._drive(ball_b)
        return self._nearest(self.moves, left, right)

    def team(self, world: "pb.WorldStep") -> List[int]:
        o = world.obs
        return [self.robot(o[s * self.obs_dim:(s + 1) * self.obs_dim], s) for s in range(self.n)]


def play(
    server: str,
    match_id: str,
    token: str,
    auth_token: Optional[str] = None,
    until_closed: bool = False,
    kind: str = "scripted",
) -> tuple:
    """Plays until every game of the match is over (or, `until_closed`, until the match is
    closed: a trainer starts new games); returns (decisions, [(mine, theirs)])."""
    with SoccerClient(server, auth_token=auth_token) as c:
        spec = c.spec()
        team = ReferenceTeam(spec) if kind == "reference" else ScriptedTeam(spec)
        view = c.observe(match_id, token)
        decisions = 0
        try:
            while until_closed or not all(w.game_over for w in view.worlds):
                view = c.step(match_id, token, [team.team(w) for w in view.worlds])
                decisions += 1
        except SoccerError as e:
            if not (until_closed and e.code == grpc.StatusCode.NOT_FOUND):
                raise
        return decisions, [(w.score_mine, w.score_theirs) for w in view.worlds]


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m soccer_client.opponent", description=__doc__.splitlines()[0])
    p.add_argument("--server", required=True, help="host:port of the soccer.v1 server")
    p.add_argument("--match", required=True, help="the match id")
    p.add_argument("--team", required=True, choices=["home", "away"], help="the team the token drives")
    p.add_argument("--token", required=True, help="the team's join token")
    p.add_argument("--auth-token", default=None, help="the server's bearer token, if it needs one")
    p.add_argument(
        "--until-closed",
        action="store_true",
        help="keep playing new games until the match is closed (an opponent for training)",
    )
    p.add_argument(
        "--kind",
        default="scripted",
        choices=["scripted", "reference"],
        help="which team plays: this module's scripted team or the reference team",
    )
    a = p.parse_args(argv)
    try:
        decisions, scores = play(a.server, a.match, a.token, a.auth_token, a.until_closed, a.kind)
    except SoccerError as e:
        print(f"opponent ({a.team}): {e}", file=sys.stderr)
        return 1
    print(f"opponent ({a.team}): {decisions} decisions, scores (mine, theirs): {scores}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
