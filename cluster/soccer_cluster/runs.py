"""Run folders on shared storage: the grid of a sweep, each run's state, its progress, and the
record of its attempts (docs/cluster.md, "Storage"). Nothing here needs Ray."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: The replication's five runs: when a sweep holds all of them, its seeds get the tables.
REPLICATION_RUNS = ("tshct", "tshct_dueling", "qmix", "vdn", "coma")
#: The marker a finished run leaves (the trainer writes it, under its lease).
DONE = "done"
#: The trainer's exit status when another attempt took its run folder's lease (it wrote
#: nothing after; trainer/src/store/lease.rs).
EXIT_LEASE_LOST = 75


@dataclass(frozen=True)
class RunSpec:
    """One trainer run of a sweep: a config file and a seed, in STORAGE/<name>/seed<seed>."""

    name: str
    config: str
    seed: int
    out: str
    windows: Optional[int] = None

    @property
    def key(self) -> str:
        return f"{self.name}/seed{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


def parse_seeds(text: str) -> List[int]:
    """'0,1,2' or '0-2' or '0 1 2' into [0, 1, 2]; a bad item is named."""
    seeds: List[int] = []
    for item in text.replace(",", " ").split():
        try:
            if "-" in item.strip("-"):
                lo, hi = item.split("-", 1)
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(item))
        except ValueError:
            raise ValueError(f"--seeds: {item!r} is not a seed or a range a-b") from None
    if not seeds:
        raise ValueError("--seeds: no seed given")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds: a seed appears twice in {text!r}")
    return seeds


def grid(
    configs: Sequence[str], seeds: Sequence[int], storage: str, windows: Optional[int] = None
) -> List[RunSpec]:
    """Every config × every seed, named by the config file's stem; two configs of one name
    are refused (their runs would share folders)."""
    names: Dict[str, str] = {}
    for c in configs:
        p = Path(c)
        if not p.is_file():
            raise ValueError(f"--configs: {c} is not a file")
        if p.stem in names:
            raise ValueError(f"--configs: {c} and {names[p.stem]} would share the run name {p.stem}")
        names[p.stem] = c
    root = Path(storage)
    return [
        RunSpec(
            name=name,
            config=str(Path(cfg).resolve()),
            seed=s,
            out=str((root / name / f"seed{s}").resolve()),
            windows=windows,
        )
        for name, cfg in names.items()
        for s in seeds
    ]


def budget(spec: RunSpec) -> Optional[int]:
    """The windows the run trains for: --windows, else the config's `windows`."""
    if spec.windows is not None:
        return spec.windows
    try:
        with open(spec.config, "rb") as f:
            w = tomllib.load(f).get("windows")
        return int(w) if w is not None else None
    except (OSError, ValueError, tomllib.TOMLDecodeError):
        return None


def state(out: str) -> str:
    """'done', 'resume' (a checkpoint to continue from: `checkpoint/`, or `checkpoint.old/`
    that a save stopped between its renames leaves) or 'fresh', for the records and the
    progress lines only: the trainer judges the folder itself (`train --resume`)."""
    d = Path(out)
    if (d / DONE).is_file():
        return "done"
    if any((d / c / "manifest.json").is_file() for c in ("checkpoint", "checkpoint.old")):
        return "resume"
    return "fresh"


def windows_done(out: str) -> int:
    """The windows of the run's last metrics line (0 before its first)."""
    path = Path(out) / "metrics.jsonl"
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 16384))
            lines = [ln for ln in f.read().splitlines() if ln.strip()]
        for ln in reversed(lines):
            try:
                return int(json.loads(ln).get("episode", 0))
            except ValueError:
                continue  # a partial first line of the tail
    except OSError:
        pass
    return 0


def attempts_path(storage: str, spec: RunSpec) -> Path:
    return Path(storage) / ".sweep" / f"{spec.name}-seed{spec.seed}.jsonl"


def record(path: Path, **fields) -> None:
    """Appends one line to an attempts record (synced: a record outlives a killed node)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps({"time": time.time(), **fields}, sort_keys=True) + "\n"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.write(fd, line.encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def read_records(path: Path) -> List[dict]:
    try:
        return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]
    except OSError:
        return []


def touch_atomic(path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("")
    os.replace(tmp, path)


def with_parent_death(cmd: Sequence[str]) -> List[str]:
    """`cmd` tied to this process' life: on Linux through util-linux's `setpriv --pdeathsig
    KILL`, which sets the parent-death signal and execs the command (no code runs between fork
    and exec in this multi-threaded Ray worker, and a failure to set it fails the start, loudly).
    A trainer then never outlives the Ray worker of a lost node; the run folder's lease fences
    whatever still slips through (a frozen node that comes back)."""
    if not sys.platform.startswith("linux"):
        return list(cmd)
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        raise RuntimeError("setpriv (util-linux) is not on PATH: it ties a run's trainer to its "
                           "Ray worker (docs/cluster.md)")
    return [setpriv, "--pdeathsig", "KILL", "--", *cmd]


def start_child(cmd: Sequence[str], log: Path, env: Optional[dict] = None,
                cwd: Optional[str] = None) -> subprocess.Popen:
    """Starts `cmd` with its output appended to `log`, tied to this process' life."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as f:
        f.write(("$ " + " ".join(cmd) + "\n").encode())
        f.flush()
        return subprocess.Popen(with_parent_death(cmd), stdout=f, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, cwd=cwd)


def run_child(cmd: Sequence[str], log: Path, env: Optional[dict] = None, cwd: Optional[str] = None) -> int:
    """Runs `cmd` to its end (see start_child); its exit status, -N for a death by signal N."""
    return start_child(cmd, log, env, cwd).wait()


def describe_exit(rc: int) -> str:
    """'exited with 1', 'killed by SIGKILL' ..."""
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    if rc == EXIT_LEASE_LOST:
        return f"stopped: another attempt took its run folder's lease (exit {rc})"
    return f"exited with {rc}"


def tail(path: Path, n: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def train_command(trainer: str, spec: RunSpec, servers: Iterable[str] = ()) -> List[str]:
    """The trainer's command line, the same for every attempt: `--resume` with the run's
    config and seed, and the trainer judges its folder (done: nothing to train; a checkpoint,
    `checkpoint.old` included: resume; none: start from the config). Nothing is deleted here."""
    servers = list(servers)
    cmd = [trainer, "train", "--resume", "--config", spec.config, "--seed", str(spec.seed),
           "--out", spec.out]
    if spec.windows is not None:
        cmd += ["--windows", str(spec.windows)]
    return cmd + (["--server", ",".join(servers)] if servers else [])


def format_eta(seconds: Optional[float]) -> str:
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
