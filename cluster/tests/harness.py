"""A Ray cluster of several nodes on one machine for the tests: a head and workers, each its
own raylet (`ray start`) on its own loopback address (127.0.0.1, .2, .3 ...), inside a network
namespace that has the loopback interface alone (scripts/test_cluster.sh makes it), so no Ray
traffic can reach any other address."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

import psutil

BIN = Path(sys.executable).parent
GCS_PORT = 46379


def isolated() -> bool:
    """True when this process sees no network interface but loopback."""
    return all(name == "lo" for _, name in socket.if_nameindex())


def node_ports(base: int) -> List[str]:
    # every port of a node named, so that nodes on one machine never collide
    return [
        f"--node-manager-port={base}",
        f"--object-manager-port={base + 1}",
        f"--metrics-export-port={base + 2}",
        f"--dashboard-agent-listen-port={base + 3}",
        f"--dashboard-agent-grpc-port={base + 4}",
        f"--runtime-env-agent-port={base + 5}",
        f"--min-worker-port={base + 100}",
        f"--max-worker-port={base + 199}",
    ]


class LocalCluster:
    def __init__(self, workers: int = 2, head_cpus: int = 0, worker_cpus: int = 1,
                 head_resources: Optional[Dict[str, float]] = None,
                 worker_resources: Optional[Dict[str, float]] = None):
        self.workers = workers
        self.head_cpus, self.worker_cpus = head_cpus, worker_cpus
        self.head_resources = head_resources or {}
        self.worker_resources = worker_resources or {}
        self.address = f"127.0.0.1:{GCS_PORT}"
        self.env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")

    def _ray(self, *args: str, check: bool = True) -> None:
        """A `ray` command, printed with its exit status; a failure prints Ray's own output and
        (with `check`) raises with it."""
        r = subprocess.run([str(BIN / "ray"), *args], env=self.env, capture_output=True,
                           text=True, timeout=120)
        out = (r.stdout + r.stderr).strip()
        print(f"$ ray {' '.join(args)}  # exit {r.returncode}", flush=True)
        if r.returncode != 0:
            print(out[-4000:], flush=True)
        if check and r.returncode != 0:
            raise RuntimeError(f"ray {args[0]} exited with {r.returncode}:\n{out[-4000:]}")

    def token(self) -> Path:
        """The cluster's token, drawn by the package's own `soccer-cluster token` into a file of
        this cluster's (never ~/.ray): every node, driver and test process reads it through
        RAY_AUTH_TOKEN_PATH."""
        path = Path(tempfile.mkdtemp(prefix="ray-token-")) / "auth_token"
        subprocess.run([sys.executable, "-m", "soccer_cluster", "token", "--file", str(path)],
                       check=True, timeout=60)
        os.environ["RAY_AUTH_TOKEN_PATH"] = self.env["RAY_AUTH_TOKEN_PATH"] = str(path)
        return path

    def start(self) -> "LocalCluster":
        if not isolated():
            raise RuntimeError("the cluster tests run in a network namespace of their own: "
                               "bash scripts/test_cluster.sh")
        subprocess.run(["ip", "link", "set", "lo", "up"], check=False)
        if not self.env.get("RAY_AUTH_TOKEN_PATH") and not self.env.get("RAY_AUTH_TOKEN"):
            self.token()
        # lost nodes are noticed within ~3 s (Ray's default is 15 s)
        sys_cfg = json.dumps({"health_check_period_ms": 1000, "health_check_failure_threshold": 3})
        self._ray("start", "--head", "--node-ip-address=127.0.0.1", f"--port={GCS_PORT}",
                  f"--num-cpus={self.head_cpus}", f"--resources={json.dumps(self.head_resources)}",
                  "--include-dashboard=false", "--disable-usage-stats",
                  f"--system-config={sys_cfg}", *node_ports(47000))
        for k in range(self.workers):
            self._ray("start", f"--address={self.address}", f"--node-ip-address={self.worker_ip(k)}",
                      f"--num-cpus={self.worker_cpus}",
                      f"--resources={json.dumps(self.worker_resources)}",
                      "--disable-usage-stats", *node_ports(48000 + 1000 * k))
        return self

    @staticmethod
    def worker_ip(k: int) -> str:
        return f"127.0.0.{k + 2}"

    def node_processes(self, ip: str) -> List[psutil.Process]:
        """The raylet of the node at `ip`, every process under it and every process started
        for that node (its agents)."""
        found: Dict[int, psutil.Process] = {}
        for p in psutil.process_iter(["cmdline"]):
            cmd = " ".join(p.info["cmdline"] or [])
            if f"--node_ip_address={ip}" in cmd or f"--node-ip-address={ip}" in cmd:
                found[p.pid] = p
                try:
                    for c in p.children(recursive=True):
                        found[c.pid] = c
                except psutil.NoSuchProcess:
                    pass
        return list(found.values())

    def kill_node(self, ip: str) -> int:
        """SIGKILL of the node's raylet and all its processes; how many were killed."""
        procs = self.node_processes(ip)
        for p in procs:
            try:
                p.send_signal(signal.SIGKILL)
            except psutil.NoSuchProcess:
                pass
        return len(procs)

    def signal_node(self, ip: str, sig: int) -> List[int]:
        """`sig` to the node's raylet and every process of it (SIGSTOP: a frozen node, or a
        partition as the rest of the cluster sees it; SIGCONT: it comes back); their pids."""
        pids = []
        for p in self.node_processes(ip):
            try:
                p.send_signal(sig)
                pids.append(p.pid)
            except psutil.NoSuchProcess:
                pass
        return pids

    def stop(self) -> None:
        self._ray("stop", "--force", check=False)

    def __enter__(self) -> "LocalCluster":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def wait_for(pred, seconds: float, what: str, every: float = 0.5):
    deadline = time.time() + seconds
    while time.time() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(every)
    raise AssertionError(f"timed out after {seconds:.0f} s waiting for {what}")


