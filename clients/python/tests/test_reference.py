"""The Python reference team is the server's built-in one, action for action: on the Rust
team's table of cases, and in a match where it drives one team through the server."""

import json
import struct
import subprocess
from pathlib import Path

from conftest import REPO, binary

from soccer_client.reference import reference_action

CASES = REPO / "world" / "tests" / "world" / "reference_cases.json"


def f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


def test_plays_the_rust_teams_table_of_cases():
    cases = json.loads(CASES.read_text())["cases"]
    assert len(cases) > 400
    wrong = []
    for k, c in enumerate(cases):
        obs = [f32(x) for x in c["obs"]]
        got = reference_action(obs, c["slot"])
        if got != c["action"]:
            wrong.append((k, c["slot"], got, c["action"]))
    assert not wrong, f"{len(wrong)} of {len(cases)} cases differ (case, slot, python, rust): {wrong[:10]}"


def test_a_held_robot_stops():
    obs = [f32(x) for x in json.loads(CASES.read_text())["cases"][0]["obs"]]
    obs[9] = 0.0  # self.active
    assert reference_action(obs, 3) == 19
    assert reference_action(obs[:10], 3) == 19


def match(home: str, away: str, out: Path, python: str = "", server: str = "") -> dict:
    args = [
        str(binary("eval")), "match", "--home", home, "--away", away, "--games", "2",
        "--minutes", "1", "--seed", "5", "--out", str(out),
    ]
    if server:
        args += [
            "--join-cmd",
            f"{python} -m soccer_client.opponent --kind reference --server {{addr}} "
            "--match {match} --team {team} --token {token}",
        ]
    r = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "match.json").read_text())


def test_the_python_team_through_the_server_plays_the_built_in_teams_games(server, python, tmp_path):
    # the server's built-in reference team against the Python one on the server, and the same
    # games with the built-in team on both sides in process: the same goals, game by game
    remote = match("reference", f"remote:{server}", tmp_path / "remote", python, server)
    local = match("reference", "reference", tmp_path / "local")
    assert remote["results"] == local["results"]
    assert sum(a + b for a, b in local["results"]) > 0, "no goal: the check would say little"
