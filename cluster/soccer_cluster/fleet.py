"""`soccer-cluster fleet`: env servers as Ray actors (one per node, spread), health-checked
through the gRPC health service and restarted when they die, and one trainer run whose worlds
are on them. A trainer that loses a server ends with an error; the fleet brings the server
back (in place, or on another node when its node is gone) and restarts the trainer with
`--resume`, whose metrics are then those of an uninterrupted run (docs/cluster.md)."""

from __future__ import annotations

import ipaddress
import json
import os
import secrets
import socket
import subprocess
import time
from pathlib import Path
from typing import List, Optional

from . import cli, runs
from .runs import RunSpec

#: The service a server reports SERVING for once it accepts matches.
HEALTH_SERVICE = "soccer.v1.Soccer"


def healthy(addr: str, timeout: float = 2.0) -> bool:
    """The gRPC health check (grpc.health.v1) of soccer.v1 on `addr`."""
    import grpc
    from grpc_health.v1 import health_pb2, health_pb2_grpc

    try:
        with grpc.insecure_channel(addr) as ch:
            resp = health_pb2_grpc.HealthStub(ch).Check(
                health_pb2.HealthCheckRequest(service=HEALTH_SERVICE), timeout=timeout
            )
        return resp.status == health_pb2.HealthCheckResponse.SERVING
    except grpc.RpcError:
        return False


def wait_healthy(addrs: List[str], seconds: float = 60.0) -> None:
    deadline = time.time() + seconds
    for a in addrs:
        while not healthy(a):
            if time.time() > deadline:
                raise RuntimeError(f"env server {a} not SERVING after {seconds:.0f} s")
            time.sleep(0.2)


def free_port(ip: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


def is_loopback(ip: str) -> bool:
    try:
        return ipaddress.ip_address(ip).is_loopback
    except ValueError:
        return False


class EnvServer:
    """A Ray actor holding one env_server process on its node (restarted in place by `ensure`
    when the process died; Ray restarts the actor elsewhere when its node is lost)."""

    def __init__(self, env_server: str, key_file: str, log_dir: str, port: int = 0):
        import ray

        self.env_server, self.key_file, self.log_dir = env_server, key_file, Path(log_dir)
        self.ip = ray.util.get_node_ip_address()
        self.port = port or free_port(self.ip)
        self.proc: Optional[subprocess.Popen] = None
        self.starts = 0
        self._start()

    def _start(self) -> None:
        cmd = [self.env_server, "--bind", f"{self.ip}:{self.port}", "--snapshot-key", self.key_file]
        if not is_loopback(self.ip):
            # the trainer's client sends no token: the servers are for the cluster's own network
            # (docs/cluster.md, "Security"; on Kubernetes a NetworkPolicy keeps others out)
            cmd.append("--insecure")
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log = open(self.log_dir / f"env_server-{self.ip}-{self.port}.log", "ab")
        self.proc = subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            preexec_fn=runs._die_with_parent,
        )
        log.close()
        self.starts += 1

    def address(self) -> str:
        return f"{self.ip}:{self.port}"

    def pid(self) -> int:
        return self.proc.pid if self.proc else -1

    def ensure(self) -> dict:
        """Starts the server again when its process has died; its address and start count."""
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        return {"address": self.address(), "starts": self.starts, "pid": self.pid()}

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)


def trainer_task(spec_d: dict, trainer: str, servers: List[str], log: str, record: str) -> dict:
    """One attempt of the trainer on the fleet's servers: its exit status (never raises)."""
    import ray

    spec = RunSpec(**spec_d)
    st = runs.state(spec.out)
    node = ray.get_runtime_context().get_node_id()
    runs.record(Path(record), event="start", mode=st, servers=servers, node=node)
    if st == "done":
        return {"rc": 0, "mode": st}
    if st == "fresh":
        runs.clear_for_fresh(spec.out)
    t0 = time.time()
    rc = runs.run_child(runs.train_command(trainer, spec, servers), Path(log))
    if rc == 0:
        runs.touch_atomic(Path(spec.out) / runs.DONE)
    runs.record(Path(record), event="exit", rc=rc, seconds=time.time() - t0)
    return {"rc": rc, "mode": st, "seconds": time.time() - t0, "tail": runs.tail(Path(log), 5)}


