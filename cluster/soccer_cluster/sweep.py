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


def train_task(spec_d: dict, trainer: str, storage: str) -> dict:
    """One run to its end: skipped when done, resumed from its checkpoint, else fresh. Every
    attempt is recorded in STORAGE/.sweep/<run>-seed<k>.jsonl."""
    import ray

    spec = RunSpec(**spec_d)
    rec = runs.attempts_path(storage, spec)
    node = ray.get_runtime_context().get_node_id()
    st = runs.state(spec.out)
    runs.record(rec, event="start", mode=st, node=node, host=socket.gethostname(), pid=os.getpid())
    if st == "done":
        runs.record(rec, event="skipped", node=node)
        return {"run": spec.key, "outcome": "skipped", "seconds": 0.0}
    if st == "fresh":
        runs.clear_for_fresh(spec.out)
    t0 = time.time()
    log = Path(storage) / ".sweep" / f"{spec.name}-seed{spec.seed}.log"
    rc = runs.run_child(runs.train_command(trainer, spec), log)
    if rc != 0:
        runs.record(rec, event="failed", rc=rc, node=node)
        raise RuntimeError(f"{spec.key}: trainer exited with {rc}\n{runs.tail(log)}")
    runs.touch_atomic(Path(spec.out) / runs.DONE)
    runs.record(rec, event="completed", node=node, seconds=time.time() - t0)
    return {"run": spec.key, "outcome": "trained", "seconds": time.time() - t0}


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


def run(args) -> int:
    specs = runs.grid(args.configs, runs.parse_seeds(args.seeds), args.storage, args.windows)
    bin_dir = Path(args.bin_dir).resolve()
    trainer, eval_bin = str(bin_dir / "trainer"), str(bin_dir / "eval")
    for b in (trainer, eval_bin):
        if not os.access(b, os.X_OK):
            raise SystemExit(f"--bin-dir: {b} is not an executable (build with cargo build --release)")
    storage = str(Path(args.storage).resolve())
    Path(storage, ".sweep").mkdir(parents=True, exist_ok=True)
    (Path(storage) / ".sweep" / "sweep.json").write_text(
        json.dumps({"runs": [s.to_dict() for s in specs]}, indent=1)
    )
    import ray

    cli.connect(args.address)
    t0 = time.time()
    task = ray.remote(train_task).options(
        num_cpus=args.cpus_per_run, max_retries=args.max_retries, retry_exceptions=False
    )
    pending = {task.remote(s.to_dict(), trainer, storage): s for s in specs}
    progress = Progress(specs)
    done, failures, results = 0, [], []
    print(f"sweep: {len(specs)} runs on {len(ray.nodes())} nodes, storage {storage}", flush=True)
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
    names = {s.name for s in specs}
    seeds = sorted({s.seed for s in specs})
    want_tables = args.tables == "yes" or (args.tables == "auto" and names >= set(runs.REPLICATION_RUNS))
    if want_tables:
        if not names >= set(runs.REPLICATION_RUNS):
            raise SystemExit(f"--tables yes needs the runs {', '.join(runs.REPLICATION_RUNS)}")
        link_by_seed(storage, specs)
        ev = ray.remote(evaluate_seed_task).options(num_cpus=args.cpus_per_run, max_retries=args.max_retries)
        refs = [ev.remote(s, storage, args.repo, trainer, eval_bin, args.smoke) for s in seeds]
        for r in ray.get(refs):
            print(f"sweep: seed {r['seed']} evaluated in {r['seconds']:.0f} s: {r['out']}/summary.md", flush=True)
        ag = ray.remote(aggregate_task).options(num_cpus=1, max_retries=args.max_retries)
        out = ray.get(ag.remote(storage, seeds, eval_bin))
        print(f"sweep: the seeds' tables with intervals: {out}/aggregate.md", flush=True)
        summary["aggregate"] = out
    summary["seconds"] = time.time() - t0
    print(json.dumps(summary))
    return 0

