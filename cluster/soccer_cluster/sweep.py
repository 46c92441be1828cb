"""`soccer-cluster sweep`: a grid of trainer runs (configs × seeds) as Ray tasks on shared
storage; a task lost with its node is retried by Ray and resumes from the run's last checkpoint;
at the end each seed's evaluation (scripts/replicate.sh: curves, tables, matches) and the
cross-seed aggregation (`eval aggregate`) run as tasks too (docs/cluster.md)."""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path
from typing import Dict, List

from . import cli, runs
from .runs import RunSpec


class TrainerKilled(RuntimeError):
    """The trainer died by a signal (an eviction's SIGTERM, the OOM killer's SIGKILL): Ray
    retries the task (`retry_exceptions`), and the retry resumes from the last checkpoint."""


class TrainerFailed(RuntimeError):
    """The trainer's own error (a bad config, a bug, a lost lease): reported, never retried,
    since a retry repeats it."""


def train_task(spec_d: dict, trainer: str, storage: str) -> dict:
    """One attempt at a run: the trainer with `--resume` judges its folder (done, resume,
    fresh). Every attempt is recorded in STORAGE/.sweep/<run>-seed<k>.jsonl."""
    import ray

    spec = RunSpec(**spec_d)
    rec = runs.attempts_path(storage, spec)
    ctx = ray.get_runtime_context()
    node = ctx.get_node_id()
    attempt = f"{ctx.get_task_id()}-{socket.gethostname()}-{os.getpid()}"
    st = runs.state(spec.out)  # what the folder looked like, for the record: not a decision
    runs.record(rec, event="start", mode=st, node=node, host=socket.gethostname(), pid=os.getpid(),
                attempt=attempt)
    t0 = time.time()
    log = Path(storage) / ".sweep" / f"{spec.name}-seed{spec.seed}.log"
    env = dict(os.environ, TRAINER_ATTEMPT=attempt)
    rc = runs.run_child(runs.train_command(trainer, spec), log, env=env)
    if rc != 0:
        event = "killed" if rc < 0 else "superseded" if rc == runs.EXIT_LEASE_LOST else "failed"
        runs.record(rec, event=event, rc=rc, node=node, attempt=attempt)
        what = f"{spec.key}: the trainer {runs.describe_exit(rc)}\n{runs.tail(log)}"
        raise (TrainerKilled if rc < 0 else TrainerFailed)(what)
    outcome = "skipped" if st == "done" else "trained"
    runs.record(rec, event="completed" if outcome == "trained" else "skipped", node=node,
                seconds=time.time() - t0, attempt=attempt)
    return {"run": spec.key, "outcome": outcome, "seconds": time.time() - t0}


def evaluate_seed_task(
    seed: int, storage: str, repo: str, trainer: str, eval_bin: str, smoke: bool
) -> dict:
    """scripts/replicate.sh on one seed's finished runs (its training stage finds them done)."""
    root = Path(storage)
    out = root / "results" / f"seed{seed}"
    env = dict(
        os.environ,
        SEED=str(seed),
        SEEDS="",
        OUT=str(out),
        RUNS_DIR=str(root / "by_seed" / f"seed{seed}"),
        TRAINER=trainer,
        EVAL=eval_bin,
    )
    cmd = ["bash", str(Path(repo) / "scripts" / "replicate.sh")] + (["--smoke"] if smoke else [])
    log = root / ".sweep" / f"evaluate-seed{seed}.log"
    t0 = time.time()
    rc = runs.run_child(cmd, log, env=env, cwd=repo)
    if rc != 0:
        raise RuntimeError(f"seed {seed}: scripts/replicate.sh exited with {rc}\n{runs.tail(log)}")
    return {"seed": seed, "out": str(out), "seconds": time.time() - t0}


def aggregate_task(storage: str, seeds: List[int], eval_bin: str) -> str:
    root = Path(storage) / "results"
    out = root / "aggregate"
    cmd = [eval_bin, "aggregate"] + [str(root / f"seed{s}") for s in seeds] + ["--out", str(out)]
    log = Path(storage) / ".sweep" / "aggregate.log"
    rc = runs.run_child(cmd, log)
    if rc != 0:
        raise RuntimeError(f"eval aggregate exited with {rc}\n{runs.tail(log)}")
    return str(out)


def link_by_seed(storage: str, specs: List[RunSpec]) -> None:
    """STORAGE/by_seed/seed<k>/<run> -> STORAGE/<run>/seed<k>: the layout replicate.sh reads."""
    for s in specs:
        d = Path(storage) / "by_seed" / f"seed{s.seed}"
        d.mkdir(parents=True, exist_ok=True)
        link = d / s.name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(Path(s.out))


