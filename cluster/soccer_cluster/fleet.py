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
from typing import Dict, List, Optional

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


def wait_healthy(addrs: List[str], seconds: float = 120.0) -> None:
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
    when the process died; Ray restarts the actor elsewhere when its node is lost). Threaded
    (`max_concurrency`), so that `ensure` answers while `wait_exit` waits."""

    def __init__(self, env_server: str, key_file: str, log_dir: str, port: int = 0):
        import ray

        # this instance of the actor: Ray replays a call on a restarted actor, and a wait
        # armed on the lost instance must not wait on the new one's process
        self.instance = secrets.token_hex(8)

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
        self.proc = runs.start_child(cmd, self.log_dir / f"env_server-{self.ip}-{self.port}.log")
        self.starts += 1

    def address(self) -> str:
        return f"{self.ip}:{self.port}"

    def pid(self) -> int:
        return self.proc.pid if self.proc else -1

    def ensure(self) -> dict:
        """Starts the server again when its process has died; its address and start count."""
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        return {"address": self.address(), "starts": self.starts, "pid": self.pid(),
                "instance": self.instance}

    def wait_exit(self, instance: str, starts: int, seconds: float) -> Optional[dict]:
        """Returns when the process of start number `starts` of actor instance `instance`
        ends (its exit status), or None after `seconds` while it runs: the event the fleet
        waits on, bounded."""
        proc = self.proc
        if instance != self.instance:
            return {"starts": starts, "rc": "its actor was restarted"}
        if proc is None or self.starts != starts:
            return {"starts": starts, "rc": "replaced"}
        try:
            rc = proc.wait(timeout=seconds)
        except subprocess.TimeoutExpired:
            return None
        return {"starts": starts, "rc": rc}

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)


def trainer_task(spec_d: dict, trainer: str, servers: List[str], log: str, record: str) -> dict:
    """One attempt of the trainer on the fleet's servers: its exit status (never raises). The
    trainer judges its folder (`--resume`)."""
    import ray

    spec = RunSpec(**spec_d)
    st = runs.state(spec.out)  # for the record only
    ctx = ray.get_runtime_context()
    attempt = f"{ctx.get_task_id()}-{os.getpid()}"
    runs.record(Path(record), event="start", mode=st, servers=servers, node=ctx.get_node_id(),
                attempt=attempt)
    t0 = time.time()
    env = dict(os.environ, TRAINER_ATTEMPT=attempt)
    rc = runs.run_child(runs.train_command(trainer, spec, servers), Path(log), env=env)
    runs.record(Path(record), event="exit", rc=rc, seconds=time.time() - t0, attempt=attempt)
    return {"rc": rc, "mode": st, "seconds": time.time() - t0, "tail": runs.tail(Path(log), 5)}


def get(refs, seconds: float, what: str):
    """ray.get with a bound: a wait that cannot end (no node left to place an actor on) ends
    the fleet with what it waited for."""
    import ray

    try:
        return ray.get(refs, timeout=seconds)
    except ray.exceptions.GetTimeoutError:
        raise SystemExit(f"fleet: no answer in {seconds:.0f} s while {what} (is there a node "
                         "with the resources the servers ask for?)") from None


class Supervisor:
    """The fleet's servers and one trainer attempt, waited on by events: each server's
    `wait_exit` (its process ended), its actor's death (its node lost) and the trainer task's
    end, with a health check whenever `--health-every` passes without one. A server is lost
    when its process ended or its actor died, or when it failed its health checks for
    `--grace` seconds in a row; a health check that is late once and then answers again is
    forgotten (`unhealthy_since` reset)."""

    def __init__(self, args, servers: list, states: List[dict]):
        self.args, self.servers, self.states = args, servers, states
        self.waits: Dict = {}  # ObjectRef -> (server index, the state it waits on)

    def arm(self, k: int) -> None:
        st = self.states[k]
        ref = self.servers[k].wait_exit.remote(st["instance"], st["starts"],
                                               self.args.health_every * 5)
        self.waits[ref] = (k, (st["instance"], st["starts"]))

    def attempt(self, ref) -> dict:
        """Waits for the trainer attempt `ref`; its result with `lost` (a server was lost while
        it ran) and `error` (a Ray error instead of a result)."""
        import ray

        args = self.args
        # waits armed on a process that has been replaced since tell nothing about this attempt
        self.waits = {r: (k, w) for r, (k, w) in self.waits.items()
                      if w == (self.states[k]["instance"], self.states[k]["starts"])}
        for k in range(len(self.servers)):
            if k not in {k2 for k2, _ in self.waits.values()}:
                self.arm(k)
        lost, unhealthy_since, cancelled = False, None, False
        while True:
            ready, _ = ray.wait([ref, *self.waits], num_returns=1, timeout=args.health_every)
            if ref in ready:
                try:
                    res = ray.get(ref, timeout=60)
                    res["error"] = None
                except ray.exceptions.RayTaskError as e:
                    # trainer_task itself raised: the package's bug, reported and not retried
                    res = {"rc": None, "tail": str(e), "error": "task"}
                except ray.exceptions.RayError as e:  # its worker or node lost, or cancelled
                    res = {"rc": None, "tail": f"{type(e).__name__}: {e}", "error": "system"}
                res["lost"] = lost or cancelled
                return res
            for r in ready:
                k, _ = self.waits.pop(r)
                try:
                    ended = ray.get(r, timeout=60)
                except ray.exceptions.RayError:  # the actor died with its node
                    ended = {"rc": "actor lost"}
                if ended is None:  # still running: wait again
                    self.arm(k)
                    continue
                lost = True
                print(f"fleet: server {k} ended ({ended['rc']}); bringing it back", flush=True)
                self.states[k] = get(self.servers[k].ensure.remote(), args.ray_timeout,
                                     f"bringing server {k} back")
                self.arm(k)
            if not ready:
                addrs = [st["address"] for st in self.states]
                if all(healthy(a) for a in addrs):
                    if unhealthy_since is not None:
                        print("fleet: every server answers its health check again", flush=True)
                    unhealthy_since = None
                elif unhealthy_since is None:
                    unhealthy_since = time.time()
                    print("fleet: a server did not answer its health check in time", flush=True)
                elif time.time() - unhealthy_since > args.grace and not cancelled:
                    # unanswered for --grace seconds in a row: a frozen server, which the
                    # trainer may wait on for ever; it is ended and resumed
                    print(f"fleet: a server has not answered for {args.grace:.0f} s; ending the "
                          "trainer", flush=True)
                    ray.cancel(ref, force=True)
                    cancelled = True

    def bring_back(self) -> List[str]:
        self.states = get([s.ensure.remote() for s in self.servers], self.args.ray_timeout,
                          "bringing the servers back")
        addrs = [st["address"] for st in self.states]
        wait_healthy(addrs, self.args.ray_timeout)
        return addrs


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
                      scheduling_strategy="SPREAD", max_concurrency=4)
    if args.server_resource:
        actor_opts["resources"] = {args.server_resource: 1}
    Actor = ray.remote(EnvServer).options(**actor_opts)
    servers = [Actor.remote(env_server, str(key), str(meta / "logs"), args.port + k if args.port else 0)
               for k in range(args.servers)]
    states = get([s.ensure.remote() for s in servers], args.ray_timeout, "starting the servers")
    addrs = [st["address"] for st in states]
    wait_healthy(addrs, args.ray_timeout)
    print(f"fleet: {len(servers)} env servers SERVING at {', '.join(addrs)}", flush=True)
    task_opts = dict(num_cpus=args.trainer_cpus, max_retries=0)
    if args.trainer_gpus:
        task_opts["num_gpus"] = args.trainer_gpus
    if args.trainer_resource:
        task_opts["resources"] = {args.trainer_resource: 1}
    task = ray.remote(trainer_task).options(**task_opts)
    record = str(meta / "attempts.jsonl")
    sup = Supervisor(args, servers, states)
    t0, attempts, server_restarts = time.time(), 0, 0
    while True:
        attempts += 1
        before = [dict(st) for st in sup.states]
        res = sup.attempt(task.remote(spec.to_dict(), trainer, addrs, str(meta / "trainer.log"),
                                      record))
        rc = res["rc"]
        if rc == 0:
            break
        if res["error"] == "task" or rc == runs.EXIT_LEASE_LOST:
            why = "another attempt took the run's lease" if rc == runs.EXIT_LEASE_LOST else \
                "the fleet's trainer task failed"
            print(f"fleet: {why}; not retried:\n{res.get('tail', '')}")
            return 1
        # every server up again (a dead process restarted in place, a lost node's actor
        # elsewhere); one that changed was lost, even if its event came after the trainer's end
        new = sup.bring_back()
        changed = sum(1 for a, b in zip(before, sup.states) if a != b)
        server_restarts += changed
        # retried: a lost server, the trainer's worker or node lost (a Ray error), or the
        # trainer killed by a signal (an eviction's SIGTERM, the OOM killer's SIGKILL)
        retried = (res["lost"] or changed > 0 or res["error"] == "system"
                   or (rc is not None and rc < 0))
        if not retried:
            # every server answered throughout: the trainer's own error, which a restart repeats
            print(f"fleet: the trainer {runs.describe_exit(rc)} with its servers healthy; "
                  f"not retried:\n{res.get('tail', '')}")
            return 1
        if attempts > args.max_restarts:
            print(f"fleet: the trainer failed {attempts} times; last:\n{res.get('tail', '')}")
            return 1
        why = runs.describe_exit(rc) if rc is not None else res["tail"].splitlines()[0]
        print(f"fleet: the trainer ended ({why}); the servers are back", flush=True)
        if new != addrs:
            print(f"fleet: servers now at {', '.join(new)}", flush=True)
        addrs = new
        print(f"fleet: resuming the run (attempt {attempts + 1})", flush=True)
    get([s.stop.remote() for s in servers], args.ray_timeout, "stopping the servers")
    summary = {"out": str(out), "attempts": attempts, "server_restarts": server_restarts,
               "seconds": time.time() - t0, "windows": runs.windows_done(str(out))}
    print(json.dumps(summary))
    return 0
