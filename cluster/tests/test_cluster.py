"""The cluster on a three-node Ray cluster on one machine (tests/harness.py): the smoke sweep of
every replication run × 2 seeds, again with a worker node killed mid-sweep; what real clusters
do to a run (a node frozen past Ray's node timeout that comes back, an eviction's SIGTERM, a
memory limit's SIGKILL, a save killed between its renames), each compared with the unkilled
sweep line for line; a fleet of two env servers serving one trainer run, one server killed
mid-run, one that answers its health check late once. Run by scripts/test_cluster.sh."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from harness import (
    LocalCluster,
    kill_by_memory_limit,
    metrics_without_timing,
    trainers_of,
    wait_for,
)

from soccer_cluster import runs

REPO = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("SOCCER_BIN_DIR", REPO / "target" / "release"))
CLI = [sys.executable, "-m", "soccer_cluster"]
SEEDS = "0,1"


def smoke_configs(tmp: Path) -> list:
    """The replication presets with a checkpoint every 100 windows, so that a run killed
    mid-sweep has one to resume from, and a metrics line every 50 (nothing else changes)."""
    d = tmp / "configs"
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for name in runs.REPLICATION_RUNS:
        text = (REPO / "configs" / "replication" / f"{name}.toml").read_text()
        text, n = re.subn(r"(?m)^checkpoint_every = \d+", "checkpoint_every = 100", text)
        assert n == 1, f"{name}.toml has no checkpoint_every"
        # a metrics line every 50 windows: a line a stale attempt wrote would show
        text, n = re.subn(r"(?m)^log_every = \d+", "log_every = 50", text)
        assert n == 1, f"{name}.toml has no log_every"
        (d / f"{name}.toml").write_text(text)
        out.append(str(d / f"{name}.toml"))
    return out


def sweep(address: str, configs: list, storage: Path, tables: str,
          seeds: str = SEEDS) -> subprocess.Popen:
    cmd = CLI + ["sweep", "--address", address, "--bin-dir", str(BIN_DIR), "--configs", *configs,
                 "--seeds", seeds, "--storage", str(storage), "--windows", "300", "--smoke",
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


@pytest.fixture(scope="module")
def seed0(tmp_path_factory):
    """The sweep of the three runs the checks of real clusters' failures use (seed 0, no
    tables), without a kill: their reference."""
    tmp = tmp_path_factory.mktemp("sweep_seed0")
    configs = [c for c in smoke_configs(tmp) if Path(c).stem in ("tshct", "vdn", "qmix")]
    with LocalCluster(workers=2, head_cpus=0, worker_cpus=1) as c:
        finish(sweep(c.address, configs, tmp / "storage", "no", seeds="0"), 1800)
    return {"configs": configs, "storage": tmp / "storage"}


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


def configs_named(reference, *names) -> list:
    return [c for c in reference["configs"] if Path(c).stem in names]


def events(storage: Path, name: str, seed: int = 0) -> list:
    return runs.read_records(storage / ".sweep" / f"{name}-seed{seed}.jsonl")


def lease_epoch(out: Path) -> int:
    try:
        return json.loads((out / "lease.json").read_text())["epoch"]
    except (OSError, ValueError):
        return 0


def metrics_lines(out: Path) -> int:
    try:
        return len((out / "metrics.jsonl").read_text().splitlines())
    except OSError:
        return 0


def running_past_a_checkpoint(out: Path) -> list:
    """The trainers of run `out` once it has a checkpoint and is not done."""
    if (out / "checkpoint" / "manifest.json").is_file() and not (out / "done").exists():
        return trainers_of(out)
    return []


def same_as_reference(reference, storage: Path, name: str, seed: int = 0) -> None:
    a = metrics_without_timing(reference["storage"] / name / f"seed{seed}" / "metrics.jsonl")
    b = metrics_without_timing(storage / name / f"seed{seed}" / "metrics.jsonl")
    assert a == b, f"{name} seed {seed}: the metrics differ from the sweep without the kill"
    done = [e["event"] for e in events(storage, name, seed)].count("completed")
    assert done == 1, events(storage, name, seed)


def gone(p) -> bool:
    try:
        return not p.is_running() or p.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_a_frozen_node_that_comes_back_writes_nothing_and_its_run_completes_once(seed0,
                                                                                tmp_path):
    """A worker's raylet and every process of it (its Ray worker, the trainer) SIGSTOPped past
    Ray's node timeout (3 s in the harness): Ray declares the node dead and retries the run on
    the other node, whose trainer takes the run folder's lease; then the node is SIGCONTed."""
    storage = tmp_path / "storage"
    names = ("tshct", "vdn")
    with LocalCluster(workers=2, head_cpus=0, worker_cpus=1) as c:
        victim = c.worker_ip(0)
        p = sweep(c.address, configs_named(seed0, *names), storage, "no", seeds="0")

        def run_on_victim():
            for name in names:
                ev = events(storage, name)
                out = storage / name / "seed0"
                if (ev and ev[-1]["event"] == "start" and running_past_a_checkpoint(out)
                        and node_ip_of(ev[-1]["node"], c.address) == victim):
                    return name
            return None

        name = wait_for(run_on_victim, 900, "a run past its checkpoint on the victim node")
        out = storage / name / "seed0"
        (stale,) = trainers_of(out)
        epoch = lease_epoch(out)
        frozen = c.signal_node(victim, signal.SIGSTOP)
        assert stale.pid in frozen, "the trainer is one of the node's processes"
        try:
            lines = metrics_lines(out)
            wait_for(lambda: lease_epoch(out) > epoch, 900, "the run retried on the other node")
            # the retry resumed from the checkpoint and wrote past where the stale one stopped
            wait_for(lambda: metrics_lines(out) > lines or (out / "done").exists(), 900,
                     "the retried trainer's metrics past the frozen one's")
        finally:
            c.signal_node(victim, signal.SIGCONT)
        # the node learns it was declared dead and goes; the trainer with its worker (or at its
        # next write, on the lease)
        wait_for(lambda: gone(stale), 120, "the stale trainer to end")
        log = finish(p, 1800)
    assert "sweep: 2/2 runs done" in log
    for n in names:
        same_as_reference(seed0, storage, n)
    starts = [e for e in events(storage, name) if e["event"] == "start"]
    assert len(starts) >= 2 and starts[-1]["mode"] == "resume", starts


