"""A real soccer.v1 server (the repository's env_server binary) on a free loopback port.

The binaries come from $SOCCER_BIN_DIR, by default the repository's target/debug (the README's
test command builds them before it runs these tests).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def binary(name: str) -> Path:
    d = Path(os.environ.get("SOCCER_BIN_DIR", REPO / "target" / "debug"))
    p = d / name
    if not p.is_file():
        pytest.fail(f"{p} not found: build the workspace first (cargo build --bins)")
    return p


@pytest.fixture(scope="session")
def server():
    proc = subprocess.Popen(
        [str(binary("env_server")), "--bind", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        if "listening on" not in line:
            pytest.fail(f"env_server did not start: {line!r}")
        yield line.rsplit(" ", 1)[1].strip()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.fixture(scope="session")
def env_server_bin():
    return binary("env_server")


@pytest.fixture(scope="session")
def python():
    return sys.executable
