"""The cluster on a three-node Ray cluster on one machine (tests/harness.py): the smoke sweep of
every replication run × 2 seeds, again with a worker node killed mid-sweep; a fleet of two env
servers serving one trainer run, one server killed mid-run. Run by scripts/test_cluster.sh."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from harness import LocalCluster, metrics_without_timing, wait_for

from soccer_cluster import runs

REPO = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("SOCCER_BIN_DIR", REPO / "target" / "release"))
CLI = [sys.executable, "-m", "soccer_cluster"]
SEEDS = "0,1"


def smoke_configs(tmp: Path) -> list:
    """The replication presets with a checkpoint every 100 windows, so that a run killed
    mid-sweep has one to resume from (nothing else changes)."""
    d = tmp / "configs"
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for name in runs.REPLICATION_RUNS:
        text = (REPO / "configs" / "replication" / f"{name}.toml").read_text()
        text, n = re.subn(r"(?m)^checkpoint_every = \d+", "checkpoint_every = 100", text)
        assert n == 1, f"{name}.toml has no checkpoint_every"
        (d / f"{name}.toml").write_text(text)
        out.append(str(d / f"{name}.toml"))
    return out


def sweep(address: str, configs: list, storage: Path, tables: str) -> subprocess.Popen:
    cmd = CLI + ["sweep", "--address", address, "--bin-dir", str(BIN_DIR), "--configs", *configs,
                 "--seeds", SEEDS, "--storage", str(storage), "--windows", "300", "--smoke",
                 "--tables", tables, "--cpus-per-run", "1", "--progress-every", "5"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=REPO)


def finish(p: subprocess.Popen, seconds: float) -> str:
    out, _ = p.communicate(timeout=seconds)
    print(out)
    assert p.returncode == 0, f"the sweep exited with {p.returncode}:\n{out[-3000:]}"
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The smoke sweep without a kill, with each seed's tables and the aggregation."""
    tmp = tmp_path_factory.mktemp("sweep_a")
    configs = smoke_configs(tmp)
    with LocalCluster(workers=2, head_cpus=0, worker_cpus=1) as c:
        t0 = time.time()
        out = finish(sweep(c.address, configs, tmp / "storage", "auto"), 1800)
        seconds = time.time() - t0
    return {"tmp": tmp, "configs": configs, "storage": tmp / "storage", "log": out,
            "seconds": seconds}


def test_the_smoke_sweep_finishes_with_every_seeds_tables_and_the_aggregate(reference):
    st = reference["storage"]
    for name in runs.REPLICATION_RUNS:
        for s in (0, 1):
            assert (st / name / f"seed{s}" / "done").is_file()
            assert (st / name / f"seed{s}" / "metrics.jsonl").stat().st_size > 0
    for s in (0, 1):
        assert (st / "results" / f"seed{s}" / "summary.md").is_file()
    agg = (st / "results" / "aggregate" / "aggregate.md").read_text()
    assert len(re.findall(r"(?m)^\| table1/", agg)) >= 24
    assert "windows/s" in reference["log"] and "ETA" in reference["log"]
    last = json.loads(reference["log"].strip().splitlines()[-1])
    assert last["trained"] == 10 and last["failed"] == 0


def test_a_worker_node_killed_mid_sweep_costs_nothing(reference, tmp_path):
    storage = tmp_path / "storage"
    with LocalCluster(workers=2, head_cpus=0, worker_cpus=1) as c:
        p = sweep(c.address, reference["configs"], storage, "no")
        victim = c.worker_ip(0)

        def run_on_victim_past_a_checkpoint():
            # a run of the victim node's that has written a checkpoint and is still going
            for rec in (storage / ".sweep").glob("*.jsonl"):
                lines = runs.read_records(rec)
                if not lines or lines[-1].get("event") != "start":
                    continue
                name, seed = rec.stem.rsplit("-seed", 1)
                out = storage / name / f"seed{seed}"
                if (out / "checkpoint" / "manifest.json").is_file() and not (out / "done").exists():
                    node_ips = node_ip_of(lines[-1]["node"], c.address)
                    if node_ips == victim:
                        return rec
            return None

        rec = wait_for(run_on_victim_past_a_checkpoint, 900, "a run past its checkpoint on the victim")
        killed = c.kill_node(victim)
        assert killed >= 2, f"killed {killed} processes of {victim}"
        out = finish(p, 1800)
    assert "sweep: 10/10 runs done" in out
    for name in runs.REPLICATION_RUNS:
        for s in (0, 1):
            a = metrics_without_timing(reference["storage"] / name / f"seed{s}" / "metrics.jsonl")
            b = metrics_without_timing(storage / name / f"seed{s}" / "metrics.jsonl")
            assert a == b, f"{name} seed {s}: the metrics differ from the sweep without the kill"
            events = runs.read_records(storage / ".sweep" / f"{name}-seed{s}.jsonl")
            assert [e["event"] for e in events].count("completed") == 1, events
    killed_run = runs.read_records(rec)
    starts = [e for e in killed_run if e["event"] == "start"]
    assert len(starts) >= 2 and starts[-1]["mode"] == "resume", killed_run


