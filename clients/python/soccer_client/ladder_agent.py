"""A live agent on the ladder: waits for a seat, plays the match, waits for the next.

    python -m soccer_client.ladder_agent --ladder http://127.0.0.1:8080 --token T \
        [--protocol soccer|dm_env_rpc] [--matches N]

Register first (``POST /api/entrants`` with ``{"name": ..., "kind": "live"}``; the answer holds
the token). The agent long-polls ``GET /api/live/seat``; a seat names the env server, the
match, the team and its join token. Over soccer.v1 it plays the scripted Python team of
``soccer_client.opponent``; over dm_env_rpc it joins the match's world with the token and plays
uniformly random actions (a minimal dm_env_rpc client). Exits 0 after ``--matches`` matches
(forever without it), 1 when the ladder refuses the token.
"""

from __future__ import annotations

import argparse
import json
import sys
import urllib.error
import urllib.request
from typing import Optional, Sequence


def next_seat(ladder: str, token: str, wait_s: int = 25) -> Optional[dict]:
    """One long poll: the seat, or None when none came within `wait_s`."""
    req = urllib.request.Request(
        f"{ladder.rstrip('/')}/api/live/seat?wait={wait_s}",
        headers={"Authorization": f"Bearer {token}"},
    )
    with urllib.request.urlopen(req, timeout=wait_s + 30) as r:
        if r.status == 204:
            return None
        return json.loads(r.read())


def play_dm_env_rpc(seat: dict, seed: int = 0) -> int:
    """Joins the seat's world over dm_env_rpc and plays random actions to the game's end;
    returns the decisions played."""
    import grpc
    import numpy as np
    from dm_env_rpc.v1 import connection as dm_connection
    from dm_env_rpc.v1 import dm_env_adaptor

    channel = grpc.insecure_channel(seat["server"])
    try:
        grpc.channel_ready_future(channel).result(timeout=10)
        conn = dm_connection.Connection(channel)
        env = dm_env_adaptor.join_world(conn, seat["match_id"], {"token": seat["token"]})
        rng = np.random.default_rng(seed)
        step, decisions = env.step({}), 0
        while not (step.last() and step.discount == 0.0):
            step = env.step({"action": rng.integers(0, 20, size=5, dtype=np.int32)})
            decisions += 1
        env.close()
        return decisions
    finally:
        channel.close()


def play_seat(seat: dict, protocol: str) -> None:
    if protocol == "dm_env_rpc":
        play_dm_env_rpc(seat, seed=int(seat.get("ladder_match", 0)))
    else:
        from soccer_client.opponent import play

        play(seat["server"], seat["match_id"], seat["token"])


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m soccer_client.ladder_agent", description=__doc__.splitlines()[0])
    p.add_argument("--ladder", required=True, help="the ladder's URL, e.g. http://127.0.0.1:8080")
    p.add_argument("--token", required=True, help="the entrant's token from its registration")
    p.add_argument("--protocol", choices=["soccer", "dm_env_rpc"], default="soccer")
    p.add_argument("--matches", type=int, default=None, help="stop after this many matches")
    a = p.parse_args(argv)
    played = 0
    while a.matches is None or played < a.matches:
        try:
            seat = next_seat(a.ladder, a.token)
        except urllib.error.HTTPError as e:
            print(f"the ladder refused: {e.code} {e.read().decode(errors='replace')}", file=sys.stderr)
            return 1
        if seat is None:
            continue
        print(f"seated: ladder match {seat['ladder_match']} as {seat['team']} on {seat['server']}", flush=True)
        try:
            play_seat(seat, a.protocol)
        except Exception as e:  # a failed match is the ladder's to judge; wait for the next
            print(f"match {seat['ladder_match']}: {e}", file=sys.stderr, flush=True)
        played += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