def test_an_evicted_and_an_oom_killed_trainer_are_retried_and_resume(seed0, tmp_path):
    """A trainer SIGTERMed (an eviction) and its retry SIGKILLed by a memory limit (a cgroup
    whose limit its growth passes: the kernel's OOM killer)."""
    storage = tmp_path / "storage"
    name = "qmix"
    out = storage / name / "seed0"
    with LocalCluster(workers=1, head_cpus=0, worker_cpus=1) as c:
        p = sweep(c.address, configs_named(seed0, name), storage, "no", seeds="0")
        (first,) = wait_for(lambda: running_past_a_checkpoint(out), 900, "a checkpoint")
        first.send_signal(signal.SIGTERM)
        (second,) = wait_for(lambda: [q for q in trainers_of(out) if q.pid != first.pid], 300,
                             "the run retried after the SIGTERM")
        kill_by_memory_limit(second.pid)
        log = finish(p, 1800)
    assert "sweep: 1/1 runs done" in log
    ev = events(storage, name)
    assert [e["rc"] for e in ev if e["event"] == "killed"] == [-signal.SIGTERM, -signal.SIGKILL], ev
    starts = [e for e in ev if e["event"] == "start"]
    assert len(starts) == 3 and [s["mode"] for s in starts[1:]] == ["resume", "resume"], starts
    same_as_reference(seed0, storage, name)


