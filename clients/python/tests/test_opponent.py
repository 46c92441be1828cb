"""The Python opponent plays full matches through `eval match --away remote:ADDR`."""

import json
import subprocess

from conftest import binary


def match(server, home, python, tmp_path, games=1, minutes=0.5):
    out = tmp_path / "results"
    join = (
        f"{python} -m soccer_client.opponent --server {{addr}} --match {{match}} "
        "--team {team} --token {token}"
    )
    r = subprocess.run(
        [
            str(binary("eval")), "match", "--home", home, "--away", f"remote:{server}",
            "--games", str(games), "--minutes", str(minutes), "--seed", "2",
            "--out", str(out), "--join-cmd", join,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "away seat: --server" in r.stderr
    assert "opponent (away):" in r.stdout, r.stdout
    return json.loads((out / "match.json").read_text())


def test_python_opponent_against_the_rust_scripted_team(server, python, tmp_path):
    m = match(server, "scripted", python, tmp_path, games=2)
    assert m["away"] == f"remote:{server}"
    assert len(m["results"]) == 2
    assert m["summary"]["games"] == 2


def test_python_opponent_against_a_trainer_checkpoint(server, python, tmp_path):
    run = tmp_path / "run"
    t = subprocess.run(
        [str(binary("trainer")), "train", "--episodes", "16", "--out", str(run)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert t.returncode == 0, t.stderr
    m = match(server, str(run), python, tmp_path)
    assert m["home"] == str(run) and len(m["results"]) == 1


def test_python_opponent_as_the_trainers_opponent(server, python, tmp_path):
    run = tmp_path / "run"
    join = (
        f"{python} -m soccer_client.opponent --server {{addr}} --match {{match}} "
        "--team {team} --token {token} --until-closed"
    )
    t = subprocess.run(
        [
            str(binary("trainer")), "train", "--episodes", "16", "--out", str(run),
            "--server", server, "--opponent", "remote", "--join-cmd", join,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert t.returncode == 0, t.stderr
    assert "away seat: --server" in t.stderr
    # the opponent played until the trainer closed the match, and said so
    assert "opponent (away):" in t.stdout, t.stdout
    lines = (run / "metrics.jsonl").read_text().splitlines()
    assert lines and '"episode":16' in lines[-1]
