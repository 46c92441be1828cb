"""The Python opponent plays full matches through `eval match --away remote:ADDR`, and trains
against the trainer through `trainer train --opponent remote`."""

import json
import subprocess

from conftest import binary


def run(name, *args):
    """Runs one of the repository's binaries; fails the test with its stderr if it fails."""
    r = subprocess.run(
        [str(binary(name)), *map(str, args)], capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr
    return r


def join_cmd(python, *extra):
    return " ".join(
        [
            f"{python} -m soccer_client.opponent --server {{addr}} --match {{match}}",
            "--team {team} --token {token}",
            *extra,
        ]
    )


def match(server, home, python, tmp_path, games=1, minutes=0.5):
    out = tmp_path / "results"
    r = run(
        "eval", "match", "--home", home, "--away", f"remote:{server}", "--games", games,
        "--minutes", minutes, "--seed", 2, "--out", out, "--join-cmd", join_cmd(python),
    )
    assert "away seat: --server" in r.stderr
    assert "opponent (away):" in r.stdout, r.stdout
    return json.loads((out / "match.json").read_text())


def test_python_opponent_against_the_rust_scripted_team(server, python, tmp_path):
    m = match(server, "scripted", python, tmp_path, games=2)
    assert m["away"] == f"remote:{server}"
    assert len(m["results"]) == 2
    assert m["summary"]["games"] == 2


def test_python_opponent_against_a_trainer_checkpoint(server, python, tmp_path):
    ckpt = tmp_path / "run"
    run("trainer", "train", "--windows", 16, "--final-games", 0, "--out", ckpt)
    m = match(server, str(ckpt), python, tmp_path)
    assert m["home"] == str(ckpt) and len(m["results"]) == 1


def test_python_opponent_as_the_trainers_opponent(server, python, tmp_path):
    out = tmp_path / "run"
    t = run(
        "trainer", "train", "--windows", 16, "--final-games", 0, "--out", out, "--server", server,
        "--opponent", "remote", "--join-cmd", join_cmd(python, "--until-closed"),
    )
    assert "away seat: --server" in t.stderr
    # the opponent played until the trainer closed the match, and said so
    assert "opponent (away):" in t.stdout, t.stdout
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert lines and '"episode":16' in lines[-1]