def test_a_run_left_with_only_checkpoint_old_is_resumed_and_nothing_deleted(seed0, tmp_path):
    """The sweep's own trainer command killed between the two renames of its second save
    (TRAINER_FAULT_SAVE: step 5 of 8): only checkpoint.old is left, which the trainer resumes."""
    storage = tmp_path / "storage"
    name = "vdn"
    (spec,) = runs.grid(configs_named(seed0, name), [0], str(storage), windows=300)
    env = dict(os.environ, TRAINER_FAULT_SAVE="13")
    r = subprocess.run(runs.train_command(str(BIN_DIR / "trainer"), spec), env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode != 0, r.stderr[-2000:]
    out = Path(spec.out)
    assert not (out / "checkpoint").exists(), "the fault hook stopped elsewhere"
    at = json.loads((out / "checkpoint.old" / "manifest.json").read_text())["windows"]
    with LocalCluster(workers=1, head_cpus=0, worker_cpus=1) as c:
        log = finish(sweep(c.address, configs_named(seed0, name), storage, "no", seeds="0"),
                     1800)
    assert "sweep: 1/1 runs done" in log
    (start,) = [e for e in events(storage, name) if e["event"] == "start"]
    assert start["mode"] == "resume", start
    trainer_log = (storage / ".sweep" / f"{name}-seed0.log").read_text()
    assert f"from its checkpoint at {at} windows" in trainer_log, trainer_log[-3000:]
    assert "checkpoint.old" in trainer_log
    same_as_reference(seed0, storage, name)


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
    # no final match (ten 10-minute games after the last window): the checks compare metrics
    text = re.sub(r"(?m)^final_games = \d+", "final_games = 0", text)
    p = tmp / "fleet.toml"
    p.write_text(text)
    return p


def fleet_cmd(address: str, cfg: Path, out: Path, windows: str) -> list:
    return CLI + ["fleet", "--address", address, "--bin-dir", str(BIN_DIR), "--config", str(cfg),
                  "--seed", "3", "--windows", windows, "--out", str(out), "--servers", "2",
                  "--server-resource", "fleet", "--trainer-resource", "learner",
                  "--trainer-cpus", "1", "--grace", "10"]


FLEET_WINDOWS = "400"


def fleet_cluster() -> LocalCluster:
    return LocalCluster(workers=2, head_cpus=1, worker_cpus=1, head_resources={"learner": 1},
                        worker_resources={"fleet": 1})


@pytest.fixture(scope="module")
def fleet_reference(tmp_path_factory):
    """The run on the fleet, uninterrupted. Worlds on two servers are seeded per server
    (trainer/src/running/remote.rs), so the run to match is the same run on the fleet."""
    tmp = tmp_path_factory.mktemp("fleet_ref")
    cfg = fleet_config(tmp)
    ref = tmp / "uninterrupted"
    with fleet_cluster() as c:
        r = subprocess.run(fleet_cmd(c.address, cfg, ref, FLEET_WINDOWS), capture_output=True,
                           text=True, cwd=REPO, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert json.loads(r.stdout.strip().splitlines()[-1])["attempts"] == 1
    return {"config": cfg, "metrics": metrics_without_timing(ref / "metrics.jsonl")}


def fleet_past_a_checkpoint(p: subprocess.Popen, out: Path) -> list:
    """Once the fleet's run has a checkpoint: its two env servers."""
    def checkpoint():
        if p.poll() is not None:
            raise AssertionError(f"the fleet exited with {p.returncode}:\n{p.stdout.read()}")
        return (out / "checkpoint" / "manifest.json").is_file()

    wait_for(checkpoint, 600, "a checkpoint")
    time.sleep(2)
    servers = [q for q in psutil_procs("env_server") if "--bind" in q.cmdline()]
    assert len(servers) == 2, [q.cmdline() for q in servers]
    return servers


def test_a_fleet_serves_a_trainer_run_that_survives_a_lost_server(fleet_reference, tmp_path):
    out = tmp_path / "storage" / "fleet_run"
    with fleet_cluster() as c:
        p = subprocess.Popen(fleet_cmd(c.address, fleet_reference["config"], out, FLEET_WINDOWS),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             cwd=REPO)
        fleet_past_a_checkpoint(p, out)[0].kill()
        log, _ = p.communicate(timeout=900)
        print(log)
    assert p.returncode == 0, log[-3000:]
    assert "bringing it back" in log and "resuming the run" in log
    summary = json.loads(log.strip().splitlines()[-1])
    assert summary["attempts"] >= 2 and summary["windows"] >= int(FLEET_WINDOWS)
    assert metrics_without_timing(out / "metrics.jsonl") == fleet_reference["metrics"], (
        "the fleet run's metrics differ from the uninterrupted one")


def test_a_server_late_to_its_health_check_once_does_not_cancel_a_healthy_trainer(
        fleet_reference, tmp_path):
    """One server stopped (SIGSTOP) for 5 s, past the health check's 2 s but within the fleet's
    --grace of 10 s, then continued: its checks fail, then answer again; the trainer, which
    only waited, is never ended (a failed check is forgotten once the server answers)."""
    out = tmp_path / "storage" / "slow_health"
    with fleet_cluster() as c:
        p = subprocess.Popen(fleet_cmd(c.address, fleet_reference["config"], out, FLEET_WINDOWS),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             cwd=REPO)
        server = fleet_past_a_checkpoint(p, out)[0]
        server.suspend()
        try:
            time.sleep(5)
        finally:
            server.resume()
        log, _ = p.communicate(timeout=900)
        print(log)
    assert p.returncode == 0, log[-3000:]
    assert "did not answer its health check in time" in log, log[-3000:]
    assert "answers its health check again" in log and "ending the trainer" not in log
    summary = json.loads(log.strip().splitlines()[-1])
    assert summary["attempts"] == 1 and summary["server_restarts"] == 0, summary
    assert metrics_without_timing(out / "metrics.jsonl") == fleet_reference["metrics"]


def psutil_procs(name: str):
    import psutil

    return [p for p in psutil.process_iter(["name"]) if p.info["name"] == name]
