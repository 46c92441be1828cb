"""The ladder end to end with live agents in Python: the committed policies, the scripted and
random teams, one live agent over soccer.v1 (the scripted Python team) and one over dm_env_rpc
play unattended until every pair has met twice; the ladder's order is compared with `eval
tournament`'s Elo over the same in-process entrants (Kendall tau, reported; a pair both tell
apart must be ordered alike); every live match has its replay; the leaderboard is shot in
headless Chromium."""

import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import REPO, binary

POLICIES = {
    "tshct": "seed0/tshct/policy",
    "tshct_half": "seed0/tshct/policy_half",
    "dueling": "seed0/tshct_dueling/policy",
    "dueling_half": "seed0/tshct_dueling/policy_half",
    "world_check": "world_check/tshct/policy",
}
MINUTES = float(os.environ.get("LADDER_TEST_MINUTES", "0.5"))
MET = int(os.environ.get("LADDER_TEST_MET", "2"))
# how long the ladder may take until every pair has met MET times
WAIT_S = float(os.environ.get("LADDER_TEST_WAIT_S", "1500"))


def get(url, token=None):
    req = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"} if token else {})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def post(url, body):
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST")
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def kendall_tau(a, b):
    """Kendall's tau-a between two orderings (lists of the same names, best first)."""
    ra = {n: i for i, n in enumerate(a)}
    rb = {n: i for i, n in enumerate(b)}
    s = 0
    pairs = list(itertools.combinations(a, 2))
    for x, y in pairs:
        s += 1 if (ra[x] - ra[y]) * (rb[x] - rb[y]) > 0 else -1
    return s / len(pairs)