def run(args) -> int:
    bin_dir = Path(args.bin_dir).resolve()
    trainer, env_server = str(bin_dir / "trainer"), str(bin_dir / "env_server")
    for b in (trainer, env_server):
        if not os.access(b, os.X_OK):
            raise SystemExit(f"--bin-dir: {b} is not an executable (build with cargo build --release)")
    if not Path(args.config).is_file():
        raise SystemExit(f"--config: {args.config} is not a file")
    out = Path(args.out).resolve()
    meta = out.parent / f".fleet-{out.name}"
    meta.mkdir(parents=True, exist_ok=True)
    key = Path(args.snapshot_key) if args.snapshot_key else meta / "snapshot.key"
    if not key.exists():
        # one key for every server of the fleet: a restarted server accepts the snapshots of
        # the matches it replaces
        key.write_text(secrets.token_hex(32))
        os.chmod(key, 0o600)
    spec = RunSpec(name=out.name, config=str(Path(args.config).resolve()), seed=args.seed,
                   out=str(out), windows=args.windows)
    import ray

    cli.connect(args.address)
    actor_opts = dict(num_cpus=args.server_cpus, max_restarts=-1, max_task_retries=-1,
                      scheduling_strategy="SPREAD")
    if args.server_resource:
        actor_opts["resources"] = {args.server_resource: 1}
    Actor = ray.remote(EnvServer).options(**actor_opts)
    servers = [Actor.remote(env_server, str(key), str(meta / "logs"), args.port + k if args.port else 0)
               for k in range(args.servers)]
    states = ray.get([s.ensure.remote() for s in servers])
    addrs = [st["address"] for st in states]
    wait_healthy(addrs)
    print(f"fleet: {len(servers)} env servers SERVING at {', '.join(addrs)}", flush=True)
    task_opts = dict(num_cpus=args.trainer_cpus, max_retries=0)
    if args.trainer_gpus:
        task_opts["num_gpus"] = args.trainer_gpus
    if args.trainer_resource:
        task_opts["resources"] = {args.trainer_resource: 1}
    task = ray.remote(trainer_task).options(**task_opts)
    record = str(meta / "attempts.jsonl")
    t0, attempts, server_restarts = time.time(), 0, 0
    while True:
        attempts += 1
        ref = task.remote(spec.to_dict(), trainer, addrs, str(meta / "trainer.log"), record)
        lost_at = None
        result = None
        while result is None:
            ready, _ = ray.wait([ref], timeout=args.health_every)
            if ready:
                try:
                    result = ray.get(ref)
                except Exception as e:  # the trainer's node was lost
                    result = {"rc": -1, "tail": str(e)}
                break
            if lost_at is None and not all(healthy(a) for a in addrs):
                lost_at = time.time()
                print("fleet: a server stopped answering its health check", flush=True)
                # back at once (in place; Ray brings an actor of a lost node up elsewhere)
                ray.get([s.ensure.remote() for s in servers])
            if lost_at is not None and time.time() - lost_at > args.grace:
                # a trainer that does not end by itself on a lost server is ended here
                ray.cancel(ref, force=True)
        if result["rc"] == 0:
            break
        if attempts > args.max_restarts:
            print(f"fleet: the trainer failed {attempts} times; last:\n{result.get('tail', '')}")
            return 1
        before = states
        states = ray.get([s.ensure.remote() for s in servers])
        new = [st["address"] for st in states]
        lost = lost_at is not None or result["rc"] == -1 or new != addrs or any(
            (a["pid"], a["starts"]) != (b["pid"], b["starts"]) for a, b in zip(before, states))
        if not lost:
            # every server answered throughout: the trainer's own error, which a restart repeats
            print(f"fleet: the trainer failed with its servers healthy:\n{result.get('tail', '')}")
            return 1
        print(f"fleet: the trainer ended with {result['rc']}; bringing the servers back", flush=True)
        server_restarts += sum(1 for a, b in zip(before, states) if a != b)
        wait_healthy(new)
        if new != addrs:
            print(f"fleet: servers now at {', '.join(new)}", flush=True)
        addrs = new
        print(f"fleet: resuming the run (attempt {attempts + 1})", flush=True)
    ray.get([s.stop.remote() for s in servers])
    summary = {"out": str(out), "attempts": attempts, "server_restarts": server_restarts,
               "seconds": time.time() - t0, "windows": runs.windows_done(str(out))}
    print(json.dumps(summary))
    return 0