_node_ips: dict = {}


def node_ip_of(node_id: str, address: str) -> str:
    """The address of a Ray node by its id (asked of the cluster once)."""
    if node_id not in _node_ips:
        code = ("import ray, json; ray.init(address=%r, log_to_driver=False); "
                "print(json.dumps({n['NodeID']: n['NodeManagerAddress'] for n in ray.nodes()}))"
                % address)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=120).stdout.strip().splitlines()[-1]
        _node_ips.update(json.loads(out))
    return _node_ips.get(node_id, "")


def fleet_config(tmp: Path) -> Path:
    text = (REPO / "configs" / "quick.toml").read_text()
    text = re.sub(r"(?m)^checkpoint_every = \d+", "checkpoint_every = 100", text)
    text = re.sub(r"(?m)^log_every = \d+", "log_every = 50", text)
    p = tmp / "fleet.toml"
    p.write_text(text)
    return p


def fleet_cmd(address: str, cfg: Path, out: Path, windows: str) -> list:
    return CLI + ["fleet", "--address", address, "--bin-dir", str(BIN_DIR), "--config", str(cfg),
                  "--seed", "3", "--windows", windows, "--out", str(out), "--servers", "2",
                  "--server-resource", "fleet", "--trainer-resource", "learner",
                  "--trainer-cpus", "1", "--grace", "10"]


def test_a_fleet_serves_a_trainer_run_that_survives_a_lost_server(tmp_path):
    """Worlds on two servers are seeded per server (trainer/src/running/remote.rs), so the run to
    match is the same run on the fleet, uninterrupted."""
    cfg = fleet_config(tmp_path)
    windows = "400"
    ref, out = tmp_path / "storage" / "uninterrupted", tmp_path / "storage" / "fleet_run"
    with LocalCluster(workers=2, head_cpus=1, worker_cpus=1, head_resources={"learner": 1},
                      worker_resources={"fleet": 1}) as c:
        r = subprocess.run(fleet_cmd(c.address, cfg, ref, windows), capture_output=True,
                           text=True, cwd=REPO, timeout=900)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        assert json.loads(r.stdout.strip().splitlines()[-1])["attempts"] == 1
        p = subprocess.Popen(fleet_cmd(c.address, cfg, out, windows), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, cwd=REPO)

        def checkpoint():
            if p.poll() is not None:
                raise AssertionError(f"the fleet exited with {p.returncode}:\n{p.stdout.read()}")
            return (out / "checkpoint" / "manifest.json").is_file()

        wait_for(checkpoint, 600, "a checkpoint")
        time.sleep(2)
        servers = [q for q in psutil_procs("env_server") if "--bind" in q.cmdline()]
        assert len(servers) == 2, [q.cmdline() for q in servers]
        servers[0].kill()
        log, _ = p.communicate(timeout=900)
        print(log)
    assert p.returncode == 0, log[-3000:]
    assert "bringing the servers back" in log and "resuming the run" in log
    summary = json.loads(log.strip().splitlines()[-1])
    assert summary["attempts"] >= 2 and summary["windows"] >= int(windows)
    assert metrics_without_timing(out / "metrics.jsonl") == metrics_without_timing(
        ref / "metrics.jsonl"), "the fleet run's metrics differ from the uninterrupted one"


def psutil_procs(name: str):
    import psutil

    return [p for p in psutil.process_iter(["name"]) if p.info["name"] == name]
