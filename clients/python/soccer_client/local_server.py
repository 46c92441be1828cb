"""Which server an environment talks to, and a local one started when none is named.

Order: the `server=` argument; else `$SOCCER_SERVER`; else 127.0.0.1:50051 if a server answers
there; else a local `env_server` started on a free loopback port and stopped on `close()`.
The binary is `$SOCCER_ENV_SERVER` (a path), else `env_server` in `$SOCCER_BIN_DIR`, on
`PATH`, or in `target/release` / `target/debug` of the repository this package was installed
from or of the current directory or any directory above it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import List, Optional, Tuple

import grpc

DEFAULT_SERVER = "127.0.0.1:50051"

HOW_TO_GET_ONE = (
    "no soccer server: none was named (server=... or $SOCCER_SERVER), none answers on "
    f"{DEFAULT_SERVER}, and no env_server binary was found ($SOCCER_ENV_SERVER, $SOCCER_BIN_DIR, "
    "PATH, or target/release and target/debug of the repository). Build one in the repository "
    "with `cargo build --release -p env_server`, or start a server with "
    "`cargo run --release -p env_server` and name it with SOCCER_SERVER=HOST:PORT."
)


def answers(addr: str, timeout_s: float = 0.5) -> bool:
    """Whether a gRPC server accepts a connection at `addr` within `timeout_s`."""
    with grpc.insecure_channel(addr) as ch:
        try:
            grpc.channel_ready_future(ch).result(timeout=timeout_s)
            return True
        except grpc.FutureTimeoutError:
            return False


def _candidates() -> List[Path]:
    out: List[Path] = []
    if os.environ.get("SOCCER_ENV_SERVER"):
        out.append(Path(os.environ["SOCCER_ENV_SERVER"]))
    if os.environ.get("SOCCER_BIN_DIR"):
        out.append(Path(os.environ["SOCCER_BIN_DIR"]) / "env_server")
    on_path = shutil.which("env_server")
    if on_path:
        out.append(Path(on_path))
    roots = [Path(__file__).resolve().parents[2]] + [Path.cwd(), *Path.cwd().parents]
    for root in roots:
        for profile in ("release", "debug"):
            out.append(root / "target" / profile / "env_server")
    return out


def find_binary() -> Optional[Path]:
    """The first `env_server` binary of the search order, or None."""
    return next((p for p in _candidates() if p.is_file() and os.access(p, os.X_OK)), None)


class LocalServer:
    """An `env_server` process on a free loopback port; `stop()` ends it."""

    def __init__(self, binary: Path):
        self.proc = subprocess.Popen(
            [str(binary), "--bind", "127.0.0.1:0"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        line = self.proc.stdout.readline() if self.proc.stdout else ""
        if "listening on" not in line:
            self.stop()
            raise RuntimeError(f"{binary} did not start a server (it printed {line!r})")
        self.addr = line.rsplit(" ", 1)[1].strip()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def resolve(server: Optional[str]) -> Tuple[str, Optional[LocalServer]]:
    """The address to use and, when one had to be started, the local server behind it."""
    if server:
        return server, None
    named = os.environ.get("SOCCER_SERVER")
    if named:
        return named, None
    if answers(DEFAULT_SERVER):
        return DEFAULT_SERVER, None
    binary = find_binary()
    if binary is None:
        raise RuntimeError(HOW_TO_GET_ONE)
    local = LocalServer(binary)
    return local.addr, local