def chromium():
    for c in [os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"]:
        if c and shutil.which(c):
            return shutil.which(c)
    return None


@pytest.fixture()
def ladder(tmp_path):
    args = [str(binary("ladder")), "--bind", "127.0.0.1:0", "--db", str(tmp_path / "l.sqlite"),
            "--data", str(tmp_path / "data"), "--minutes", str(MINUTES), "--workers", "2",
            "--until-met", str(MET), "--seed", "11", "--admin-token", "a"]
    for n, p in POLICIES.items():
        args += ["--policy", f"{n}={REPO / 'results/replication' / p}"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = None
    while url is None:
        line = proc.stdout.readline()
        if not line:
            pytest.fail(f"the ladder exited: {proc.wait()}")
        if line.startswith("ladder: "):
            url = line.split(" ", 1)[1].strip()
    yield url
    proc.kill()
    proc.wait()


def test_a_ladder_with_live_agents_plays_every_pair_and_orders_them_as_a_tournament(ladder, tmp_path):
    agents = []
    for name, proto in [("py-live", "soccer"), ("dm-live", "dm_env_rpc")]:
        reg = post(f"{ladder}/api/entrants", {"name": name, "kind": "live"})
        agents.append(subprocess.Popen(
            [sys.executable, "-m", "soccer_client.ladder_agent", "--ladder", ladder,
             "--token", reg["token"], "--protocol", proto],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    t0 = time.time()
    try:
        while not get(f"{ladder}/api/status")["stopped"]:
            assert time.time() - t0 < WAIT_S, f"every pair did not meet {MET} times in {WAIT_S:.0f} s"
            for a in agents:
                assert a.poll() is None, f"a live agent exited: {a.stderr.read()}"
            time.sleep(1)
        wall = time.time() - t0
    finally:
        for a in agents:
            a.kill()
    standings = get(f"{ladder}/api/standings")
    matches = [m for m in get(f"{ladder}/api/matches?limit=10000") if m["state"] == "done"]
    by_id = {s["id"]: s["name"] for s in standings}
    names = [s["name"] for s in standings]
    met = {}
    for m in matches:
        key = frozenset((m["home"], m["away"]))
        met[key] = met.get(key, 0) + 1
    for x, y in itertools.combinations(by_id, 2):
        assert met.get(frozenset((x, y)), 0) >= MET, (by_id[x], by_id[y])
    live = {s["name"]: s for s in standings if s["kind"] == "live"}
    for s in live.values():
        assert s["games"] >= MET * (len(standings) - 1), s
    forfeits = [m for m in matches if m["forfeit"]]
    assert not forfeits, f"live agents that played forfeited: {forfeits}"
    # a match with a live side has the env server's recording as its replay, every frame
    live_ids = {s["id"] for s in standings if s["kind"] == "live"}
    live_matches = [m for m in matches if m["home"] in live_ids or m["away"] in live_ids]
    missing = [m["id"] for m in live_matches if not m["replay"]]
    assert live_matches and not missing, f"live matches without a replay: {missing}"
    replay = tmp_path / "live.socrepl"
    with urllib.request.urlopen(f"{ladder}/api/matches/{live_matches[0]['id']}/replay", timeout=60) as r:
        replay.write_bytes(r.read())
    shown = subprocess.run([str(binary("eval")), "replay", str(replay), "--html", str(tmp_path / "live.html")],
                           capture_output=True, text=True, check=True, timeout=120)
    frames = int(re.search(r"(\d+) frames", shown.stderr).group(1))
    assert frames >= MINUTES * 60 * 20, shown.stderr

    # eval tournament over the same in-process entrants
    out = tmp_path / "tournament"
    ents = [f"{n}={REPO / 'results/replication' / p}" for n, p in POLICIES.items()] + ["scripted=scripted", "random=random"]
    cmd = [str(binary("eval")), "tournament", "--games", str(MET), "--minutes", str(MINUTES), "--seed", "12", "--out", str(out)]
    for e in ents:
        cmd += ["--entrant", e]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    elo = {}
    for line in (out / "ratings.csv").read_text().splitlines()[1:]:
        n, _, r, sd = line.split(",")
        elo[n] = (float(r), float(sd))
    t_order = sorted(elo, key=lambda n: -elo[n][0])
    l_order = [n for n in names if n in elo]
    tau = kendall_tau(l_order, t_order)
    # the pairs the tournament tells apart (Elo gap over twice the combined standard error)
    sure = [(x, y) for x, y in itertools.combinations(t_order, 2)
            if abs(elo[x][0] - elo[y][0]) > 2 * (elo[x][1] ** 2 + elo[y][1] ** 2) ** 0.5]
    agree = sum(1 for x, y in sure if l_order.index(x) < l_order.index(y))
    # ... and of those, the pairs the ladder tells apart too (rating gap over twice the combined
    # deviation): two sure orders that differ would be a fault, not noise
    rated = {s["name"]: (s["rating"], s["rd"]) for s in standings}
    both_sure = [(x, y) for x, y in sure
                 if abs(rated[x][0] - rated[y][0]) > 2 * (rated[x][1] ** 2 + rated[y][1] ** 2) ** 0.5]
    crossed = [(x, y) for x, y in both_sure if l_order.index(x) > l_order.index(y)]
    report = {"minutes": MINUTES, "met": MET, "matches": len(matches), "wall_s": round(wall, 1),
              "ladder": l_order, "tournament": t_order, "kendall_tau": round(tau, 3),
              "sure_pairs": len(sure), "sure_pairs_agreeing": agree, "both_sure_pairs": len(both_sure),
              "standings": [{k: s[k] for k in ("name", "kind", "rating", "rd", "games", "wins", "draws", "losses")} for s in standings]}
    print(json.dumps(report))
    if os.environ.get("LADDER_REPORT"):
        Path(os.environ["LADDER_REPORT"]).write_text(json.dumps(report, indent=1))
    assert not crossed, f"the ladder and the tournament both tell {crossed} apart, the other way round: {report}"
    # no floor on tau by default: with two meetings a pair the order among close entrants is
    # noise (two tournaments of two games a pairing each way, seeds 12 and 13, agree at tau
    # 0.67 with 2-minute games: docs/ladder.md); long runs set one
    assert tau >= float(os.environ.get("LADDER_TEST_MIN_TAU", "-1")), report

    # the leaderboard in a headless browser
    c = chromium()
    if c is None:
        pytest.skip("no chromium for the screenshot")
    shot = tmp_path / "leaderboard.png"
    subprocess.run([c, "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={shot}",
                    "--window-size=1100,900", f"{ladder}/"], check=True, timeout=120,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, len(data)
    if os.environ.get("LADDER_SCREENSHOT"):
        shutil.copy(shot, os.environ["LADDER_SCREENSHOT"])