def metrics_without_timing(path: Path) -> List[dict]:
    """A run's metrics lines less the wall-clock figures (perf/*), which differ run to run."""
    out = []
    for ln in path.read_text().splitlines():
        if ln.strip():
            m = json.loads(ln)
            out.append({k: v for k, v in m.items() if not k.startswith("perf/")})
    return out


def trainers_of(out: Path) -> List[psutil.Process]:
    """The trainer processes writing into run folder `out`."""
    found = []
    for p in psutil.process_iter(["name", "cmdline"]):
        cmd = p.info["cmdline"] or []
        if p.info["name"] == "trainer" and str(out) in cmd:
            found.append(p)
    return found


def kill_by_memory_limit(pid: int, seconds: float = 120.0) -> None:
    """Puts process `pid` in a memory cgroup (v1 or v2) whose limit is just above what it is
    charged there (what it allocates from now on), so that its growth has the kernel's OOM
    killer SIGKILL it, as a container's memory limit does; returns once it is gone. Needs root
    (scripts/test_cluster.sh)."""
    proc = psutil.Process(pid)
    v2 = Path("/sys/fs/cgroup/cgroup.controllers").exists()
    root = Path("/sys/fs/cgroup") if v2 else Path("/sys/fs/cgroup/memory")
    cg = root / f"soccer-test-oom-{pid}"
    cg.mkdir()
    try:
        if not v2:
            (cg / "memory.oom_control").write_text("0")  # the OOM killer on
        (cg / "cgroup.procs").write_text(str(pid))
        usage = cg / ("memory.current" if v2 else "memory.usage_in_bytes")
        limit = cg / ("memory.max" if v2 else "memory.limit_in_bytes")
        deadline = time.time() + seconds
        slack = 8 << 20
        while proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE:
            if time.time() > deadline:
                raise AssertionError(f"the memory limit did not stop {pid} in {seconds:.0f} s")
            try:
                limit.write_text(str(int(usage.read_text()) + slack))
            except OSError:
                pass  # below what cannot be reclaimed: the next growth ends it
            slack = max(slack // 2, 1 << 16)
            time.sleep(0.5)
    finally:
        for _ in range(100):
            try:
                cg.rmdir()
                break
            except OSError:
                time.sleep(0.1)