class Progress:
    """Runs done, windows trained across the sweep, windows per second since the start, ETA."""

    def __init__(self, specs: List[RunSpec]):
        self.specs = specs
        self.budgets = {s.key: runs.budget(s) for s in specs}
        self.t0 = time.time()
        self.w0 = self.windows()

    def windows(self) -> Dict[str, int]:
        return {s.key: runs.windows_done(s.out) for s in self.specs}

    def line(self, done: int, running: int) -> str:
        w = self.windows()
        total_done = sum(w.values())
        gained = total_done - sum(self.w0.values())
        el = max(time.time() - self.t0, 1e-9)
        rate = gained / el
        known = [b for b in self.budgets.values() if b is not None]
        total = sum(known) if len(known) == len(self.budgets) else None
        eta = max(total - total_done, 0) / rate if total is not None and rate > 0 else None
        budget = f"/{total:,}" if total is not None else ""
        return (
            f"sweep: {done}/{len(self.specs)} runs done, {running} running, "
            f"{total_done:,}{budget} windows, {rate:.1f} windows/s, ETA {runs.format_eta(eta)}"
        )


def wait_all(refs: list, every: float, what: str) -> list:
    """Every result of `refs` in order, waited on in bounded steps with a line each step (a
    task that waits for a node says so instead of hanging silently)."""
    import ray

    pending = list(refs)
    while pending:
        _, pending = ray.wait(pending, num_returns=len(pending), timeout=every)
        if pending:
            print(f"sweep: {len(refs) - len(pending)}/{len(refs)} {what}", flush=True)
    return ray.get(refs, timeout=60)


def run(args) -> int:
    specs = runs.grid(args.configs, runs.parse_seeds(args.seeds), args.storage, args.windows)
    bin_dir = Path(args.bin_dir).resolve()
    trainer, eval_bin = str(bin_dir / "trainer"), str(bin_dir / "eval")
    for b in (trainer, eval_bin):
        if not os.access(b, os.X_OK):
            raise SystemExit(f"--bin-dir: {b} is not an executable (build with cargo build --release)")
    names = {s.name for s in specs}
    seeds = sorted({s.seed for s in specs})
    want_tables = args.tables == "yes" or (args.tables == "auto" and names >= set(runs.REPLICATION_RUNS))
    if want_tables:  # checked before hours of training, not after
        if not names >= set(runs.REPLICATION_RUNS):
            raise SystemExit(f"--tables yes needs the runs {', '.join(runs.REPLICATION_RUNS)}")
        if not (Path(args.repo) / "scripts" / "replicate.sh").is_file():
            raise SystemExit(f"--repo: {args.repo} has no scripts/replicate.sh (name the "
                             "repository's folder, or set $SOCCER_REPO)")
    storage = str(Path(args.storage).resolve())
    Path(storage, ".sweep").mkdir(parents=True, exist_ok=True)
    (Path(storage) / ".sweep" / "sweep.json").write_text(
        json.dumps({"runs": [s.to_dict() for s in specs]}, indent=1)
    )
    import ray

    cli.connect(args.address)
    t0 = time.time()
    # retried by Ray: a task lost with its node or worker, and a trainer killed by a signal;
    # the trainer's own errors are not (TrainerFailed)
    task = ray.remote(train_task).options(
        num_cpus=args.cpus_per_run, max_retries=args.max_retries, retry_exceptions=[TrainerKilled]
    )
    pending = {task.remote(s.to_dict(), trainer, storage): s for s in specs}
    progress = Progress(specs)
    done, failures, results = 0, [], []
    alive = [n for n in ray.nodes() if n.get("Alive")]
    if not any(n.get("Resources", {}).get("CPU", 0) >= args.cpus_per_run for n in alive):
        # an autoscaling cluster may add such a node; a fixed one never will
        print(f"sweep: warning: no node has {args.cpus_per_run:g} CPUs (--cpus-per-run) now: "
              "the runs wait until one joins", flush=True)
    print(f"sweep: {len(specs)} runs on {len(alive)} nodes, storage {storage}", flush=True)
    last = 0.0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=args.progress_every)
        for ref in ready:
            spec = pending.pop(ref)
            try:
                results.append(ray.get(ref))
                done += 1
            except Exception as e:  # the task's error, or Ray's after its retries
                failures.append(f"{spec.key}: {e}")
        if time.time() - last >= args.progress_every or not pending:
            print(progress.line(done, len(pending)), flush=True)
            last = time.time()
    train_s = time.time() - t0
    summary = {"runs": len(specs), "trained": done, "failed": len(failures), "train_seconds": train_s}
    if failures:
        print("sweep: failed runs:\n" + "\n".join(failures), flush=True)
        print(json.dumps(summary))
        return 1
    if want_tables:
        link_by_seed(storage, specs)
        ev = ray.remote(evaluate_seed_task).options(num_cpus=args.cpus_per_run, max_retries=args.max_retries)
        refs = [ev.remote(s, storage, args.repo, trainer, eval_bin, args.smoke) for s in seeds]
        for r in wait_all(refs, args.progress_every, "seeds evaluated"):
            print(f"sweep: seed {r['seed']} evaluated in {r['seconds']:.0f} s: {r['out']}/summary.md", flush=True)
        ag = ray.remote(aggregate_task).options(num_cpus=1, max_retries=args.max_retries)
        (out,) = wait_all([ag.remote(storage, seeds, eval_bin)], args.progress_every, "aggregated")
        print(f"sweep: the seeds' tables with intervals: {out}/aggregate.md", flush=True)
        summary["aggregate"] = out
    summary["seconds"] = time.time() - t0
    print(json.dumps(summary))
    return 0

