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
#: The marker a finished run leaves (the same as scripts/replicate.sh's).
DONE = "done"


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
    """'done', 'resume' (a checkpoint to continue from) or 'fresh'."""
    d = Path(out)
    if (d / DONE).is_file():
        return "done"
    if (d / "checkpoint" / "manifest.json").is_file():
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


def _die_with_parent() -> None:  # pragma: no cover (runs in the child)
    """The child gets SIGKILL when the process that started it dies (Linux), so a trainer
    never outlives the Ray worker of a lost node and two attempts never share a folder."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_child(cmd: Sequence[str], log: Path, env: Optional[dict] = None, cwd: Optional[str] = None) -> int:
    """Runs `cmd` with its output appended to `log`, tied to this process' life."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as f:
        f.write(("$ " + " ".join(cmd) + "\n").encode())
        f.flush()
        p = subprocess.Popen(
            list(cmd),
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=cwd,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        return p.wait()


def tail(path: Path, n: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def train_command(trainer: str, spec: RunSpec, servers: Iterable[str] = ()) -> List[str]:
    """The trainer's command line for the run's state: fresh or --resume ('done' is None)."""
    servers = list(servers)
    extra = ["--server", ",".join(servers)] if servers else []
    st = state(spec.out)
    if st == "resume":
        cmd = [trainer, "train", "--out", spec.out, "--resume"]
    else:
        cmd = [trainer, "train", "--config", spec.config, "--seed", str(spec.seed), "--out", spec.out]
        if spec.windows is not None:
            cmd += ["--windows", str(spec.windows)]
    return cmd + extra


def clear_for_fresh(out: str) -> None:
    """A run killed before its first checkpoint starts again from an empty folder."""
    shutil.rmtree(out, ignore_errors=True)


def format_eta(seconds: Optional[float]) -> str:
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
